"""Progress on work that takes more than a second or two: a rich display on a terminal, plain lines off one.

Two shapes, both context managers that hand back a :class:`Task` to advance:

- ``with stage("fitting models"): ...`` for one slow step of unknown length (a spinner and the elapsed time; off a
  terminal a line when it starts and one when it ends, with its duration);
- ``with progress("runs", total=12) as task: ... task.advance(note="d_hard c")`` for counted work (a bar, k/n, the
  elapsed and remaining time; off a terminal a line at each tenth of the way and at the end), and
  :func:`track`, the same around an iterable.

Everything goes to stderr (``stream``), so a command's output on stdout (tables, ``--json``) stays clean. Off a
terminal nothing of rich is used: no control codes end up in CI logs or in a file. Pacing only: nothing here
decides anything a run does.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterable, Iterator, Sized
from typing import Any, Protocol, TextIO, TypeVar

__all__ = ["Task", "is_terminal", "progress", "stage", "track"]

T = TypeVar("T")


class Task(Protocol):
    """One piece of work being shown."""

    def advance(self, steps: int = 1, note: str = "") -> None:
        """Count ``steps`` more done; ``note`` says what was just done (shown beside the count)."""


class _Silent:
    def advance(self, steps: int = 1, note: str = "") -> None:
        pass


class _PlainTask:
    """Plain lines: ``description: k/n (p %, t s) note`` at each tenth of ``total`` and at the end."""

    def __init__(self, stream: TextIO, description: str, total: int | None) -> None:
        self._stream = stream
        self._description = description
        self._total = total
        self._done = 0
        self._tenth = 0
        self._started = time.monotonic()

    def advance(self, steps: int = 1, note: str = "") -> None:
        self._done += steps
        if not self._total:
            return
        tenth = min(10, 10 * self._done // self._total)
        if tenth > self._tenth or self._done >= self._total:
            self._tenth = tenth
            share = 100 * self._done // self._total
            tail = f" {note}" if note else ""
            self._line(f"{self._done}/{self._total} ({share} %, {self._elapsed()}){tail}")

    def _elapsed(self) -> str:
        return f"{time.monotonic() - self._started:.1f} s"

    def _line(self, text: str) -> None:
        self._stream.write(f"{self._description}: {text}\n")
        self._stream.flush()


class _RichTask:
    def __init__(self, display: Any, task_id: Any) -> None:
        self._display = display
        self._id = task_id

    def advance(self, steps: int = 1, note: str = "") -> None:
        self._display.update(self._id, advance=steps, note=note)


@contextlib.contextmanager
def progress(
    description: str, total: int | None = None, *, stream: TextIO | None = None, enabled: bool = True
) -> Iterator[Task]:
    """Show ``description`` while the block runs, with a count of ``total`` steps (None: one step of unknown length).

    Args:
        description: what is being done, a few words.
        total: how many steps the block will :meth:`Task.advance` by; None for a single stage.
        stream: where to draw (default stderr); rich when it is a terminal, plain lines otherwise.
        enabled: False shows nothing (``-q``).
    """
    out = sys.stderr if stream is None else stream
    if not enabled:
        yield _Silent()
        return
    if not is_terminal(out):
        task = _PlainTask(out, description, total)
        if total is None:
            task._line("started")
        try:
            yield task
        except BaseException:
            task._line(f"stopped after {task._elapsed()}")
            raise
        if total is None:
            task._line(f"done in {task._elapsed()}")
        elif task._done < total:
            task._line(f"{task._done}/{total} done in {task._elapsed()}")
        return
    with _rich_display(out, counted=total is not None) as display:
        task_id = display.add_task(description, total=total, note="")
        yield _RichTask(display, task_id)
        if total is None:  # a stage that ended: its spinner becomes a tick
            display.update(task_id, total=1, completed=1)


@contextlib.contextmanager
def stage(description: str, *, stream: TextIO | None = None, enabled: bool = True) -> Iterator[Task]:
    """One slow step: a spinner and the elapsed time on a terminal; a line at its start and end off one."""
    with progress(description, None, stream=stream, enabled=enabled) as task:
        yield task


def track(
    items: Iterable[T],
    description: str,
    total: int | None = None,
    *,
    stream: TextIO | None = None,
    enabled: bool = True,
) -> Iterator[T]:
    """Yield each of ``items``, counting them on a progress display (``total`` defaults to ``len(items)``)."""
    if total is None and isinstance(items, Sized):
        total = len(items)
    with progress(description, total, stream=stream, enabled=enabled) as task:
        for item in items:
            yield item
            task.advance()


def is_terminal(stream: TextIO) -> bool:
    """Whether ``stream`` is a terminal (rich is drawn on it); False for a closed stream or one without isatty."""
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


@contextlib.contextmanager
def _rich_display(stream: TextIO, *, counted: bool) -> Iterator[Any]:
    """A rich Progress on ``stream``; print() to stdout and stderr shows above it while it runs."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from arcus.runtime.verbosity import console_kwargs

    columns: list[Any] = [SpinnerColumn(finished_text="[green]✓"), TextColumn("{task.description}")]
    if counted:
        columns += [BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn()]
    else:
        columns += [TimeElapsedColumn()]
    columns.append(TextColumn("{task.fields[note]}", style="dim"))
    with Progress(*columns, console=Console(file=stream, **console_kwargs()), transient=False) as display:
        yield display
