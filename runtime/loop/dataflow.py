"""The loop: probes, gauges, the model manager, analyzers, planner and executor as one deterministic dataflow.

:class:`Loop` is pure. Every component is a step over its own state and one input; the loop routes each output to
the components that consume its key, in one fixed order (first in, first out; the consumers of a key in the order
below), numbers it (``seq``, one count per source), and hands it out to be published. Its inputs are the robot's
telemetry (``feed``), a mission start (``start``) and the robot going away (``robot_lost``); queries of the robot
and slow work go out as :mod:`arcus.runtime.loop.flow` requests. Two drivers run it: :func:`run_loop` live over a Bus,
and ``recordings/regress.py`` from a recording. Both build it with :func:`build_loop`, so the daemon and the replay are
the same code.

Inputs that are not telemetry are recorded on ``loop/inputs`` with how many robot messages came before them, every
query and its reply on ``tactic/effects``: with the robot's own messages (numbered by the robot, one count across
keys), that is everything a replay needs to feed the loop the same inputs in the same order.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import Awaitable, Iterable
from typing import Any

import structlog

from arcus.analyzers.component import AnalysisComponent
from arcus.analyzers.drift import DriftAnalyzer
from arcus.analyzers.energy import EnergyPredictor
from arcus.analyzers.mission import MissionAnalyzer
from arcus.gauges.battery import BatteryGauge
from arcus.gauges.ig import InstructionGauge
from arcus.gauges.location import LocationGauge
from arcus.gauges.obstacle import ObstacleGauge
from arcus.probes.battery import BatteryProbe
from arcus.probes.ig import InstructionProbe
from arcus.probes.location import LocationProbe
from arcus.probes.scan import ScanProbe
from arcus.runtime import ports
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import sample_source
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.loop.flow import Driver, Emit, Flow, Publish, Query, drive, run_flow_async
from arcus.runtime.loop.stage import Stage, StageRunner
from arcus.runtime.messages import (
    ROBOT,
    Battery,
    Clock,
    EffectExchange,
    EffectReply,
    IgEvent,
    LoopInput,
    Message,
    MissionStart,
    ModelChange,
    ModelOp,
    PlanMessage,
    Pose,
    Problem,
    Scan,
    Scene,
    Tick,
    decode,
)
from arcus.runtime.model.adaptation import OpenProblem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.manager import ModelManager
from arcus.runtime.planning.component import PlannerComponent
from arcus.runtime.planning.replanner import Replanner
from arcus.runtime.ports import Bus, Sample
from arcus.runtime.settings import ArcusSettings
from arcus.tactics.base import NO_ANSWER
from arcus.tactics.executor import MissionExecutor

__all__ = ["DAEMON", "TELEMETRY", "Loop", "TelemetryOrder", "build_loop", "build_stages", "run_loop"]

#: The loop's own source (its lockstep markers and input records).
DAEMON = "daemon"
#: The robot's telemetry the loop consumes, by key, with its message type.
TELEMETRY: dict[str, type[Message]] = {
    "sim/clock": Clock,
    "sim/pose": Pose,
    "sim/battery": Battery,
    "sim/ig": IgEvent,
    "sim/scan": Scan,
    "sim/scene": Scene,
    "sim/tick": Tick,
}
#: How far ahead of the loop's time one robot message may be (a mission's default timeout, ``mission.timeout_s``):
#: beyond it the message is refused, so one clock at 1e300 cannot end every later mission at once (issue 14).
TELEMETRY_AHEAD_S = 3600.0
#: Where mission starts are asked for (a queryable of the daemon), relative to the robot's keys.
START_KEY = "mission/start"
_OPS = ("gauge/ops", "analysis/ops", "tactic/ops")
log = structlog.get_logger(component=DAEMON)


def build_stages(env: EnvMap) -> list[Stage]:
    """Return the probes and gauges of the loop, upstream first."""
    return [
        BatteryProbe(),
        LocationProbe(env),
        InstructionProbe(),
        ScanProbe(),
        BatteryGauge(),
        LocationGauge(),
        InstructionGauge(),
        ObstacleGauge(),
    ]


class Loop:
    """The MAPE-K loop over one robot: feed it inputs, run the flows it returns, publish what they yield."""

    def __init__(self, env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> None:
        self.settings = settings
        self.stages = [StageRunner(stage) for stage in build_stages(env)]
        self._consumers: dict[str, list[StageRunner]] = {}
        for runner in self.stages:
            self._consumers.setdefault(runner.stage.input_key, []).append(runner)
        planner = settings.planner
        self.manager = ModelManager()
        self.analysis = AnalysisComponent(
            [MissionAnalyzer(), EnergyPredictor(env, planner.floor_mwh, planner.energy_margin), DriftAnalyzer()],
            clock,
        )
        self.planner = PlannerComponent(
            Replanner(env, planner, settings.sim.capacity_mwh, settings.sim.charge_rate_mwh_per_s), clock
        )
        self.executor = MissionExecutor(env, settings.mission, planner, settings.sim.capacity_mwh, clock)
        self.consumed = 0  # robot messages fed so far
        self.sim_time = 0.0
        self._seq: dict[str, int] = {}
        self._models: dict[int, Knowledge] = {}  # model after each change not yet routed
        self._held: list[PlanMessage] = []  # plans waiting out the stated decision time
        self._open = OpenProblem()  # the plan the last problem was about, until a plan answers it
        self._driving = False  # a graph runs on the robot, so sim time passes
        self.rejections = RejectionLog(log, "telemetry_rejected")  # robot messages too far ahead in sim time
        self.refused_starts = RejectionLog(log, "mission_refused")  # mission/start requests refused, per source

    @property
    def components(self) -> list[str]:
        """The names of the components inside (each holds a liveliness token live)."""
        names = [r.name for r in self.stages]
        return [*names, self.manager.name, self.analysis.name, self.planner.name, self.executor.name]

    @property
    def model(self) -> Knowledge:
        """The model now."""
        return self.manager.model

    # --- inputs --------------------------------------------------------------------------------------

    def feed(self, key: str, message: Message) -> Flow[None]:
        """One message of the robot's telemetry (``key`` relative, ``sim/...``), and all that follows from it.

        A message more than :data:`TELEMETRY_AHEAD_S` ahead of the loop's time is refused (logged, rate-limited).
        """
        if message.sim_time > self.sim_time + TELEMETRY_AHEAD_S:
            ahead = f"sim_time {message.sim_time:g} is more than {TELEMETRY_AHEAD_S:g} s ahead of {self.sim_time:g}"
            self.rejections.rejected(key, message.source, ahead, now=self.sim_time)
            return
        self.consumed += 1
        self.sim_time = max(self.sim_time, message.sim_time)
        if isinstance(message, IgEvent):
            self._driving = message.status not in ("graph-done", "graph-failed", "graph-cancelled")
        yield from self._release_held()
        mission = self.model.mission
        if not (mission.outcome and mission.ended_at is not None and message.sim_time >= mission.ended_at):
            # Once a mission has ended, what its robot still sends decides nothing (until a reset restarts sim time).
            yield from self._run([(key, message)])
        if isinstance(message, Tick):  # everything before the marker is consumed, nothing is in flight
            marker = Tick(
                sim_time=message.sim_time,
                tick=message.tick,
                round=message.round,
                version=self.model.version,
                # a plan made and not yet enacted (a stated planning time), or a problem about the plan running
                adapting=bool(self._held) or self._open.adapting(self.model),
            )
            yield self._publish("lockstep/consumed", marker, DAEMON)

    def start(self, request: MissionStart) -> Flow[EffectReply]:
        """A mission start (``mission/start``); returns the reply to its query.

        A refused start (its spec does not parse or fit the map, a target cannot be reached, ...) is logged through
        :attr:`refused_starts`: per source, the first few in full, then counts (``runtime/bus/ratelimit.py``).
        """
        record = LoopInput(sim_time=self.sim_time, kind="mission-start", after=self.consumed, start=request)
        yield self._publish("loop/inputs", record, DAEMON)
        # A mission starts on a robot just reset (its clock back to 0): the loop's time goes back with it, or the
        # last mission's end would stamp this one's operations (never forward: a start claims no time of its own).
        before = self.sim_time
        self.sim_time = min(self.sim_time, request.sim_time)
        queue: deque[tuple[str, Message]] = deque()
        reply: EffectReply = yield from self._drive(self.executor.start(request, self.sim_time), queue)
        yield from self._run(queue)
        if not reply.ok:  # the mission under way, if any, goes on at its time
            self.sim_time = max(self.sim_time, before)
            why = f"{reply.cause}: {reply.message}"
            self.refused_starts.rejected(START_KEY, request.source, why, now=self.sim_time)
        return reply

    def robot_lost(self) -> Flow[None]:
        """The robot's liveliness token went."""
        record = LoopInput(sim_time=self.sim_time, kind="robot-lost", after=self.consumed)
        yield self._publish("loop/inputs", record, DAEMON)
        queue: deque[tuple[str, Message]] = deque()
        yield from self._drive(self.executor.robot_lost(self.sim_time), queue)
        yield from self._run(queue)

    def stop(self) -> Flow[None]:
        """The loop is stopping: a graph of ours still running on the robot is cancelled."""
        yield from self.executor.cancel_robot(self.sim_time)

    # --- routing -------------------------------------------------------------------------------------

    def _publish(self, key: str, message: Message, source: str) -> Publish:
        seq = self._seq.get(source, 0) + 1
        self._seq[source] = seq
        return Publish(key, message.model_copy(update={"seq": seq, "source": source}))

    def _drive(self, flow: Flow[Any], queue: deque[tuple[str, Message]]) -> Flow[Any]:
        """Run a component's flow: number and queue what it emits; pass queries and offloads out, record queries."""
        return drive(flow, lambda request: self._handle(request, queue))

    def _handle(self, request: Any, queue: deque[tuple[str, Message]]) -> Flow[Any]:
        if isinstance(request, Emit):
            yield from self._emit_all([request], queue)
            return None
        result = yield request
        if isinstance(request, Query):
            exchange = EffectExchange(
                sim_time=request.request.sim_time,
                effect=request.key,
                request=request.request.model_dump(exclude={"seq", "source", "schema_version"}),
                reply=result,
            )
            yield self._publish("tactic/effects", exchange, self.executor.name)
        return result

    def _emit_all(self, emits: Iterable[Emit], queue: deque[tuple[str, Message]]) -> Flow[None]:
        """Number, publish and queue each output for its consumers (the one way anything leaves a component)."""
        for emit in emits:
            if isinstance(emit.message, Problem):
                self._open.raised(emit.message)
            elif isinstance(emit.message, PlanMessage):
                self._open.answered(emit.message)
            out = self._publish(emit.key, emit.message, emit.source)
            yield out
            queue.append((out.key, out.message))

    def _run(self, queue: Iterable[tuple[str, Message]]) -> Flow[None]:
        pending = deque(queue)
        while pending:
            key, message = pending.popleft()
            yield from self._route(key, message, pending)

    def _route(self, key: str, message: Message, queue: deque[tuple[str, Message]]) -> Flow[None]:
        for runner in self._consumers.get(key, ()):
            yield from self._emit_all((Emit(k, m, runner.name) for k, m in runner.step(message)), queue)
        if key in _OPS and isinstance(message, ModelOp):
            change = self.manager.apply(key, message)
            self._models[change.version] = self.manager.model
            yield from self._emit_all([Emit("model/changes", change, self.manager.name)], queue)
        elif key == "model/changes" and isinstance(message, ModelChange):
            model = self._models.pop(message.version)
            yield from self._emit_all(self.analysis.on_change(model, message), queue)
            self.planner.track(model)
            yield from self._drive(self.executor.on_change(model, message, self.sim_time), queue)
        elif key == "analysis/problems" and isinstance(message, Problem):
            plan = yield from self._drive(self.planner.on_problem(message), queue)
            if plan is not None:
                yield from self._emit_all([Emit("plan/plans", plan, self.planner.name)], queue)
        elif key == "plan/plans" and isinstance(message, PlanMessage):
            if self._driving and message.sim_time + self._decision_s(message) > self.sim_time + 1e-9:
                self._held.append(message)  # the stated planning time has not passed yet (the robot drives on)
            else:
                yield from self._drive(self.executor.on_plan(message, self.sim_time), queue)

    def _decision_s(self, plan: PlanMessage) -> float:
        """The stated sim time a plan takes to decide (timing settings): fixed, plus per expansion."""
        timing = self.settings.timing
        return timing.decision_sim_s + timing.decision_sim_s_per_expansion * plan.expansions

    def _release_held(self) -> Flow[None]:
        """Enact the held plans whose decision time has passed (all of them once the robot stands still)."""
        due = [p for p in self._held if not self._driving or p.sim_time + self._decision_s(p) <= self.sim_time + 1e-9]
        if not due:
            return
        self._held = [p for p in self._held if p not in due]
        queue: deque[tuple[str, Message]] = deque()
        for plan in due:
            yield from self._drive(self.executor.on_plan(plan, self.sim_time), queue)
        yield from self._run(queue)


def build_loop(env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> Loop:
    """The loop of the daemon and of the replay: one function builds both (``clock``: the driver's wall clock)."""
    return Loop(env, settings, clock)


# --- the live driver --------------------------------------------------------------------------------------


class _LiveDriver:
    """Runs the loop's flows against a Bus: publishes, queries the robot, offloads to threads."""

    def __init__(self, bus: Bus, loop: Loop) -> None:
        self.bus = bus
        self.loop = loop
        self._answer: Driver[Awaitable[Any]] = Driver(
            publish=self._publish, query=self._query, offload=lambda request: asyncio.to_thread(request.work)
        )

    async def execute(self, flow: Flow[Any]) -> Any:
        return await run_flow_async(flow, self._answer)

    async def _publish(self, request: Publish) -> None:
        await self.bus.publish(self.bus.keys.key(*request.key.split("/", 1)), request.message, request.message.source)

    async def _query(self, request: Query) -> EffectReply:
        keys = self.bus.keys
        try:
            sample = await self.bus.query(keys.key(*request.key.split("/", 1)), request.request, request.timeout_s)
            return decode(EffectReply, sample.payload, sample.key)
        except (BusError, InputError) as exc:
            return EffectReply(sim_time=request.request.sim_time, ok=False, cause=NO_ANSWER, message=str(exc))


async def run_loop(
    bus: Bus, env: EnvMap, settings: ArcusSettings, ready: asyncio.Event | None = None, *, clock: ports.Clock
) -> None:
    """Run the loop on ``bus`` until cancelled: robot telemetry in, decisions out, one input at a time.

    ``clock`` is the wall clock the composition root hands in (only ``*_wall_*`` fields and planning time read it).

    ``ready`` is set once it subscribes and serves ``mission/start`` and ``model/snapshot``. An input that fails
    (it does not parse, or a component faults on it) is logged with its key and source and dropped; the loop goes
    on. On the way out, a graph of ours still running on the robot is cancelled.
    """
    loop = build_loop(env, settings, clock)
    driver = _LiveDriver(bus, loop)
    keys = bus.keys
    inputs: asyncio.Queue[tuple[str, Any, asyncio.Future[Any] | None]] = asyncio.Queue()

    async def start_handler(sample: Sample) -> Message:
        try:
            request = decode(MissionStart, sample.payload, sample.key)
        except InputError as exc:  # one line per source for the first few, then counts: never one per request
            loop.refused_starts.rejected(START_KEY, sample_source(sample.payload), str(exc), now=loop.sim_time)
            return EffectReply(sim_time=loop.sim_time, ok=False, cause="bad-spec", message=str(exc))
        done: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        await inputs.put(("start", request, done))
        return await done  # type: ignore[no-any-return]

    async def snapshot_handler(_sample: Sample) -> Message:
        return loop.manager.snapshot()

    async def forward(telemetry: Any) -> None:
        async for sample in telemetry:
            await inputs.put(("sample", sample, None))

    async def watch(robot: Any) -> None:
        async for change in robot:
            if not change.alive:
                await inputs.put(("lost", None, None))

    async with contextlib.AsyncExitStack() as stack:
        await stack.enter_async_context(bus.alive(DAEMON))
        for name in loop.components:
            await stack.enter_async_context(bus.alive(name))
        telemetry = await stack.enter_async_context(bus.subscribe(keys.key("sim", "*")))
        robot = await stack.enter_async_context(bus.watch_alive(keys.alive(ROBOT)))
        await stack.enter_async_context(bus.serve(keys.key(*START_KEY.split("/")), start_handler))
        await stack.enter_async_context(bus.serve(keys.key("model", "snapshot"), snapshot_handler))
        group = await stack.enter_async_context(asyncio.TaskGroup())
        tasks = [group.create_task(forward(telemetry)), group.create_task(watch(robot))]
        if ready is not None:
            ready.set()
        rejections = RejectionLog(log, "input_rejected")
        try:
            await _consume(driver, inputs, rejections)
        finally:
            rejections.flush()
            loop.rejections.flush()
            loop.refused_starts.flush()
            for runner in loop.stages:
                runner.rejections.flush()
            for task in tasks:
                task.cancel()
            if loop.executor.running_graph:
                with contextlib.suppress(TimeoutError, asyncio.CancelledError, BusError):
                    async with asyncio.timeout(3.0):
                        await driver.execute(loop.stop())


class TelemetryOrder:
    """Puts the robot's messages back in the order it published them (its ``seq``, one count across keys).

    Zenoh keeps the order of one key's samples, not across keys, so a ``sim/tick`` marker may overtake the
    ``sim/ig`` event before it. A message ahead of a gap waits until the gap is filled; a robot that starts again
    (its count goes back) starts a new order; a gap that stays open past ``limit`` messages is skipped, logged.
    """

    def __init__(self, limit: int = 10_000) -> None:
        self._next: int | None = None
        self._waiting: dict[int, tuple[str, Message]] = {}
        self._limit = limit

    def push(self, key: str, message: Message) -> list[tuple[str, Message]]:
        """Take one message; return those now in order (possibly none)."""
        seq = message.seq
        if self._next is None or seq < self._next - 1_000:  # the first message, or a new robot process
            self._next = seq
            self._waiting.clear()
        if seq < self._next:
            return []  # a duplicate of one already given out
        self._waiting[seq] = (key, message)
        if len(self._waiting) > self._limit:
            log.warning("telemetry_gap_skipped", missing=self._next, waiting=len(self._waiting))
            self._next = min(self._waiting)
        out = []
        while self._next in self._waiting:
            out.append(self._waiting.pop(self._next))
            self._next += 1
        return out


async def _consume(
    driver: _LiveDriver,
    inputs: asyncio.Queue[tuple[str, Any, asyncio.Future[Any] | None]],
    rejections: RejectionLog,
) -> None:
    """Take inputs one at a time. In lockstep, the robot's messages are held until the marker that ends their tick
    comes: then the loop's queries reach the robot while it waits on that marker, and never race the harness's
    release of the one before."""
    loop = driver.loop
    keys = driver.bus.keys
    order = TelemetryOrder()
    lockstep = loop.settings.timing.mode == "lockstep"
    batch: list[tuple[str, Message]] = []
    while True:
        kind, item, done = await inputs.get()
        try:
            if kind == "start":
                reply = await driver.execute(loop.start(item))
                if done is not None and not done.done():
                    done.set_result(reply)
                continue
            if kind == "lost":
                await driver.execute(loop.robot_lost())
                continue
            sample: Sample = item
            key = keys.relative(sample.key)
            cls = TELEMETRY.get(key)
            if cls is None:
                continue
            try:
                message = decode(cls, sample.payload, sample.key)
            except InputError as exc:
                rejections.rejected(sample.key, sample_source(sample.payload), str(exc), now=loop.sim_time)
                continue
            if message.source != ROBOT:
                rejections.rejected(sample.key, message.source, "not the robot's", now=loop.sim_time)
                continue
            batch += order.push(key, message)
            ends = [i for i, (_, m) in enumerate(batch) if isinstance(m, Tick)] if lockstep else [len(batch) - 1]
            if not ends:
                continue
            ready, batch = batch[: ends[-1] + 1], batch[ends[-1] + 1 :]
            for in_order_key, in_order in ready:
                try:
                    await driver.execute(loop.feed(in_order_key, in_order))
                except Exception as exc:  # one input's failure, never the daemon's
                    log.exception("input_failed", key=in_order_key, seq=in_order.seq, error=f"{type(exc).__name__}")
        except Exception as exc:  # one input's failure, never the daemon's
            log.exception("input_failed", key=getattr(item, "key", kind), error=f"{type(exc).__name__}: {exc}")
            if done is not None and not done.done():
                done.set_exception(exc)
