"""Stopping the child processes a command, a test or a benchmark started: by pid, never by name.

``stop_children`` sends SIGTERM to each one still running, then waits for each (SIGKILL after the grace period,
and a wait for that), and closes the pipes the caller opened to it. Processes given as None (not started yet) are
passed over, so a ``finally`` can hand every slot it has.
"""

from __future__ import annotations

import contextlib
import subprocess
from typing import Any

__all__ = ["stop_children"]


def stop_children(*processes: subprocess.Popen[Any] | None, grace_s: float = 15.0) -> None:
    """SIGTERM the ``processes`` still running, wait up to ``grace_s`` each (then SIGKILL), close their pipes."""
    started = [process for process in processes if process is not None]
    for process in started:
        if process.poll() is None:
            process.terminate()
    for process in started:
        try:
            process.wait(grace_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        for pipe in (process.stdin, process.stdout, process.stderr):
            if pipe is not None:
                with contextlib.suppress(OSError, ValueError):
                    pipe.close()
