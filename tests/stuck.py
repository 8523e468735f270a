"""The processes a test started, found and ended by pid (never by name, which matches others' processes): its own
children by their command line, whether one still runs, and running a command that, when it does not end in time,
is asked (it and every process under it) for its stacks before it is killed."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from pathlib import Path


def children(parent: int, *words: bytes) -> list[int]:
    """The pids of ``parent``'s own children whose command line holds each of ``words`` as one of its arguments."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):  # it ended meanwhile
            continue
        if ppid == parent and all(word in argv for word in words):
            found.append(int(entry.name))
    return found


def running(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie, ended but not yet reaped, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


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
