"""Running a command a test started, and when it does not end in time, asking it and every process under it for
their stacks before killing them (each by pid: only the processes the test started)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from pathlib import Path


def _tree(pid: int) -> list[int]:
    """``pid`` and every process under it, parents first (from /proc: the children of each of its threads)."""
    found = [pid]
    for tid in Path(f"/proc/{pid}/task").glob("*"):
        try:
            children = (tid / "children").read_text().split()
        except OSError:
            continue
        for child in children:
            found += _tree(int(child))
    return found


def run_or_dump(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    """``subprocess.run(args, capture_output=True, text=True)``; past ``timeout`` s every process of its tree gets
    SIGUSR1 (an arcus command or campaign worker then writes every thread's stack to stderr), a few seconds to write
    them, then SIGKILL, and an AssertionError carrying what it wrote."""
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        tree = _tree(process.pid)
        for pid in tree:
            with contextlib.suppress(ProcessLookupError):  # it ended meanwhile
                os.kill(pid, signal.SIGUSR1)
        try:
            out, err = process.communicate(timeout=5)  # what the stacks wrote; the command goes on meanwhile
        except subprocess.TimeoutExpired:
            for pid in reversed(tree):
                with contextlib.suppress(ProcessLookupError):  # it ended meanwhile
                    os.kill(pid, signal.SIGKILL)
            out, err = process.communicate()
        raise AssertionError(
            f"{' '.join(args)} did not end within {timeout:g} s; its stderr:\n{err[-20000:]}"
        ) from None
    return subprocess.CompletedProcess(args, process.returncode, out, err)
