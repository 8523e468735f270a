"""Starting the robot: its own process (warm when a run asks for it: a spare, already imported, waiting for its run),
or in this process, on the run's hub session (a campaign's runs).

A robot process spends about a second before it can join a run, importing Arcus, pydantic's models, Zenoh and
PyBullet. A campaign worker runs mission after mission, so each run that asks (``keep_spare``) leaves a spare behind:
a ``python -m arcus.robot_sim --args-from-stdin`` that imports everything and then waits on its stdin for the next run's
arguments. That run takes it and only then does it build its world, open its session and join, exactly as a
process started for it would: the same code from the same arguments, so the same decisions, recording and row (a
fresh world per run; nothing of a previous mission is kept). Every robot process is started this way, warm or not,
so there is one code path; a spare that died, or one of a process that ends, is simply not used (its stdin closes
and it exits).

A campaign asks for the robot **in process** (``start_in_process``): the same ``serve_robot``, its physics on its own
thread, on the hub's own session, so its telemetry reaches the loop, the recorder and the harness by the session's
local fan-out (no encoding round trip through the network stack, no second interpreter) and a run keeps one core
busy instead of two half-idle ones; two campaign workers on two cores then run side by side. The robot is the same
code from the same settings in the same lockstep, so the decisions, the recording (logs aside) and the row are those
of a robot process (``tests/integration/spine/test_warm_robot.py``). What it gives up is the process boundary: the
robot's messages are not checked by the hub's access control (they are this process's own), so ``arcus run`` and
``arcus daemon`` keep the robot in its own process. ``docs/speed.md`` has the measurements.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import json
import signal
import subprocess
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from arcus.runtime.domain.envmap import EnvMap
    from arcus.runtime.ports import Bus
    from arcus.runtime.settings import ArcusSettings

__all__ = ["RobotInProcess", "RobotProcess", "start_in_process", "start_robot"]

_STREAM_LIMIT = 2**16  # as asyncio's subprocess streams: a longer line is dropped by the log relay
#: The spare robot process of this process, if one waits (at most one).
_spares: list[subprocess.Popen[bytes]] = []


class RobotProcess:
    """A started robot process: its combined stdout and stderr as a stream, its exit status, how to stop it."""

    def __init__(self, popen: subprocess.Popen[bytes], output: asyncio.StreamReader, transport: asyncio.BaseTransport):
        self._popen = popen
        self.output = output
        self._transport = transport

    @property
    def pid(self) -> int:
        """The process id."""
        return self._popen.pid

    @property
    def returncode(self) -> int | None:
        """The exit status, None while it runs."""
        return self._popen.poll()

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` (ProcessLookupError once it has gone, as asyncio's processes raise)."""
        if self._popen.poll() is not None:
            raise ProcessLookupError(self._popen.pid)
        self._popen.send_signal(signum)

    def kill(self) -> None:
        """SIGKILL it."""
        self.send_signal(signal.SIGKILL)

    async def wait(self) -> int:
        """Wait for it to exit; return its status."""
        return await asyncio.to_thread(self._popen.wait)

    def close(self) -> None:
        """Let go of its output pipe (once its output has been read to the end)."""
        self._transport.close()


def _spawn() -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "arcus.robot_sim", "--args-from-stdin"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,  # one stream: the log relay writes it all beside the recording
    )


def _hand(popen: subprocess.Popen[bytes], line: bytes) -> bool:
    """Give a waiting robot process its run's arguments; False if it is no longer there to take them."""
    if popen.poll() is not None:
        return False
    assert popen.stdin is not None
    try:
        popen.stdin.write(line)
        popen.stdin.close()
    except OSError:  # BrokenPipeError: it exited since
        return False
    return True


def _drop_spare() -> None:
    """Stop the spare, if one waits (at exit, and in tests)."""
    while _spares:
        _discard(_spares.pop())


def _discard(popen: subprocess.Popen[bytes]) -> None:
    if popen.poll() is None:
        with contextlib.suppress(OSError):
            popen.kill()
    popen.wait()
    for pipe in (popen.stdin, popen.stdout):
        if pipe is not None:
            with contextlib.suppress(OSError):
                pipe.close()


atexit.register(_drop_spare)


async def start_robot(args: Sequence[str], *, keep_spare: bool = False) -> RobotProcess:
    """Start a robot process with ``args`` (those of ``python -m arcus.robot_sim``), from the spare if one waits.

    With ``keep_spare`` a new spare is started for the next run of this process.
    """
    line = json.dumps(list(args)).encode() + b"\n"
    popen = _spares.pop() if _spares else None
    if popen is None or not _hand(popen, line):  # no spare, or one that died while it waited
        if popen is not None:
            _discard(popen)
        popen = _spawn()
        if not _hand(popen, line):
            _discard(popen)
            raise OSError("the robot process exited before it took its arguments")
    if keep_spare:
        _spares.append(_spawn())
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader(limit=_STREAM_LIMIT, loop=loop)
    assert popen.stdout is not None
    transport, _ = await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader, loop=loop), popen.stdout)
    return RobotProcess(popen, reader, transport)


class RobotInProcess:
    """The robot served on this process's hub session: a task, with what a run needs of a robot process."""

    def __init__(self, task: asyncio.Task[None]) -> None:
        self._task = task

    @property
    def returncode(self) -> int | None:
        """None while it serves; 0 once stopped, 1 if it failed."""
        if not self._task.done():
            return None
        return 0 if self._task.cancelled() or self._task.exception() is None else 1

    @property
    def error(self) -> str:
        """Why it failed ("" while it serves or once stopped)."""
        if not self._task.done() or self._task.cancelled() or self._task.exception() is None:
            return ""
        exc = self._task.exception()
        return f"{type(exc).__name__}: {exc}"

    async def wait(self) -> int:
        """Wait for it to end; return its status."""
        await asyncio.wait({self._task})
        code = self.returncode
        assert code is not None
        return code

    async def stop(self) -> None:
        """Stop it (its physics thread joins) and wait."""
        self._task.cancel()
        await asyncio.gather(self._task, return_exceptions=True)


def start_in_process(bus: Bus, env: EnvMap, settings: ArcusSettings) -> RobotInProcess:
    """Serve the robot on ``bus`` (the run's hub session) in this process, in ``settings``' timing."""
    from arcus.robot_sim.process import serve_robot

    return RobotInProcess(asyncio.create_task(serve_robot(bus, env, settings.sim, timing=settings.timing)))
