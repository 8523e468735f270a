"""Components in processes of their own (the planner, the analysis, the model manager), and the daemon's wait.

By default every component is a step of the daemon's one :class:`~arcus.runtime.loop.dataflow.Loop`. A component
*apart* (``arcus component NAME``, ``arcus run --apart NAME``) runs the same pure step in another process: it
takes its inputs from the bus, publishes what it decides (numbered by itself, per source, as the loop numbers a
component's outputs) and then its **frontier** (``frontier/<name>``): the input it has handled and the outputs it
published for it, in their order. The daemon's loop, having published the input, waits (a flow's
:class:`~arcus.runtime.loop.flow.Await`) until that frontier and each output it lists have come, then routes those
outputs as its own: the one order of the loop is kept, so the decisions are those of a single process
(docs/architecture.md, "Components apart").

A component apart follows the model from the daemon's snapshot (``model/snapshot``) on: the planner from
``model/changes`` (a problem waits until the model has reached its version), the analysis from the changes it is
given, the model manager by applying the operations it is given. A component apart that goes away (its liveliness
token drops) ends the running mission ``other-outcome`` with the reason; a mission is not started while one is
missing.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any, Protocol

import structlog

from arcus.runtime import ports
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import decoded, sample_source
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.loop.dataflow import OPS, build_analysis, build_planner
from arcus.runtime.loop.flow import Await, Driver, Emit, Publish, Query, run_flow_async
from arcus.runtime.messages import (
    EffectReply,
    Frontier,
    Message,
    ModelChange,
    ModelOp,
    PlanMessage,
    Problem,
    Produced,
    Snapshot,
    SnapshotRequest,
    decode,
)
from arcus.runtime.model.knowledge import Knowledge, knowledge_from_json
from arcus.runtime.model.manager import ModelManager
from arcus.runtime.model.replica import Replica
from arcus.runtime.ports import Bus, LivelinessChange, Sample
from arcus.runtime.settings import ArcusSettings

__all__ = ["APART_KEYS", "ApartOutputs", "follow_apart", "frontier_key", "run_component"]

#: Per component that can run apart: the keys it consumes (relative) and what it publishes, by key.
APART_KEYS: dict[str, tuple[tuple[str, ...], dict[str, type[Message]]]] = {
    "planner": (("analysis/problems",), {"plan/plans": PlanMessage}),
    "analysis": (("model/changes",), {"analysis/problems": Problem, "analysis/ops": ModelOp}),
    "model_manager": (OPS, {"model/changes": ModelChange}),
}
#: What a component apart consumes, by key (its inputs, and the changes the planner follows).
_INPUT_TYPES: dict[str, type[Message]] = dict.fromkeys(OPS, ModelOp) | {
    "model/changes": ModelChange,
    "analysis/problems": Problem,
}
#: How long the daemon waits for a component apart that holds its token and does not answer (wall seconds): then it
#: counts as gone. Only a hung process gets here; the decisions of a working one never depend on it.
ANSWER_TIMEOUT_S = 120.0
#: Frontiers and outputs kept for inputs the loop has not asked about (a bound against growth, not a design point).
_KEPT = 10_000
log = structlog.get_logger(component="apart")


def frontier_key(name: str) -> str:
    """Where component ``name`` says how far it has consumed (relative)."""
    return f"frontier/{name}"


def _rel(key: str) -> tuple[str, str]:
    layer, name = key.split("/", 1)
    return layer, name


# --- the daemon's side --------------------------------------------------------------------------------------------


class ApartOutputs:
    """The daemon's side: what the components apart published, and how far each has consumed, as it arrives."""

    def __init__(self, names: frozenset[str], on_lost: Callable[[str], None]) -> None:
        self.names = names
        self._on_lost = on_lost  # told when a component's token goes (the loop ends a running mission)
        self._outputs: dict[tuple[str, int], tuple[str, Message]] = {}  # (source, seq) -> (key, message)
        self._frontiers: dict[str, dict[tuple[str, str, int], Frontier]] = {n: {} for n in names}
        self._alive: dict[str, bool] = dict.fromkeys(names, False)
        self._lost_said: set[str] = set()  # gone, and the loop told (once per going)
        self._arrived = asyncio.Event()
        self.rejections = RejectionLog(log, "apart_rejected")

    def alive(self, name: str) -> bool:
        """Whether ``name`` holds its liveliness token."""
        return self._alive.get(name, False)

    def missing(self) -> list[str]:
        """The components apart not running now."""
        return sorted(n for n in self.names if not self._alive[n])

    async def present(self, grace_s: float) -> list[str]:
        """The components apart still missing after waiting up to ``grace_s`` wall seconds for them."""
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(grace_s):
                while self.missing():
                    self._arrived.clear()
                    await self._arrived.wait()
        return self.missing()

    def take(self, sample: Sample, relative: str) -> None:
        """One sample of an output or frontier key; anything that does not parse, or a frontier that is not its
        component's, is logged with its key and source and dropped."""
        try:
            self._take(sample, relative)
        except InputError as exc:
            self.rejections.rejected(sample.key, sample_source(sample.payload), str(exc))
            return
        self._arrived.set()

    def _take(self, sample: Sample, relative: str) -> None:
        for name in self.names:
            if relative == frontier_key(name):
                frontier = decode(Frontier, sample.payload, sample.key)
                if frontier.source != name:
                    raise InputError(sample.key, "source", f"{frontier.source!r} is not {name!r}")
                kept = self._frontiers[name]
                kept[(frontier.consumed_key, frontier.consumed_source, frontier.consumed_seq)] = frontier
                if len(kept) > _KEPT:
                    del kept[next(iter(kept))]
                return
            cls = APART_KEYS[name][1].get(relative)
            if cls is not None:
                message = decode(cls, sample.payload, sample.key)
                self._outputs[(message.source, message.seq)] = (relative, message)
                if len(self._outputs) > _KEPT:
                    del self._outputs[next(iter(self._outputs))]
                return

    def liveliness(self, name: str, change: LivelinessChange) -> None:
        """Component ``name``'s token came or went."""
        self._alive[name] = change.alive
        if change.alive:
            self._lost_said.discard(name)
        elif name not in self._lost_said:
            self._on_lost(name)
        self._arrived.set()

    async def wait(self, request: Await) -> list[tuple[str, Message]] | None:
        """What ``request.component`` published for ``request.message``, in its order, once its frontier has
        passed it; None when it went away (or held its token without answering for :data:`ANSWER_TIMEOUT_S`)."""
        name, message = request.component, request.message
        consumed = (request.key, message.source, message.seq)
        try:
            async with asyncio.timeout(ANSWER_TIMEOUT_S):
                while True:
                    frontier = self._frontiers[name].get(consumed)
                    if frontier is not None and all(self._has(p) for p in frontier.outputs):
                        del self._frontiers[name][consumed]
                        return [self._outputs.pop((p.source, p.seq)) for p in frontier.outputs]
                    if not self._alive[name]:
                        break
                    self._arrived.clear()
                    await self._arrived.wait()
        except TimeoutError:
            log.warning("apart_unanswered", component=name, key=request.key, seq=message.seq)
        self._lost_said.add(name)
        return None

    def claim_loss(self, name: str) -> bool:
        """Whether the loop is still to be told that ``name`` went away (once per going; not if it is back)."""
        if self._alive[name] or name in self._lost_said:
            return False
        self._lost_said.add(name)
        return True

    def _has(self, produced: Produced) -> bool:
        got = self._outputs.get((produced.source, produced.seq))
        return got is not None and got[0] == produced.key


async def follow_apart(bus: Bus, apart: ApartOutputs, ready: Callable[[], None]) -> None:
    """Feed ``apart`` from the bus until cancelled: the components' outputs and frontiers, and their tokens."""
    keys = bus.keys
    relative = {frontier_key(n) for n in apart.names} | {k for n in apart.names for k in APART_KEYS[n][1]}
    async with contextlib.AsyncExitStack() as stack:
        stream = await stack.enter_async_context(bus.subscribe(*(keys.key(*_rel(k)) for k in sorted(relative))))
        watches = {n: await stack.enter_async_context(bus.watch_alive(keys.alive(n))) for n in apart.names}
        async with asyncio.TaskGroup() as group:
            for name, watch in watches.items():
                group.create_task(_watch(name, watch, apart))
            ready()
            async for sample in stream:
                apart.take(sample, keys.relative(sample.key))


async def _watch(name: str, watch: Any, apart: ApartOutputs) -> None:
    async for change in watch:
        apart.liveliness(name, change)


# --- the component's side -----------------------------------------------------------------------------------------


class _Step(Protocol):
    """One component's step apart: ``handle`` one input (in the loop's order); what it emits."""

    follows_changes: bool  # it also reads model/changes, not as an input (the planner)

    def start(self, model: Knowledge) -> None: ...

    def follow(self, change: ModelChange) -> None: ...

    async def handle(self, key: str, message: Message) -> list[Emit]: ...


class _Planner:
    """The planner: a problem waits until the model has reached its version, then is planned as in the loop."""

    follows_changes = True

    def __init__(self, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self._planner = build_planner(env, settings, clock)
        self._replica = Replica()
        self._waiting: dict[int, ModelChange] = {}
        self._advanced = asyncio.Event()
        self._answer: Driver[Any] = Driver(
            publish=_no_publish, query=_no_query, offload=lambda request: asyncio.to_thread(request.work)
        )

    def start(self, model: Knowledge) -> None:
        self._replica.model = model
        self._planner.track(model)

    def follow(self, change: ModelChange) -> None:
        if change.version <= self._replica.model.version:
            return  # already in the snapshot
        self._waiting[change.version] = change
        while self._replica.model.version + 1 in self._waiting:
            self._planner.track(self._replica.apply(self._waiting.pop(self._replica.model.version + 1)))
        self._advanced.set()

    async def handle(self, key: str, message: Message) -> list[Emit]:
        assert isinstance(message, Problem)
        while self._replica.model.version < message.version:
            self._advanced.clear()
            await self._advanced.wait()
        plan = await run_flow_async(self._planner.on_problem(message), self._answer)
        return [Emit("plan/plans", plan, self._planner.name)] if plan is not None else []


class _Analysis:
    """The analysis: each change it is given applied to its copy of the model, then its analyzers run on it."""

    follows_changes = False

    def __init__(self, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self._analysis = build_analysis(env, settings, clock)
        self._replica = Replica()

    def start(self, model: Knowledge) -> None:
        self._replica.model = model

    def follow(self, change: ModelChange) -> None:
        pass

    async def handle(self, key: str, message: Message) -> list[Emit]:
        assert isinstance(message, ModelChange)
        now = self._replica.model.version
        if message.version <= now:
            return []  # already in the snapshot it started from
        if message.version != now + 1:
            raise InputError(key, "version", f"{message.version} does not follow the model's {now}")
        return self._analysis.on_change(self._replica.apply(message), message)


class _Manager:
    """The model manager: each operation it is given applied and announced, from the daemon's snapshot on."""

    follows_changes = False

    def __init__(self, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self._manager = ModelManager()

    def start(self, model: Knowledge) -> None:
        self._manager.model = model

    def follow(self, change: ModelChange) -> None:
        pass

    async def handle(self, key: str, message: Message) -> list[Emit]:
        assert isinstance(message, ModelOp)
        return [Emit("model/changes", self._manager.apply(key, message), self._manager.name)]


_STEPS: dict[str, Callable[[EnvMap, ArcusSettings, ports.Clock], _Step]] = {
    "planner": _Planner,
    "analysis": _Analysis,
    "model_manager": _Manager,
}


def _no_query(request: Query) -> EffectReply:
    raise TypeError(f"a component apart asks the robot nothing, not {request!r}")


def _no_publish(request: Publish) -> None:
    raise TypeError(f"a component apart returns its outputs, it does not publish {request!r}")


class _Numbered:
    """A component's own count of what it publishes (``seq`` per source, as the loop numbers outputs), and its
    frontiers' count apart from them (a frontier is no decision)."""

    def __init__(self, bus: Bus, name: str) -> None:
        self._bus = bus
        self._name = name
        self._seq: dict[str, int] = {}  # per source of its outputs
        self._frontiers = 0

    async def frontier(self, consumed_key: str, consumed: Message, emits: list[Emit]) -> None:
        """Publish ``emits`` (the outputs for ``consumed``), then the frontier that lists them."""
        outputs = []
        for e in emits:
            self._seq[e.source] = self._seq.get(e.source, 0) + 1
            outputs.append(await self._send(e.key, e.message, e.source, self._seq[e.source]))
        frontier = Frontier(
            sim_time=consumed.sim_time,
            consumed_key=consumed_key,
            consumed_source=consumed.source,
            consumed_seq=consumed.seq,
            outputs=outputs,
        )
        self._frontiers += 1
        await self._send(frontier_key(self._name), frontier, self._name, self._frontiers)

    async def _send(self, key: str, message: Message, source: str, seq: int) -> Produced:
        out = message.model_copy(update={"seq": seq, "source": source})
        await self._bus.publish(self._bus.keys.key(*_rel(key)), out, source)
        return Produced(key=key, source=source, seq=seq)


async def run_component(
    bus: Bus, name: str, env: EnvMap, settings: ArcusSettings, ready: asyncio.Event | None = None, *, clock: ports.Clock
) -> None:
    """Run component ``name`` apart on ``bus`` until cancelled: its inputs in, its outputs and frontiers out.

    It starts from the daemon's model snapshot (the daemon must be running) and holds its liveliness token
    (``alive/<name>``) once subscribed, so the daemon starts missions only then. An input that does not parse is
    logged with its key and source and dropped; one the step fails on is logged and answered with an empty frontier.
    """
    step = _STEPS[name](env, settings, clock)
    inputs, _outputs = APART_KEYS[name]
    keys = bus.keys
    exprs = {*inputs, "model/changes"} if step.follows_changes else set(inputs)
    numbered = _Numbered(bus, name)
    rejections = RejectionLog(log, "input_rejected")
    async with contextlib.AsyncExitStack() as stack:
        stream = await stack.enter_async_context(bus.subscribe(*(keys.key(*_rel(k)) for k in sorted(exprs))))
        step.start(await _snapshot(bus))
        await stack.enter_async_context(bus.alive(name))
        if ready is not None:
            ready.set()
        queue: asyncio.Queue[tuple[str, Message]] = asyncio.Queue()

        async def handle_inputs() -> None:
            while True:
                key, message = await queue.get()
                try:
                    emits = await step.handle(key, message)
                except Exception as exc:  # one input's failure, never the component's; the daemon is told
                    log.exception("input_failed", key=key, seq=message.seq, error=type(exc).__name__)
                    emits = []
                await numbered.frontier(key, message, emits)

        async with asyncio.TaskGroup() as group:
            group.create_task(handle_inputs())
            async for sample in stream:
                relative = keys.relative(sample.key)
                message = decoded(sample, _INPUT_TYPES[relative], rejections)  # only the keys subscribed come
                if message is None:
                    continue
                if step.follows_changes and isinstance(message, ModelChange):
                    step.follow(message)
                if relative in inputs:
                    queue.put_nowait((relative, message))


async def _snapshot(bus: Bus) -> Knowledge:
    """The daemon's model now (``model/snapshot``)."""
    try:
        sample = await bus.query(bus.keys.key("model", "snapshot"), SnapshotRequest(sim_time=0.0), 5.0)
    except BusError as exc:
        raise BusError(f"no daemon answers model/snapshot on run {bus.keys.run_id} ({exc})") from exc
    return knowledge_from_json(decode(Snapshot, sample.payload, sample.key).model)
