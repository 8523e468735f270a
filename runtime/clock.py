"""The clocks behind :class:`arcus.runtime.ports.Clock`: the system's for a live run, a manual one for the rest.

Wall time never decides anything in the loop; it only fills the fields whose names say so (``*_wall_s``,
``*_wall_ns``) and measures planning time. The composition root hands a :class:`SystemClock` to the live loop;
``arcus regress``, the unit tests and the benchmarks that replay pass a :class:`ManualClock`, which stands still
until it is told to move.
"""

from __future__ import annotations

import time

__all__ = ["ManualClock", "SystemClock"]


class SystemClock:
    """The machine's clocks: ``time.time_ns`` for wall time, ``time.perf_counter`` for elapsed time."""

    def wall_ns(self) -> int:
        """Nanoseconds since the epoch, now."""
        return time.time_ns()

    def monotonic_s(self) -> float:
        """Seconds on a clock that never goes back (only differences mean anything)."""
        return time.perf_counter()


class ManualClock:
    """A clock that moves only when :meth:`advance` is called (Trio's ``MockClock`` in the small)."""

    def __init__(self, wall_ns: int = 0, monotonic_s: float = 0.0) -> None:
        self._wall_ns = wall_ns
        self._monotonic_s = monotonic_s

    def wall_ns(self) -> int:
        """The wall time it was set to, in nanoseconds since the epoch."""
        return self._wall_ns

    def monotonic_s(self) -> float:
        """The elapsed-time reading it was set to."""
        return self._monotonic_s

    def advance(self, seconds: float) -> None:
        """Move both readings ``seconds`` forward."""
        self._monotonic_s += seconds
        self._wall_ns += round(seconds * 1e9)
