"""What a loop component asks of the world while it handles one input: the generator protocol of the loop.

A component's handler is a generator (as HTTPX's auth flows are): it yields requests and receives their results,
and does no I/O itself. The loop (``runtime/loop/dataflow.py``) turns :class:`Emit` into a numbered :class:`Publish`,
routes it to the components that consume its key, and passes :class:`Query` and :class:`Offload` out to its driver: the
live driver asks the robot over the bus and runs slow work in a thread; the replay driver answers from the
recording and runs the work inline. So the same code decides live and in replay.

The trampoline (start the generator, send each result back, catch its return) is written once, in :func:`step`.
:func:`drive` runs a flow inside another (the loop handles its components' emits and passes the rest out);
:func:`run_flow` and :func:`run_flow_async` run one at the edge, with a :class:`Driver` (or any function) answering
each request: the live loop's asynchronously over the bus, regress's and the tests' synchronously.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Generator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from arcus.runtime.messages import EffectExchange, EffectReply, Message

__all__ = [
    "Answered",
    "Await",
    "Done",
    "Driver",
    "Emit",
    "Flow",
    "Offload",
    "Publish",
    "Query",
    "Request",
    "drive",
    "exchange",
    "inline",
    "passed_out",
    "run_flow",
    "run_flow_async",
    "step",
]

T = TypeVar("T")
R = TypeVar("R")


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


@dataclass(frozen=True, slots=True)
class Await:
    """Wait for ``component``, running in a process of its own, to handle ``message`` (just published on ``key``).

    The result is an :class:`Answered`: what the component published for it, in its order (possibly nothing), and
    the executor's reply to a mission start; or None when the component went away before it had handled it. The
    loop passes nothing further meanwhile: this is how a component apart keeps the one order of the loop
    (docs/architecture.md, "Components apart").
    """

    component: str
    key: str
    message: Message


@dataclass(frozen=True, slots=True)
class Answered:
    """What a component apart published for one input (``[(key, message), ...]`` in its order), and its reply
    (the executor's to a mission start; None otherwise)."""

    outputs: list[tuple[str, Message]]
    reply: EffectReply | None = None


Request = Emit | Publish | Query | Offload | Await
#: A handler: yields requests, receives their results (None for an Emit), returns its value.
Flow = Generator[Any, Any, T]


@dataclass(frozen=True, slots=True)
class Done(Generic[T]):
    """A flow that has finished, with its return value."""

    value: T


def exchange(query: Query, reply: EffectReply) -> EffectExchange:
    """The record of one query of the robot and its reply (``tactic/effects``: replay answers from it)."""
    return EffectExchange(
        sim_time=query.request.sim_time,
        effect=query.key,
        request=query.request.model_dump(exclude={"seq", "source", "schema_version"}),
        reply=reply,
    )


def step(flow: Flow[T], result: Any = None) -> Any:
    """Resume ``flow`` with ``result`` (None to start it); return its next request, or :class:`Done` at its end.

    The one place a flow is advanced: every driver below loops over it.
    """
    try:
        return flow.send(result)
    except StopIteration as stop:
        return Done(stop.value)


def drive(flow: Flow[T], handle: Callable[[Any], Flow[Any]]) -> Flow[T]:
    """Run ``flow`` inside a flow: each request is handled by the flow ``handle(request)``, whose value is its result.

    What the handler yields goes out to whoever runs this flow (the loop numbers a component's emits this way and
    passes its queries on).
    """
    result: Any = None
    while not isinstance(request := step(flow, result), Done):
        result = yield from handle(request)
    return request.value  # type: ignore[no-any-return]


def passed_out(request: Any) -> Flow[Any]:
    """The handler that passes ``request`` out unchanged and gives back what it is answered."""
    return (yield request)


def inline(request: Offload) -> Any:
    """Do offloaded work here and now (replay and the tests; live it goes to a thread)."""
    return request.work()


def _answered(value: Any) -> Flow[Any]:
    return value
    yield  # a generator that yields nothing: the answer is already there


def run_flow(flow: Flow[T], answer: Callable[[Any], Any]) -> T:
    """Run ``flow`` to its end synchronously, ``answer(request)`` giving each request's result."""
    end = step(drive(flow, lambda request: _answered(answer(request))))
    assert isinstance(end, Done)  # every request was answered inside
    return end.value  # type: ignore[no-any-return]


async def run_flow_async(flow: Flow[T], answer: Callable[[Any], Awaitable[Any]]) -> T:
    """Run ``flow`` to its end, awaiting ``answer(request)`` for each request's result (the live loop's driver)."""
    result: Any = None
    while not isinstance(request := step(flow, result), Done):
        result = await answer(request)
    return request.value  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class Driver(Generic[R]):
    """How one driver answers the requests that leave the loop, by kind; call it with a request.

    Live, each answer is awaitable (publish on the bus, ask the robot, work in a thread); in replay and the tests it
    is the value itself (record it, the recorded reply, the work done inline).
    """

    publish: Callable[[Publish], R]
    query: Callable[[Query], R]
    offload: Callable[[Offload], R]
    wait: Callable[[Await], R] | None = None

    def __call__(self, request: Any) -> R:
        """The answer to ``request``.

        Raises:
            TypeError: for anything but a Publish, a Query, an Offload or, to a driver that waits on components
                apart, an Await (an Emit never leaves the loop).
        """
        if isinstance(request, Publish):
            return self.publish(request)
        if isinstance(request, Query):
            return self.query(request)
        if isinstance(request, Offload):
            return self.offload(request)
        if isinstance(request, Await) and self.wait is not None:
            return self.wait(request)
        raise TypeError(f"a driver is asked only Publish, Query, Offload (and Await, live), not {request!r}")
