"""The ports the core is written against: the message bus and the clock.

Each adapter implements one of these and is the only module that imports its library: ``ZenohBus``
(``runtime/bus/zenoh_bus.py``), ``MemoryBus`` (``runtime/bus/memory_bus.py``, unit tests only), ``McapRecorder``
(``recordings/mcap_recorder.py``), ``SystemClock`` and ``ManualClock`` (``runtime/clock.py``).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass
from typing import Protocol, TypeVar

from arcus.runtime.messages import Keys, Message

__all__ = ["Bus", "Clock", "LivelinessChange", "QueryHandler", "Sample", "Subscription"]


@dataclass(frozen=True, slots=True)
class Sample:
    """A message as it arrived: its key, raw JSON payload, schema name and arrival wall time (ns)."""

    key: str
    payload: bytes
    schema: str
    wall_ns: int


@dataclass(frozen=True, slots=True)
class LivelinessChange:
    """A liveliness token appeared (``alive``) or went away."""

    key: str
    alive: bool


T_co = TypeVar("T_co", covariant=True)


class Subscription(Protocol[T_co]):
    """An async stream of received items; closing it undeclares the subscriber."""

    def __aiter__(self) -> AsyncIterator[T_co]:
        """Iterate over items as they arrive."""
        ...

    def drain(self) -> Sequence[T_co]:
        """Return what has arrived and not been taken yet, without waiting."""
        ...

    async def aclose(self) -> None:
        """Stop receiving."""
        ...


#: A queryable's handler: receives the request sample, returns the reply message.
QueryHandler = Callable[[Sample], Awaitable[Message]]


class Bus(Protocol):
    """Publish, subscribe, query and serve queries under one run's keys."""

    keys: Keys

    async def publish(self, key: str, message: Message, source: str) -> Message:
        """Publish ``message`` on ``key`` as ``source``; returns what was sent.

        Sets ``seq``, one count per source across keys, unless the message already carries one (the loop numbers
        its own outputs, so that a replay numbers them alike).
        """
        ...

    def publish_now(self, key: str, message: Message, source: str) -> Message:
        """:meth:`publish`, from any thread and without the event loop (the robot's physics thread publishes its
        telemetry this way, so a lockstep tick costs no hop to the loop's thread)."""
        ...

    def subscribe(self, key_expr: str, *more: str) -> AbstractAsyncContextManager[Subscription[Sample]]:
        """Receive every sample matching ``key_expr`` (or any of ``more``) until the context exits.

        Samples of all the expressions come through one stream, in the order they arrived.
        """
        ...

    def listen(self, key_expr: str, callback: Callable[[Sample], None]) -> AbstractAsyncContextManager[None]:
        """Call ``callback`` with every sample matching ``key_expr`` until the context exits, on the bus's own thread
        (not the event loop's): it must not block and must be safe from any thread (lockstep's release goes straight
        to the robot's physics thread this way)."""
        ...

    async def query(self, key: str, message: Message, timeout: float = 5.0) -> Sample:
        """Send ``message`` to the queryable on ``key`` and return its first reply.

        Raises:
            BusError: when nobody answers within ``timeout`` wall seconds.
        """
        ...

    def serve(self, key: str, handler: QueryHandler) -> AbstractAsyncContextManager[None]:
        """Answer queries on ``key`` with ``handler`` until the context exits."""
        ...

    def alive(self, component: str) -> AbstractAsyncContextManager[None]:
        """Hold a liveliness token for ``component`` until the context exits."""
        ...

    def watch_alive(self, key_expr: str) -> AbstractAsyncContextManager[Subscription[LivelinessChange]]:
        """Receive liveliness tokens appearing and going under ``key_expr`` (present ones first)."""
        ...


class Clock(Protocol):
    """Wall time, for what the loop reports about itself and never decides on (``*_wall_*`` fields, planning time).

    The driver injects it: the composition root a ``SystemClock``, regress and the tests a ``ManualClock``. No
    component reads the machine's clock itself, so a replay is the same code with another clock.
    """

    def wall_ns(self) -> int:
        """Nanoseconds since the epoch, now."""
        ...

    def monotonic_s(self) -> float:
        """Seconds on a clock that never goes back, to measure how long something took."""
        ...
