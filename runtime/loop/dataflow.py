"""The loop: probes, gauges, the model manager, analyzers, planner and executor as one deterministic dataflow.

:class:`Loop` is pure. Every component is a step over its own state and one input; the loop routes each output to
the components that consume its key, in one fixed order (first in, first out; the consumers of a key in the order
of ``parts.py``), numbers it (``seq``, one count per source), and hands it out to be published. Its inputs are the
robot's telemetry (``feed``), a mission start (``start``), the robot or a component apart going away
(``robot_lost``, ``component_lost``) and, in a fleet, what another robot's loop found (``fleet_fact``,
docs/fleet.md); queries of the robot, slow work and the wait for a component apart go out as
:mod:`arcus.runtime.loop.flow` requests. Two drivers run it: ``live.py``'s ``run_loop`` over a Bus, and
``recordings/regress.py`` from a recording. Both build it with :func:`build_loop`, so the daemon and the replay are
the same code.

Inputs that are not telemetry are recorded on ``loop/inputs`` with how many robot messages came before them, every
query and its reply on ``tactic/effects``: with the robot's own messages (numbered by the robot, one count across
keys), that is everything a replay needs to feed the loop the same inputs in the same order.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from typing import Any

import structlog

from arcus.runtime import ports
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.loop.flow import Await, Emit, Flow, Publish, Query, drive, exchange
from arcus.runtime.loop.order import TelemetryOrder
from arcus.runtime.loop.parts import (
    APART,
    EXECUTOR_INPUTS,
    FLEET_KEY,
    OPS,
    STAGES,
    START_KEY,
    TELEMETRY,
    TELEMETRY_AHEAD_S,
    TURNED,
    TurnCall,
    build_analysis,
    build_executor,
    build_planner,
    build_stages,
    turn_key,
)
from arcus.runtime.loop.stage import StageRunner
from arcus.runtime.messages import (
    FLEET_REASON,
    EffectReply,
    FleetFact,
    IgEvent,
    LoopInput,
    Message,
    MissionDone,
    MissionStart,
    ModelChange,
    ModelOp,
    OpBlockEdge,
    OpOutcome,
    PlanMessage,
    Problem,
    Tick,
    Turn,
)
from arcus.runtime.model.adaptation import OpenProblem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.manager import ModelManager
from arcus.runtime.settings import ArcusSettings
from arcus.tactics.base import EXECUTOR
from arcus.tactics.executor import gone_reason
from arcus.tactics.mission import task_results

__all__ = [
    "APART",
    "DAEMON",
    "FLEET_KEY",
    "OPS",
    "STAGES",
    "START_KEY",
    "TELEMETRY",
    "TURNED",
    "Loop",
    "TelemetryOrder",
    "TurnCall",
    "build_analysis",
    "build_loop",
    "build_planner",
    "build_stages",
    "log",
    "turn_key",
]

#: The loop's own source (its lockstep markers and input records).
DAEMON = "daemon"
#: Why a mission ends when its executor goes away (the loop ends it itself: docs/architecture.md).
EXECUTOR_GONE = gone_reason(EXECUTOR)
log = structlog.get_logger(component=DAEMON)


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
        self.executor = build_executor(env, settings, clock)
        self.consumed = 0  # robot messages fed so far
        self.sim_time = 0.0
        self._seq: dict[str, int] = {}
        self._models: dict[int, Knowledge] = {}  # model after each change not yet routed
        self._held: list[PlanMessage] = []  # plans waiting out the stated decision time
        self._open = OpenProblem()  # the plan the last problem was about, until a plan answers it
        self._driving = False  # a graph runs on the robot, so sim time passes
        self._turns: dict[str, int] = {}  # per component apart taking turns: turns handed out
        self._executor_gone = False  # the executor apart went away: the loop ended the mission itself
        self.tick = 0  # the robot's last lockstep tick fed
        self._told: set[tuple[int, str, str]] = set()  # (mission, edge) told the fleet
        self.rejections = RejectionLog(log, "telemetry_rejected")  # robot messages too far ahead in sim time
        self.refused_starts = RejectionLog(log, "mission_refused")  # mission/start requests refused, per source

    @property
    def components(self) -> list[str]:
        """The names of the components inside (each holds a liveliness token live)."""
        inside = [r.name for r in self.stages]
        inside += [self.manager.name, self.analysis.name, self.planner.name, self.executor.name]
        return [name for name in inside if name not in self.apart]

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
            self.tick = message.tick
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
        record = self._publish(
            "loop/inputs",
            LoopInput(sim_time=self.sim_time, kind="mission-start", after=self.consumed, start=request),
            DAEMON,
        )
        yield record
        # A mission starts on a robot just reset (its clock back to 0): the loop's time goes back with it, or the
        # last mission's end would stamp this one's operations (never forward: a start claims no time of its own).
        before = self.sim_time
        self.sim_time = min(self.sim_time, request.sim_time)
        self._executor_gone = False  # a new mission: the executor (back, if it went) starts it
        queue: deque[tuple[str, Message]] = deque()
        start = self.executor.start
        reply: EffectReply | None
        reply = yield from self._execute("start", record.message, lambda: start(request, self.sim_time), queue)
        if reply is None:  # the executor apart went away before it answered
            reply = EffectReply(sim_time=self.sim_time, ok=False, cause="component-missing", message=EXECUTOR_GONE)
        yield from self._run(queue)
        if not reply.ok:  # the mission under way, if any, goes on at its time
            self.sim_time = max(self.sim_time, before)
            why = f"{reply.cause}: {reply.message}"
            self.refused_starts.rejected(START_KEY, request.source, why, now=self.sim_time)
        return reply

    def robot_lost(self) -> Flow[None]:
        """The robot's liveliness token went."""
        record = LoopInput(sim_time=self.sim_time, kind="robot-lost", after=self.consumed)
        yield from self._lost(record, lambda: self.executor.robot_lost(self.sim_time))

    def component_lost(self, name: str) -> Flow[None]:
        """A component apart went away (its liveliness token, or it left a problem unanswered): a running mission
        ends. Between missions (a run stopping its components, say) nothing is recorded or decided."""
        mission = self.model.mission
        if not mission.targets or mission.outcome:
            return
        record = LoopInput(sim_time=self.sim_time, kind="component-lost", after=self.consumed, component=name)
        if name == self.executor.name:
            yield from self._executor_lost(record)
            return
        yield from self._lost(record, lambda: self.executor.component_lost(name, self.sim_time))

    def _lost(self, record: LoopInput, lost: Callable[[], Flow[None]]) -> Flow[None]:
        """Record a loss among the loop's inputs, then run the executor's answer to it and all that follows."""
        published = self._publish("loop/inputs", record, DAEMON)
        yield published
        queue: deque[tuple[str, Message]] = deque()
        yield from self._execute("lost", published.message, lost, queue)
        yield from self._run(queue)

    def fleet_fact(self, fact: FleetFact) -> Flow[None]:
        """What another robot's loop found (docs/fleet.md): recorded, and, while a mission runs, taken into the model
        as an operation of the loop's own (``loop/ops``), which the analysis weighs against the running plan."""
        record = LoopInput(sim_time=self.sim_time, kind="fleet-fact", after=self.consumed, fact=fact)
        yield self._publish("loop/inputs", record, DAEMON)
        mission = self.model.mission
        edge = (min(fact.a, fact.b), max(fact.a, fact.b))
        if not mission.targets or mission.outcome or edge in mission.blocked:  # nothing new to this loop
            return
        reason = f"{FLEET_REASON} {fact.robot} found it blocked at sim {fact.sim_time:.1f} s ({fact.reason})"
        block = ModelOp(sim_time=self.sim_time, operation=OpBlockEdge(a=fact.a, b=fact.b, reason=reason))
        queue: deque[tuple[str, Message]] = deque()
        yield from self._emit_all([Emit("loop/ops", block, DAEMON)], queue)
        yield from self._run(queue)

    def _tell_fleet(self, change: ModelChange) -> Flow[None]:
        """An edge this loop found blocked (not one the fleet told it of) goes to the fleet, when it shares."""
        op = change.operation
        if not self.settings.fleet.sharing or not isinstance(op, OpBlockEdge) or op.reason.startswith(FLEET_REASON):
            return
        told = (self.model.mission.number, min(op.a, op.b), max(op.a, op.b))
        if told in self._told:  # found again (its own replan hit it twice): the fleet knows already
            return
        self._told.add(told)
        robot, tick = self.settings.robot, self.tick
        fact = FleetFact(sim_time=change.sim_time, robot=robot, tick=tick, a=op.a, b=op.b, reason=op.reason)
        yield self._publish(FLEET_KEY, fact, DAEMON)

    def _executor_lost(self, record: LoopInput) -> Flow[None]:
        """The executor apart went away: the loop ends the mission itself (as the daemon), and says so on
        ``mission/done``; the robot's graph is left to the next reset (nobody here knows what it holds)."""
        self._executor_gone = True
        yield self._publish("loop/inputs", record, DAEMON)
        end = ModelOp(sim_time=self.sim_time, operation=OpOutcome(outcome="other-outcome", reason=EXECUTOR_GONE))
        queue: deque[tuple[str, Message]] = deque()
        yield from self._emit_all([Emit("tactic/ops", end, DAEMON)], queue)
        yield from self._run(queue)
        model = self.model
        done = MissionDone(
            sim_time=self.sim_time,
            outcome=model.mission.outcome or "other-outcome",  # type: ignore[arg-type]
            reason=model.mission.reason or EXECUTOR_GONE,
            tasks=task_results(model),
            charge_mwh=model.robot.charge_mwh,
        )
        log.warning("component_lost", component=self.executor.name, reason=EXECUTOR_GONE)
        yield from self._emit_all([Emit("mission/done", done, DAEMON)], deque())

    def stop(self) -> Flow[None]:
        """The loop is stopping: a graph of ours still running on the robot is cancelled."""
        yield from self._execute("stop", None, lambda: self.executor.cancel_robot(self.sim_time), deque())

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
            yield self._publish("tactic/effects", exchange(request, result), self.executor.name)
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
            if runner.name in self.apart:
                yield from self._turn(runner.name, "step", message, queue, key)
            else:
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
            yield from self._tell_fleet(message)
            if self.analysis.name in self.apart:
                yield from self._await(self.analysis.name, key, message, queue)
            else:
                yield from self._emit_all(self.analysis.on_change(model, message), queue)
            self.planner.track(model)
            on_change = self.executor.on_change
            yield from self._execute("change", message, lambda: on_change(model, message, self.sim_time), queue)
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
                yield from self._enact(message, queue)

    def _await(
        self, name: str, key: str, message: Message, queue: deque[tuple[str, Message]]
    ) -> Flow[EffectReply | None]:
        """Wait for the component ``name``, apart, to handle ``message`` (published already); queue what it
        published for it, as its own outputs would have been (it numbered and published them itself)."""
        answer = yield Await(name, key, message)
        if answer is None:
            yield from self.component_lost(name)
            return None
        for out_key, out in answer.outputs:
            if isinstance(out, Problem):
                self._open.raised(out)
            elif isinstance(out, PlanMessage):
                self._open.answered(out)
            elif isinstance(out, ModelChange):  # the model manager apart: the loop's copy follows it
                self._models[out.version] = self.manager.follow(out)
            queue.append((out_key, out))
        reply: EffectReply | None = answer.reply
        return reply

    def _turn(
        self, name: str, call: TurnCall, message: Message | None, queue: deque[tuple[str, Message]], key: str
    ) -> Flow[EffectReply | None]:
        """Hand ``message`` (on ``key``; empty for none) to the component ``name`` apart, which takes its inputs in
        turns; queue what it published for it. Returns its reply (the executor's to a start)."""
        seq = self._turns.get(name, 0) + 1
        self._turns[name] = seq
        turn = Turn(
            sim_time=self.sim_time if message is None else message.sim_time,
            call=call,
            input_key=key,
            input_source="" if message is None else message.source,
            input_seq=0 if message is None else message.seq,
            now=self.sim_time,
            seq=seq,
            source=DAEMON,
        )
        yield Publish(turn_key(name), turn)  # numbered per component: a turn is no decision
        return (yield from self._await(name, turn_key(name), turn, queue))

    def _execute(
        self, call: TurnCall, message: Message | None, local: Callable[[], Flow[Any]], queue: deque[tuple[str, Message]]
    ) -> Flow[Any]:
        """One of the executor's handlers: run here (``local()``), or handed to it apart in its turn; nothing once
        it has gone (until the next mission). Returns the handler's value (a start's reply)."""
        if self._executor_gone:
            return None
        if self.executor.name not in self.apart:
            return (yield from self._drive(local(), queue))
        key = EXECUTOR_INPUTS[call]
        return (yield from self._turn(self.executor.name, call, message, queue, key))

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
            yield from self._enact(plan, queue)
        yield from self._run(queue)

    def _enact(self, plan: PlanMessage, queue: deque[tuple[str, Message]]) -> Flow[None]:
        yield from self._execute("plan", plan, lambda: self.executor.on_plan(plan, self.sim_time), queue)


def build_loop(env: EnvMap, settings: ArcusSettings, clock: ports.Clock, apart: frozenset[str] = frozenset()) -> Loop:
    """The loop of the daemon and of the replay: one function builds both (``clock``: the driver's wall clock;
    ``apart``: the components that run in processes of their own, live only)."""
    return Loop(env, settings, clock, apart)
