"""The loop: probes, gauges, the model manager, analyzers, planner and executor as one deterministic dataflow.

:class:`Loop` is pure. Every component is a step over its own state and one input; the loop routes each output to
the components that consume its key, in one fixed order (first in, first out; the consumers of a key in the order
below), numbers it (``seq``, one count per source), and hands it out to be published. Its inputs are the robot's
telemetry (``feed``), a mission start (``start``) and the robot or a component apart going away (``robot_lost``,
``component_lost``); queries of the robot, slow work and the wait for a component apart go out as
:mod:`arcus.runtime.loop.flow` requests. Two drivers run it: ``live.py``'s ``run_loop`` over a Bus,
and ``recordings/regress.py`` from a recording. Both build it with :func:`build_loop`, so the daemon and the replay are
the same code.

Inputs that are not telemetry are recorded on ``loop/inputs`` with how many robot messages came before them, every
query and its reply on ``tactic/effects``: with the robot's own messages (numbered by the robot, one count across
keys), that is everything a replay needs to feed the loop the same inputs in the same order.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from typing import Any

import structlog

from arcus.analyzers.base import Analyzer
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
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.loop.flow import Await, Emit, Flow, Publish, Query, drive
from arcus.runtime.loop.order import TelemetryOrder
from arcus.runtime.loop.stage import Stage, StageRunner
from arcus.runtime.messages import (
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
)
from arcus.runtime.model.adaptation import OpenProblem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.manager import ModelManager
from arcus.runtime.planning.component import PlannerComponent
from arcus.runtime.planning.replanner import Replanner
from arcus.runtime.settings import ArcusSettings
from arcus.tactics.executor import MissionExecutor

__all__ = [
    "APART",
    "DAEMON",
    "OPS",
    "START_KEY",
    "TELEMETRY",
    "Loop",
    "TelemetryOrder",
    "build_analysis",
    "build_loop",
    "build_planner",
    "build_stages",
    "log",
]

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
#: Where model operations come from (the model manager's inputs).
OPS = ("gauge/ops", "analysis/ops", "tactic/ops")
#: The components that can run in a process of their own (``arcus component``).
APART = frozenset({"planner", "analysis", "model_manager"})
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

    def __init__(
        self, env: EnvMap, settings: ArcusSettings, clock: ports.Clock, apart: frozenset[str] = frozenset()
    ) -> None:
        unknown = sorted(apart - APART)
        if unknown:
            raise ValueError(f"components {unknown} cannot run apart (only {sorted(APART)})")
        self.settings = settings
        self.apart = apart  # components in processes of their own: the loop waits for them (docs/architecture.md)
        self.stages = [StageRunner(stage) for stage in build_stages(env)]
        self._consumers: dict[str, list[StageRunner]] = {}
        for runner in self.stages:
            self._consumers.setdefault(runner.stage.input_key, []).append(runner)
        self.manager = ModelManager()
        self.analysis = build_analysis(env, settings, clock)
        self.planner = build_planner(env, settings, clock)
        self.executor = MissionExecutor(env, settings.mission, settings.planner, settings.sim.capacity_mwh, clock)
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
        inside = [self.manager.name, self.analysis.name, self.planner.name, self.executor.name]
        return [*names, *(name for name in inside if name not in self.apart)]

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
        yield from self._lost(record, self.executor.robot_lost(self.sim_time))

    def component_lost(self, name: str) -> Flow[None]:
        """A component apart went away (its liveliness token, or it left a problem unanswered): a running mission
        ends. Between missions (a run stopping its components, say) nothing is recorded or decided."""
        mission = self.model.mission
        if not mission.targets or mission.outcome:
            return
        record = LoopInput(sim_time=self.sim_time, kind="component-lost", after=self.consumed, component=name)
        yield from self._lost(record, self.executor.component_lost(name, self.sim_time))

    def _lost(self, record: LoopInput, lost: Flow[None]) -> Flow[None]:
        """Record a loss among the loop's inputs, then run the executor's answer to it and all that follows."""
        yield self._publish("loop/inputs", record, DAEMON)
        queue: deque[tuple[str, Message]] = deque()
        yield from self._drive(lost, queue)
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
        if key in OPS and isinstance(message, ModelOp):
            if self.manager.name in self.apart:
                yield from self._await(self.manager.name, key, message, queue)  # the changes, followed here
                return
            change = self.manager.apply(key, message)
            self._models[change.version] = self.manager.model
            yield from self._emit_all([Emit("model/changes", change, self.manager.name)], queue)
        elif key == "model/changes" and isinstance(message, ModelChange):
            model = self._models.pop(message.version)
            if self.analysis.name in self.apart:
                yield from self._await(self.analysis.name, key, message, queue)
            else:
                yield from self._emit_all(self.analysis.on_change(model, message), queue)
            self.planner.track(model)
            yield from self._drive(self.executor.on_change(model, message, self.sim_time), queue)
        elif key == "analysis/problems" and isinstance(message, Problem):
            if self.planner.name in self.apart:
                yield from self._await(self.planner.name, key, message, queue)
                return
            plan = yield from self._drive(self.planner.on_problem(message), queue)
            if plan is not None:
                yield from self._emit_all([Emit("plan/plans", plan, self.planner.name)], queue)
        elif key == "plan/plans" and isinstance(message, PlanMessage):
            if self._driving and message.sim_time + self._decision_s(message) > self.sim_time + 1e-9:
                self._held.append(message)  # the stated planning time has not passed yet (the robot drives on)
            else:
                yield from self._drive(self.executor.on_plan(message, self.sim_time), queue)

    def _await(self, name: str, key: str, message: Message, queue: deque[tuple[str, Message]]) -> Flow[None]:
        """Wait for the component ``name``, apart, to handle ``message`` (published already); queue what it
        published for it, as its own outputs would have been (it numbered and published them itself)."""
        outputs = yield Await(name, key, message)
        if outputs is None:
            yield from self.component_lost(name)
            return
        for out_key, out in outputs:
            if isinstance(out, Problem):
                self._open.raised(out)
            elif isinstance(out, PlanMessage):
                self._open.answered(out)
            elif isinstance(out, ModelChange):  # the model manager apart: the loop's copy follows it
                self._models[out.version] = self.manager.follow(out)
            queue.append((out_key, out))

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


def build_analysis(env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> AnalysisComponent:
    """The analysis component and its analyzers (the loop's, or one apart)."""
    planner = settings.planner
    analyzers: list[Analyzer] = [
        MissionAnalyzer(),
        EnergyPredictor(env, planner.floor_mwh, planner.energy_margin),
        DriftAnalyzer(),
    ]
    return AnalysisComponent(analyzers, clock)


def build_planner(env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> PlannerComponent:
    """The planner component (the loop's, or one apart)."""
    sim = settings.sim
    return PlannerComponent(Replanner(env, settings.planner, sim.capacity_mwh, sim.charge_rate_mwh_per_s), clock)


def build_loop(env: EnvMap, settings: ArcusSettings, clock: ports.Clock, apart: frozenset[str] = frozenset()) -> Loop:
    """The loop of the daemon and of the replay: one function builds both (``clock``: the driver's wall clock;
    ``apart``: the components that run in processes of their own, live only)."""
    return Loop(env, settings, clock, apart)
