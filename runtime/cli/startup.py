"""Start-up of a child process: noticed at once when it dies before it is up, with its own last words.

Waiting for a robot's liveliness token alone, a robot that exits while starting (bad settings, a port it cannot
reach) was noticed only when the wait ran out, 60 s later, as an unhandled ``TimeoutError`` (issue 22, finding 6).
Here the wait races the process's exit; the error it raises carries the child's exit code, and
:func:`failure_of` turns it into the child's own message (its ``arcus: ...`` line), as bad input (exit 2) when the
child exited 2.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterable
from pathlib import Path
from typing import Any, Protocol

from arcus.runtime.errors import ArcusError, InputError, SimulatorError

__all__ = ["ChildExited", "failure_of", "wait_up"]

#: The exit code of a child that refused its input (``arcus.runtime.cli.main.EXIT_INPUT``).
_EXIT_INPUT = 2


class ChildExited(SimulatorError):
    """Raised when a child process exits before it came up; ``returncode`` is its exit code."""

    def __init__(self, what: str, returncode: int) -> None:
        self.what = what
        self.returncode = returncode
        super().__init__(f"{what} exited with code {returncode} while starting")


class _Child(Protocol):
    """What the wait needs of a child process (an asyncio process, ``arcus.runtime.cli.robot_process.RobotProcess``)."""

    @property
    def returncode(self) -> int | None: ...

    async def wait(self) -> int: ...


async def wait_up(changes: AsyncIterable[Any], process: _Child | None, what: str, timeout: float) -> None:
    """Return once ``changes`` (liveliness) says the component is alive.

    Raises:
        ChildExited: ``process`` exited first (noticed at once, not when ``timeout`` runs out).
        SimulatorError: nothing came up within ``timeout`` wall seconds.
    """

    async def alive() -> bool:
        async for change in changes:
            if change.alive:
                return True
        return False

    waiting = asyncio.create_task(alive())
    exited = asyncio.create_task(process.wait()) if process is not None else None
    try:
        done, _ = await asyncio.wait(
            {t for t in (waiting, exited) if t is not None}, timeout=timeout, return_when=asyncio.FIRST_COMPLETED
        )
        if waiting in done and waiting.result():
            return
        if process is not None and (exited in done or process.returncode is not None):
            await asyncio.wait({exited} if exited is not None else set(), timeout=1.0)
            raise ChildExited(what, process.returncode if process.returncode is not None else -1)
        raise SimulatorError(f"{what} did not come up in {timeout:g} s (its log is beside the recording: *.robot.log)")
    finally:
        for task in (waiting, exited):
            if task is not None and not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task


def failure_of(exc: ChildExited, log: Path | None) -> ArcusError:
    """The error to report for a child that exited while starting: its own last ``arcus:`` line from ``log``.

    A child that exited 2 refused its input: that is an :class:`InputError` (exit 2); anything else a fault.
    """
    said = ""
    if log is not None:
        with contextlib.suppress(OSError):
            lines = log.read_text(encoding="utf-8", errors="replace").splitlines()
            said = next((ln.removeprefix("arcus: ") for ln in reversed(lines) if ln.startswith("arcus: ")), "")
    if not said and log is not None:
        said = f"see {log}"
    if exc.returncode == _EXIT_INPUT:
        return InputError(exc.what, "", said or "refused its input")
    return SimulatorError(f"{exc}: {said}" if said else str(exc))
