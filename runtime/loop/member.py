"""A component's side apart (``arcus component NAME``): the same pure step, its inputs from the bus.

Each component apart consumes its inputs one at a time in the loop's order and, for each, publishes its outputs
(numbered by itself, per source) and then its frontier (``frontier/<name>``), which the daemon waits for
(:mod:`arcus.runtime.loop.apart`). Two kinds:

- **Followers** take every message on their input keys, as the loop would route it: the planner (problems; it
  follows ``model/changes`` too, and a problem waits until the model has reached its version), the analysis (each
  change applied to its copy of the model, then its analyzers) and the model manager (each operation applied).
- **Turn takers** hold what comes on their input keys until the loop hands it over on ``turn/<name>``, and handle
  only that: a probe or gauge (the loop may give it less than the robot sends: nothing after a mission's end) and
  the executor (told which of its handlers, and the loop's time; it asks the robot itself and publishes each
  exchange on ``tactic/effects``, as the loop does for it inside).

Every component apart starts from the daemon's model snapshot (``model/snapshot``) and with the memory of a fresh
one (a planner numbers its plans from p1, an executor its graphs from g1).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any

import structlog

from arcus.runtime import ports
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import decoded
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.loop.apart import APART_KEYS, INPUT_TYPES, frontier_key
from arcus.runtime.loop.flow import Driver, Emit, Flow, Offload, Publish, Query, drive, exchange, run_flow_async
from arcus.runtime.loop.live import ask
from arcus.runtime.loop.parts import TURNED, build_analysis, build_executor, build_planner, build_stages, turn_key
from arcus.runtime.loop.stage import StageRunner
from arcus.runtime.messages import (
    EffectReply,
    Frontier,
    LoopInput,
    Message,
    ModelChange,
    ModelOp,
    PlanMessage,
    Problem,
    Produced,
    Snapshot,
    SnapshotRequest,
    Turn,
    decode,
)
from arcus.runtime.model.knowledge import Knowledge, knowledge_from_json
from arcus.runtime.model.manager import ModelManager
from arcus.runtime.model.replica import Replica
from arcus.runtime.ports import Bus
from arcus.runtime.settings import ArcusSettings

__all__ = ["run_component"]

log = structlog.get_logger(component="apart")
#: What one input gave: the outputs, and the reply to a mission start (the executor's; None otherwise).
Handled = tuple[list[Emit], EffectReply | None]


class _Step:
    """One component's step apart: ``handle`` one input (in the loop's order); what it emits. By default it starts
    from nothing of the snapshot and follows no changes besides its inputs."""

    follows_changes = False  # it also reads model/changes, not as an input (the planner)
    inbox: Inbox | None = None  # a turn taker's: what came on its input keys, until the loop hands it over

    def start(self, model: Knowledge) -> None:
        """Start from the daemon's model."""

    def follow(self, change: ModelChange) -> None:
        """A change on model/changes (only a step that ``follows_changes`` is given them)."""

    async def handle(self, key: str, message: Message) -> Handled:
        """What one input gives."""
        raise NotImplementedError


class _Planner(_Step):
    """The planner: a problem waits until the model has reached its version, then is planned as in the loop."""

    follows_changes = True

    def __init__(self, bus: Bus, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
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

    async def handle(self, key: str, message: Message) -> Handled:
        assert isinstance(message, Problem)
        while self._replica.model.version < message.version:
            self._advanced.clear()
            await self._advanced.wait()
        plan = await run_flow_async(self._planner.on_problem(message), self._answer)
        return ([Emit("plan/plans", plan, self._planner.name)] if plan is not None else []), None


def _next(replica: Replica, key: str, change: ModelChange) -> Knowledge | None:
    """The model after ``change`` (None: the snapshot had it already); InputError for one out of order."""
    now = replica.model.version
    if change.version <= now:
        return None
    if change.version != now + 1:
        raise InputError(key, "version", f"{change.version} does not follow the model's {now}")
    return replica.apply(change)


class _Analysis(_Step):
    """The analysis: each change it is given applied to its copy of the model, then its analyzers run on it."""

    def __init__(self, bus: Bus, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self._analysis = build_analysis(env, settings, clock)
        self._replica = Replica()

    def start(self, model: Knowledge) -> None:
        self._replica.model = model

    async def handle(self, key: str, message: Message) -> Handled:
        assert isinstance(message, ModelChange)
        model = _next(self._replica, key, message)
        return (self._analysis.on_change(model, message) if model is not None else []), None


class _Manager(_Step):
    """The model manager: each operation it is given applied and announced, from the daemon's snapshot on."""

    def __init__(self, bus: Bus, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self._manager = ModelManager()

    def start(self, model: Knowledge) -> None:
        self._manager.model = model

    async def handle(self, key: str, message: Message) -> Handled:
        assert isinstance(message, ModelOp)
        return [Emit("model/changes", self._manager.apply(key, message), self._manager.name)], None


class Inbox:
    """What came on a turn taker's input keys, held by (key, source, seq) until its turn (or a later one of the
    same key and source: the loop never handed it over, and never will)."""

    def __init__(self) -> None:
        self._held: dict[tuple[str, str, int], Message] = {}
        self._arrived = asyncio.Event()

    def put(self, key: str, message: Message) -> None:
        """Hold ``message`` (on ``key``) for its turn."""
        self._held[(key, message.source, message.seq)] = message
        self._arrived.set()

    async def take(self, turn: Turn) -> Message:
        """The input ``turn`` hands over, once it has come; what came before it on its key and source goes."""
        wanted = (turn.input_key, turn.input_source, turn.input_seq)
        while (message := self._held.pop(wanted, None)) is None:
            self._arrived.clear()
            await self._arrived.wait()
        passed = [k for k in self._held if k[:2] == wanted[:2] and k[2] < turn.input_seq]
        for k in passed:
            del self._held[k]
        return message


class _Stage(_Step):
    """A probe or a gauge: the input of each turn stepped as in the loop."""

    inbox: Inbox  # a turn taker's, always

    def __init__(self, name: str, bus: Bus, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        (stage,) = (s for s in build_stages(env) if s.name == name)
        self._runner = StageRunner(stage)
        self.inbox = Inbox()

    async def handle(self, key: str, message: Message) -> Handled:
        assert isinstance(message, Turn)
        given = await self.inbox.take(message)
        return [Emit(k, m, self._runner.name) for k, m in self._runner.step(given)], None


class _Executor(_Step):
    """The executor: in each turn, the handler it names, at the loop's time; it asks the robot itself."""

    inbox: Inbox  # a turn taker's, always

    def __init__(self, bus: Bus, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self._answer: Driver[Any] = Driver(
            publish=_no_publish, query=lambda request: ask(bus, request), offload=_no_offload
        )
        self._executor = build_executor(env, settings, clock)
        self._replica = Replica()
        self.inbox = Inbox()

    def start(self, model: Knowledge) -> None:
        self._replica.model = model

    async def handle(self, key: str, message: Message) -> Handled:
        assert isinstance(message, Turn)
        turn, executor = message, self._executor
        given = await self.inbox.take(turn) if turn.input_key else None
        if turn.call == "stop":
            return await self._run(executor.cancel_robot(turn.now))
        if turn.call == "plan" and isinstance(given, PlanMessage):
            return await self._run(executor.on_plan(given, turn.now))
        if turn.call == "change" and isinstance(given, ModelChange):
            model = _next(self._replica, turn.input_key, given)
            return await self._run(executor.on_change(model, given, turn.now)) if model is not None else ([], None)
        if isinstance(given, LoopInput):
            if turn.call == "start" and given.kind == "mission-start" and given.start is not None:
                return await self._run(executor.start(given.start, turn.now))
            if turn.call == "lost" and given.kind == "robot-lost":
                return await self._run(executor.robot_lost(turn.now))
            if turn.call == "lost" and given.kind == "component-lost":
                return await self._run(executor.component_lost(given.component or "", turn.now))
        raise InputError(key, "call", f"{turn.call!r} does not go with {turn.input_key!r}")

    async def _run(self, flow: Flow[Any]) -> Handled:
        """Run one handler: its emits kept in order, each query asked of the robot and recorded as the loop does."""
        emits: list[Emit] = []

        def kept(request: Any) -> Flow[Any]:
            if isinstance(request, Emit):
                emits.append(request)
                return None
            reply = yield request  # a query of the robot, asked by the driver
            emits.append(Emit("tactic/effects", exchange(request, reply), self._executor.name))
            return reply

        value = await run_flow_async(drive(flow, kept), self._answer)
        return emits, value if isinstance(value, EffectReply) else None


def _stage_step(name: str) -> Callable[[Bus, EnvMap, ArcusSettings, ports.Clock], _Step]:
    return lambda bus, env, settings, clock: _Stage(name, bus, env, settings, clock)


_STEPS: dict[str, Callable[[Bus, EnvMap, ArcusSettings, ports.Clock], _Step]] = {
    "planner": _Planner,
    "analysis": _Analysis,
    "model_manager": _Manager,
    "executor": _Executor,
    **{name: _stage_step(name) for name in TURNED - {"executor"}},
}


def _no_query(request: Query) -> EffectReply:
    raise TypeError(f"a component apart asks the robot nothing, not {request!r}")


def _no_offload(request: Offload) -> None:
    raise TypeError(f"the executor offloads no work, not {request!r}")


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

    async def frontier(self, consumed_key: str, consumed: Message, handled: Handled) -> None:
        """Publish the outputs for ``consumed``, then the frontier that lists them (and the reply, if any)."""
        emits, reply = handled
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
            reply=reply,
        )
        self._frontiers += 1
        await self._send(frontier_key(self._name), frontier, self._name, self._frontiers)

    async def _send(self, key: str, message: Message, source: str, seq: int) -> Produced:
        out = message.model_copy(update={"seq": seq, "source": source})
        await self._bus.publish(self._bus.keys.of(key), out, source)
        return Produced(key=key, source=source, seq=seq)


async def run_component(
    bus: Bus, name: str, env: EnvMap, settings: ArcusSettings, ready: asyncio.Event | None = None, *, clock: ports.Clock
) -> None:
    """Run component ``name`` apart on ``bus`` until cancelled: its inputs in, its outputs and frontiers out.

    It starts from the daemon's model snapshot (the daemon must be running) and holds its liveliness token
    (``alive/<name>``) once subscribed, so the daemon starts missions only then. An input that does not parse is
    logged with its key and source and dropped; one the step fails on is logged and answered with an empty frontier.
    """
    step = _STEPS[name](bus, env, settings, clock)
    held, _outputs = APART_KEYS[name]
    inbox = step.inbox
    inputs = (turn_key(name),) if inbox is not None else held
    exprs = {*inputs, *held, *(("model/changes",) if step.follows_changes else ())}
    numbered = _Numbered(bus, name)
    rejections = RejectionLog(log, "input_rejected")
    keys = bus.keys
    async with contextlib.AsyncExitStack() as stack:
        stream = await stack.enter_async_context(bus.subscribe(*(keys.of(k) for k in sorted(exprs))))
        step.start(await _snapshot(bus))
        await stack.enter_async_context(bus.alive(name))
        if ready is not None:
            ready.set()
        queue: asyncio.Queue[tuple[str, Message]] = asyncio.Queue()

        async def handle_inputs() -> None:
            while True:
                key, message = await queue.get()
                try:
                    handled = await step.handle(key, message)
                except Exception as exc:  # one input's failure, never the component's; the daemon is told
                    log.exception("input_failed", key=key, seq=message.seq, error=type(exc).__name__)
                    handled = [], None
                await numbered.frontier(key, message, handled)

        async with asyncio.TaskGroup() as group:
            group.create_task(handle_inputs())
            async for sample in stream:
                relative = keys.relative(sample.key)
                message = decoded(sample, INPUT_TYPES[relative], rejections)  # only the keys subscribed come
                if message is None:
                    continue
                if step.follows_changes and isinstance(message, ModelChange):
                    step.follow(message)
                if relative in inputs:
                    queue.put_nowait((relative, message))
                elif inbox is not None:
                    inbox.put(relative, message)


async def _snapshot(bus: Bus) -> Knowledge:
    """The daemon's model now (``model/snapshot``)."""
    try:
        sample = await bus.query(bus.keys.key("model", "snapshot"), SnapshotRequest(sim_time=0.0), 5.0)
    except BusError as exc:
        raise BusError(f"no daemon answers model/snapshot on run {bus.keys.run_id} ({exc})") from exc
    return knowledge_from_json(decode(Snapshot, sample.payload, sample.key).model)
