"""Playback controls for ``arcus replay``, as ``ros2 bag play`` has them: pause, resume, step one message while
paused, change the rate, ask where playback is.

:class:`PlaybackControl` is the state the replay loop consults between messages; it knows nothing of terminals or
buses. Two front ends drive it: the keyboard on a terminal (:class:`KeyboardControls`: space pauses and resumes,
the right arrow publishes the next message while paused, the up and down arrows change the rate by 10 %, as in
``ros2 bag play``) and one queryable on the bus, ``arcus/<run>/<robot>/replay/control``
(:func:`control_handler`), which takes a :class:`PlaybackCommand` and answers a :class:`PlaybackState`, so a test
or a script can drive playback too. The wall clock paces playback only; what is published is the recording.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.errors import InputError
from arcus.runtime.messages import Message, decode
from arcus.runtime.ports import Sample

__all__ = [
    "CONTROL_KEY",
    "KeyboardControls",
    "PlaybackCommand",
    "PlaybackControl",
    "PlaybackState",
    "control_handler",
]

#: The control queryable's ``layer/name`` under the replay's run and robot.
CONTROL_KEY = ("replay", "control")

#: How much an arrow key changes the rate (``ros2 bag play``'s 10 %).
_RATE_STEP = 1.1


class PlaybackCommand(Message):
    """A request to the replay's control queryable. ``sim_time`` is not read (0 will do)."""

    SCHEMA: ClassVar[str] = "arcus.PlaybackCommand"
    sim_time: float = 0.0
    command: Literal["pause", "resume", "toggle", "step", "rate", "status"]
    rate: float | None = Field(default=None, ge=0.0, allow_inf_nan=False, description="for 'rate': the new rate")


class PlaybackState(Message):
    """Where playback is: paused or not, the rate, the sim time of the last message sent, how many of how many."""

    SCHEMA: ClassVar[str] = "arcus.PlaybackState"
    paused: bool
    rate: float
    sent: int
    total: int
    start_s: float
    end_s: float
    done: bool = False


class PlaybackControl:
    """Pause, step and rate, shared between the replay loop and whoever controls it (one event loop).

    Args:
        rate: speed-up over recorded sim timing (0: as fast as possible).
        paused: start paused.
    """

    def __init__(self, rate: float = 1.0, *, paused: bool = False) -> None:
        self.rate = rate
        self.paused = paused
        self.sent = 0
        self.total = 0
        self.sim_time = 0.0
        self.start_s = 0.0
        self.end_s = 0.0
        self.done = False
        self._steps = 0
        self._changed = asyncio.Event()
        self.epoch = 0  # bumped whenever timing must be re-anchored (resume, rate change, step)

    def _touch(self) -> None:
        self.epoch += 1
        self._changed.set()

    def load(self, times: list[float]) -> None:
        """Know what is to be played: the planned messages' sim times (sets ``total``, ``start_s``, ``end_s``)."""
        self.total = len(times)
        if times:
            self.start_s, self.end_s = times[0], times[-1]

    def pause(self) -> None:
        """Stop publishing after the message in flight."""
        self.paused = True
        self._touch()

    def resume(self) -> None:
        """Go on from where playback stopped, at the recorded spacing from there."""
        self.paused = False
        self._touch()

    def toggle(self) -> None:
        """Pause if playing, resume if paused."""
        self.resume() if self.paused else self.pause()

    def step(self) -> None:
        """While paused, publish the next message (one per call)."""
        if self.paused:
            self._steps += 1
            self._touch()

    def set_rate(self, rate: float) -> None:
        """Change the speed-up from the next message on.

        Raises:
            InputError: a negative rate.
        """
        if not rate >= 0:
            raise InputError("playback", "rate", f"must be 0 (flat out) or more, not {rate}")
        self.rate = rate
        self._touch()

    async def wait_turn(self) -> bool:
        """Return once the next message may go: at once when playing, after a step or a resume when paused.
        Returns True when it went by a step (its timing is not the recorded one)."""
        while self.paused:
            if self._steps:
                self._steps -= 1
                return True
            self._changed.clear()
            await self._changed.wait()
        return False

    async def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of wall time, or less if a control changes the timing meanwhile."""
        self._changed.clear()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._changed.wait(), seconds)

    def state(self) -> PlaybackState:
        """The state as the control queryable answers it."""
        return PlaybackState(
            sim_time=self.sim_time,
            source="replay",
            paused=self.paused,
            rate=self.rate,
            sent=self.sent,
            total=self.total,
            start_s=self.start_s,
            end_s=self.end_s,
            done=self.done,
        )

    def apply(self, command: PlaybackCommand) -> PlaybackState:
        """Carry out one command and return the state after it."""
        if command.command == "pause":
            self.pause()
        elif command.command == "resume":
            self.resume()
        elif command.command == "toggle":
            self.toggle()
        elif command.command == "step":
            self.step()
        elif command.command == "rate":
            if command.rate is None:
                raise InputError("playback", "rate", "the 'rate' command needs a rate")
            self.set_rate(command.rate)
        return self.state()

    def render(self) -> str:
        """The progress line: ``[paused] t 123.4 / 350.2 s  rate 1.0x  4567/9763``."""
        mark = "[paused] " if self.paused else "[done]   " if self.done else "         "
        return (
            f"{mark}t {self.sim_time:7.1f} / {self.end_s:.1f} s  rate {self.rate:g}x  {self.sent}/{self.total}"
            "   (space pause/resume, -> step, up/down rate)"
        )


def control_handler(control: PlaybackControl) -> object:
    """The bus handler for :data:`CONTROL_KEY`: a :class:`PlaybackCommand` in, a :class:`PlaybackState` out."""

    async def handle(request: Sample) -> Message:
        return control.apply(decode(PlaybackCommand, request.payload, request.key))

    return handle


class KeyboardControls:
    """On a terminal: keys drive ``control`` (space, right arrow, up and down arrows); the terminal is put in
    cbreak mode (keys arrive at once, unechoed) and restored on exit. Off a terminal, nothing."""

    def __init__(self, control: PlaybackControl, stream: Any = None) -> None:
        self._control = control
        self._stream = stream if stream is not None else sys.stdin
        self._saved: list[object] | None = None
        self._pending = b""

    def __enter__(self) -> KeyboardControls:
        fd = self._fd()
        if fd is None:
            return self
        import termios
        import tty

        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        asyncio.get_running_loop().add_reader(fd, self._read, fd)
        return self

    def __exit__(self, *exc: object) -> None:
        fd = self._fd()
        if fd is None or self._saved is None:
            return
        import termios

        asyncio.get_running_loop().remove_reader(fd)
        termios.tcsetattr(fd, termios.TCSADRAIN, self._saved)  # type: ignore[arg-type]
        self._saved = None

    def _fd(self) -> int | None:
        try:
            fd = int(self._stream.fileno())
        except (AttributeError, OSError, ValueError):
            return None
        return fd if os.isatty(fd) else None

    def _read(self, fd: int) -> None:
        self._pending += os.read(fd, 64)
        for key in self._keys():
            self.press(key)

    def _keys(self) -> Iterator[str]:
        names = {b" ": "space", b"\n": "enter", b"\x1b[C": "right", b"\x1b[A": "up", b"\x1b[B": "down"}
        while self._pending:
            for raw, name in names.items():
                if self._pending.startswith(raw):
                    self._pending = self._pending[len(raw) :]
                    yield name
                    break
            else:
                if self._pending.startswith(b"\x1b") and len(self._pending) < 3:
                    return  # the rest of an arrow key is on its way
                self._pending = self._pending[1:]  # any other key: ignored

    def press(self, key: str) -> None:
        """Act on one key: ``space`` (pause or resume), ``enter`` (resume), ``right`` (step), ``up``, ``down``."""
        control = self._control
        if key == "space":
            control.toggle()
        elif key == "enter":
            control.resume()
        elif key == "right":
            control.step()
        elif key == "up":
            control.set_rate((control.rate or 1.0) * _RATE_STEP)
        elif key == "down":
            control.set_rate((control.rate or 1.0) / _RATE_STEP)
