"""What a loop component asks of the world while it handles one input: the generator protocol of the loop.

A component's handler is a generator (as HTTPX's auth flows are): it yields requests and receives their results,
and does no I/O itself. The loop (``runtime/loop.py``) turns :class:`Emit` into a numbered :class:`Publish`, routes
it to the components that consume its key, and passes :class:`Query` and :class:`Offload` out to its driver: the
live driver asks the robot over the bus and runs slow work in a thread; the replay driver answers from the
recording and runs the work inline. So the same code decides live and in replay.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any, TypeVar

from runtime.messages import Message

__all__ = ["Emit", "Flow", "Offload", "Publish", "Query", "Request", "run_flow"]

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Emit:
    """A component's output: ``message`` on ``key`` (``layer/name``) as ``source``; the loop numbers it."""

    key: str
    message: Message
    source: str


@dataclass(frozen=True, slots=True)
class Publish:
    """The loop's output to put on the bus: numbered (``seq``) and signed (``source``)."""

    key: str
    message: Message


@dataclass(frozen=True, slots=True)
class Query:
    """Ask the robot's queryable ``key`` (``effect/run_graph``); the result is an ``EffectReply``.

    ``timeout_s`` bounds the network round trip only: whatever comes back (an answer or a timeout) is recorded as
    the reply, so replay gives the loop the same one.
    """

    key: str
    request: Message
    timeout_s: float = 10.0


@dataclass(frozen=True, slots=True)
class Offload:
    """Pure but slow work (re-learning a model): live it runs in a worker thread, in replay inline."""

    work: Callable[[], Any]


Request = Emit | Publish | Query | Offload
#: A handler: yields requests, receives their results (None for an Emit), returns its value.
Flow = Generator[Any, Any, T]


def run_flow(flow: Flow[T], answer: Callable[[Any], Any]) -> T:
    """Run ``flow`` to its end synchronously, ``answer(request)`` giving each request's result."""
    try:
        request = next(flow)
        while True:
            request = flow.send(answer(request))
    except StopIteration as stop:
        return stop.value  # type: ignore[no-any-return]
