"""The bound on one campaign run's wall time, kept even when the run is stuck where no timeout reaches.

A timeout inside the run's event loop cannot fire while that loop is blocked, and none covers what ``asyncio.run``
does after the mission (it joins the threads the run left behind). So the bound is kept from outside the run:
faulthandler's timer which, once the run has taken longer than ``--run-timeout``, writes every thread's stack to a
file and ends the worker's process. Dask's nanny starts a fresh worker and the scheduler gives the run to a worker
again; a run that finds :data:`TRIES` stack files of its own already (this campaign's, in its folder) does not start
again but is an error row naming them, and the campaign goes on (docs/evaluation.md).
"""

from __future__ import annotations

import asyncio
import faulthandler
import os
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

__all__ = [
    "ALLOWED_FAILURES",
    "HUNG",
    "RUN_TIMEOUT_S",
    "TRIES",
    "RunBound",
    "hung_folder",
    "hung_reports",
    "report_name",
]

#: The default bound on one run's wall time (``--run-timeout``): an infrastructure fault, never a decision.
RUN_TIMEOUT_S = 900.0
#: How many times a run may pass its bound before it is an error row instead of a third try.
TRIES = 2
#: How many of its workers may end while a task is theirs before Dask gives up on it (its default): a run's own tries
#: past its bound, and others' that ended a worker it was waiting on.
ALLOWED_FAILURES = 3
#: Where, under the results directory, a run that passed its bound leaves every thread's stack (a folder per
#: campaign invocation: :func:`hung_folder`).
HUNG = "hung"
#: How long before its bound a run's event loop writes what each of its tasks awaits (if that loop still runs).
TASKS_AHEAD_S = 0.5
#: What faulthandler writes above the stacks when its timer fires: a stack file holding it is a try that passed its
#: bound (one without is a try whose worker ended otherwise, and is removed by the next).
TIMEOUT_MARK = "Timeout ("


def hung_folder(out: Path) -> Path:
    """Where this campaign invocation's runs leave their stacks: ``OUT/hung/<start time>-<pid>/`` (removed at the
    end if none did), so a later ``--retry-errors`` counts its own tries afresh."""
    return out / HUNG / f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}"


def report_name(test: str, level: str) -> str:
    """The stem of ``test`` at ``level``'s stack files (one per try: ``<stem>.<pid>.txt``)."""
    return f"{test}_{level}"


def hung_reports(folder: Path, test: str, level: str) -> list[Path]:
    """The stack files the tries of ``test`` at ``level`` that passed their bound left in ``folder``, oldest first."""
    if not folder.is_dir():
        return []
    tries = folder.glob(f"{report_name(test, level)}.*.txt")
    found = [p for p in tries if TIMEOUT_MARK in p.read_text(errors="replace")]
    return sorted(found, key=lambda p: p.stat().st_mtime)


class RunBound:
    """Ends this process once a run has taken more than ``bound_s`` wall seconds, after writing every thread's stack
    to ``folder / <name>.<pid>.txt``. Use as a context manager around the run; leaving it in time disarms it and
    removes the file.

    The timer is faulthandler's (``dump_traceback_later``): a thread of C that needs no interpreter lock, so it fires
    however the run is stuck. There is one such timer per process: a worker runs one run at a time (the local
    cluster's workers have one thread; give a running scheduler's workers ``--nthreads 1``). A run stuck on an await
    shows no more in the threads' stacks than an idle event loop: :meth:`watch_tasks`, run on the run's loop, writes
    what each task awaits first.
    """

    def __init__(self, bound_s: float, label: str, folder: Path, name: str) -> None:
        self._bound_s = bound_s
        self._label = label
        self._name = name
        self._path = folder / f"{name}.{os.getpid()}.txt"
        self._report: TextIO | None = None
        self._began = 0.0

    def __enter__(self) -> RunBound:
        try:
            self._report = self._open()
        except OSError:  # a worker on a host without the client's folder: the stacks go to its standard error
            self._report = None
        faulthandler.dump_traceback_later(self._bound_s, exit=True, file=self._report or sys.stderr)
        self._began = time.monotonic()
        return self

    def _open(self) -> TextIO:
        for left in self._path.parent.glob(f"{self._name}.*.txt"):
            if TIMEOUT_MARK not in left.read_text(errors="replace"):
                left.unlink()  # a try whose worker ended otherwise: it left no stack
        self._path.parent.mkdir(parents=True, exist_ok=True)
        report = self._path.open("w")
        report.write(
            f"run {self._label} passed its {self._bound_s:g} s bound (--run-timeout) in process {os.getpid()}, "
            "which faulthandler then ended: what each asyncio task awaited (when its event loop still ran), then "
            "every thread's stack, most recent call first\n"
        )
        report.flush()
        return report

    async def watch_tasks(self) -> None:
        """Shortly before the bound, write what each task of this event loop awaits, outermost first, to the file
        (faulthandler's stacks then follow it). Decides nothing: a run cancels it when it ends."""
        await asyncio.sleep(max(0.0, self._began + self._bound_s - TASKS_AHEAD_S - time.monotonic()))
        report = self._report
        if report is None or report.closed:
            return
        for task in asyncio.all_tasks():
            report.write(f"\nasyncio task {task.get_name()} ({task.get_coro()!r}) awaits:\n")
            for frame in _awaiting(task.get_coro()):
                report.write(f'  File "{frame.f_code.co_filename}", line {frame.f_lineno} in {frame.f_code.co_name}\n')
        report.write("\n")
        report.flush()

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        faulthandler.cancel_dump_traceback_later()
        if self._report is not None:
            self._report.close()
            self._path.unlink(missing_ok=True)


def _awaiting(coro: Any) -> list[Any]:
    """The frames of ``coro`` and of what it awaits, down to the innermost (a suspended coroutine's own frame has no
    caller: the chain is the awaits)."""
    frames = []
    while coro is not None:
        frame = getattr(coro, "cr_frame", None) or getattr(coro, "gi_frame", None)
        if frame is not None:
            frames.append(frame)
        coro = getattr(coro, "cr_await", None) or getattr(coro, "gi_yieldfrom", None)
    return frames
