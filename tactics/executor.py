"""MissionExecutor: starts missions on the robot, enacts plans, and ends missions with an outcome.

Serves ``mission/start``. In levels a and b (the reactive baseline) it sends the shortest route through the
targets in the default configuration, and after each task, below ``reactive_threshold`` of capacity, sends the
robot to the nearest station (fewest hops) to charge fully before going on. In levels c and d it records the
mission and the learned front in the model and enacts the plans the planner publishes (``plan/plans``): one at a
time, each replacing the robot's graph, each reported on ``tactic/outcome`` with its reaction time.

It is given every model change by the loop and lets the :class:`MissionTracker` decide tasks and the outcome; if
the robot's liveliness token goes (the loop's driver tells it), the mission ends ``other-outcome``.

It sequences the CP1 tactics (``tactics/``): a :class:`RunGraphTactic` per graph (a :class:`ChargeTactic` for a
reactive charge stop), one at a time, each replacing the last; the one the robot holds follows the model
(``update``) and is terminated (the robot's graph cancelled) when the mission ends or the loop stops.

Every handler is a :mod:`arcus.runtime.loop.flow` generator: it emits messages and queries the robot by yielding, so the
loop runs it the same way live and in replay (where the robot's replies come from the recording).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Literal

import structlog

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.levels import ADAPTIVE_LEVELS
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.errors import InputError
from arcus.runtime.loop.flow import Emit, Flow
from arcus.runtime.messages import (
    EffectReply,
    FrontEntry,
    MissionDone,
    MissionStart,
    MissionStatus,
    ModelChange,
    ModelOp,
    Operation,
    OpFront,
    OpMission,
    OpOutcome,
    OpPlan,
    OpTask,
    PlanMessage,
    PlanStep,
    Rescue,
    TacticOutcome,
    TaskResult,
)
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.planning.instructions import format_graph
from arcus.runtime.planning.steps import plan_steps
from arcus.runtime.ports import Clock
from arcus.runtime.settings import MissionSettings, PlannerSettings
from arcus.tactics.base import EXECUTOR, Outcome
from arcus.tactics.charge import ChargeTactic, charge_stop
from arcus.tactics.mission import MissionTracker, route_instructions, route_path, task_results
from arcus.tactics.run_graph import RunGraphTactic

__all__ = ["COMPONENT", "Enactment", "MissionExecutor", "gone_reason"]

COMPONENT = EXECUTOR
log = structlog.get_logger(component=COMPONENT)


def gone_reason(name: str) -> str:
    """Why a mission ended when the process ``name`` (the robot's, a component's apart) went away."""
    return f"the {name} process went away (its liveliness token was dropped)"


@dataclass(frozen=True)
class Enactment:
    """Why a graph is being run, for the model (``OpPlan``) and the report (``tactic/outcome``)."""

    steps: list[PlanStep]
    origin: str
    trigger: str
    problem_sim: float  # when the problem it answers was raised (sim time)
    problem_wall_ns: int = 0  # and seen (wall clock; 0: not measured)
    planning_wall_s: float | None = None
    front: list[FrontEntry] = field(default_factory=list)
    rescue: Rescue | None = None


class MissionExecutor:
    """One mission at a time: ``start``, then ``on_change`` / ``on_plan`` / ``robot_lost`` as the loop says.

    Every handler is told ``now``, the loop's sim time (the newest robot message's, which the model may lag); the
    executor acts at that time or the model's, whichever is later. ``clock`` is the wall clock, for the reaction
    time it reports (``reaction_wall_s``) and never decides on.
    """

    name = COMPONENT

    def __init__(
        self, env: EnvMap, settings: MissionSettings, planner: PlannerSettings, capacity_mwh: float, clock: Clock
    ) -> None:
        self._env = env
        self._settings = settings
        self._planner = planner
        self._capacity = capacity_mwh
        self._replica = Knowledge()
        self._tracker: MissionTracker | None = None
        self._graphs = itertools.count(1)
        self._holding: RunGraphTactic | None = None  # the last graph the robot took and still holds, ours to cancel
        self._adaptations: list[TacticOutcome] = []
        self._clock = clock

    @property
    def running_graph(self) -> bool:
        """Whether the robot holds a graph of ours (taken, and not cancelled since)."""
        return self._holding is not None

    def _at(self, now: float) -> float:
        """When the executor acts: the loop's sim time ``now``, never behind the model's."""
        return max(self._replica.sim_time, now)

    @staticmethod
    def _emit(sim_time: float, operation: Operation) -> Emit:
        return Emit("tactic/ops", ModelOp(sim_time=sim_time, operation=operation), COMPONENT)

    # --- starting ----------------------------------------------------------------------------------------

    def start(self, request: MissionStart, now: float) -> Flow[EffectReply]:
        """``mission/start``: check the spec, record the mission, send the first graph (levels a, b)."""
        try:
            spec = parse_spec(request.spec, "mission/start")
            spec.check_against(self._env, "mission/start")
        except InputError as exc:  # logged by the loop, rate-limited (Loop.refused_starts)
            return EffectReply(sim_time=self._at(now), ok=False, cause="bad-spec", message=str(exc))
        if spec.level in ADAPTIVE_LEVELS and not request.front:
            return EffectReply(sim_time=0.0, ok=False, cause="bad-spec", message=f"level {spec.level} needs a front")
        path = route_path(self._env, spec.start, list(spec.targets))
        if path is None:
            return EffectReply(sim_time=0.0, ok=False, cause="unreachable", message="a target cannot be reached")
        self._tracker = MissionTracker(self._env, self._settings.task_radius_m, self._settings.timeout_s)
        self._adaptations = []
        t = request.sim_time
        level: Literal["a", "b", "c", "d"] = spec.level  # type: ignore[assignment]  # parse_spec checked it
        targets = list(spec.targets)
        if level in ADAPTIVE_LEVELS:  # the planner makes the first plan (the mission analyzer asks for it)
            mission = OpMission(
                start=spec.start, targets=targets, level=level, front=request.front, learning=request.learning
            )
            yield self._emit(t, mission)
            log.info("mission_started", level=level, targets=list(spec.targets), front=len(request.front))
            return EffectReply(sim_time=t, ok=True, message="waiting for the first plan")
        moves = route_instructions(self._env, path, self._settings.speed_mps)
        tactic = RunGraphTactic(f"g{next(self._graphs)}", format_graph(moves))
        steps = plan_steps(self._env, moves, spec.start, DEFAULT_CONFIG)
        mission = OpMission(
            start=spec.start, targets=targets, level=level, graph_id=tactic.graph_id, steps=steps, origin=spec.start
        )
        yield self._emit(t, mission)
        outcome = yield from self._run(tactic, t)
        log.info(
            "mission_started", level=level, graph=tactic.graph_id, targets=list(spec.targets), tactic=outcome.value
        )
        if outcome is not Outcome.DONE:
            yield self._emit(t, OpOutcome(outcome="other-outcome", reason=f"robot refused: {tactic.reason}"))
            return EffectReply(sim_time=t, ok=False, cause="robot-refused", message=tactic.reason)
        return EffectReply(sim_time=t, ok=True, message=tactic.graph_id)

    # --- sequencing tactics ------------------------------------------------------------------------------

    def _run(self, tactic: RunGraphTactic, t: float) -> Flow[Outcome]:
        """Start ``tactic``; the robot holds it once taken, and still holds the last one when it did not answer."""
        outcome = yield from tactic.start(t)
        if outcome is not Outcome.TIMED_OUT:
            self._holding = tactic if outcome is Outcome.DONE else None
        return outcome

    def _enact(self, tactic: RunGraphTactic, why: Enactment, now: float) -> Flow[None]:
        """Replace the robot's graph: record the plan in the model, run it, report the tactic's outcome."""
        t = self._at(now)
        plan = OpPlan(
            graph_id=tactic.graph_id,
            steps=why.steps,
            origin=why.origin,
            trigger=why.trigger,
            front=why.front,
            rescue=why.rescue,
        )
        yield self._emit(t, plan)
        outcome = yield from self._run(tactic, t)
        report = TacticOutcome(
            sim_time=t,
            tactic=tactic.name,
            graph_id=tactic.graph_id,
            outcome=outcome.value,
            reason=tactic.reason,
            trigger=why.trigger,
            reaction_sim_s=max(0.0, t - why.problem_sim),
            reaction_wall_s=(self._clock.wall_ns() - why.problem_wall_ns) / 1e9 if why.problem_wall_ns else None,
            planning_wall_s=why.planning_wall_s,
            configs_used=sorted({s.config for s in why.steps}),
            reconfigurations=sum(1 for s in why.steps if s.kind == "config"),
            rescue=why.rescue,
        )
        self._adaptations.append(report)
        log.info("tactic_enacted", graph=tactic.graph_id, trigger=why.trigger, outcome=outcome.value)
        yield Emit("tactic/outcome", report, COMPONENT)
        if outcome is not Outcome.DONE:
            reason = f"the robot did not take the plan: {tactic.reason}"
            yield self._emit(t, OpOutcome(outcome="other-outcome", reason=reason))

    def on_plan(self, plan: PlanMessage, now: float) -> Flow[None]:
        """Enact a plan for the running graph (drop one for another; an infeasible one ends the mission)."""
        mission = self._replica.mission
        if mission.outcome or plan.for_graph != mission.graph_id:
            log.info("plan_dropped", graph=plan.graph_id, for_graph=plan.for_graph, current=mission.graph_id)
            return
        if plan.status == "unchanged":
            log.info("plan_unchanged", graph=plan.graph_id, for_graph=plan.for_graph)
            if plan.front:
                # The plan stays, but what was re-learned is knowledge: later checks use the new front.
                yield self._emit(self._at(now), OpFront(trigger=plan.trigger, front=plan.front))
            return
        if plan.status == "infeasible":
            yield self._emit(self._at(now), OpOutcome(outcome="other-outcome", reason=f"no plan: {plan.reason}"))
            return
        graph = plan.graph if plan.instructions else format_graph([])  # the planner wrote the text (no graph: "")
        why = Enactment(
            steps=plan.steps,
            origin=plan.origin,
            trigger=plan.trigger,
            problem_sim=plan.problem_sim_time,
            problem_wall_ns=plan.problem_seen_wall_ns,
            planning_wall_s=plan.planning_wall_s,
            front=plan.front,
            rescue=plan.rescue,
        )
        yield from self._enact(RunGraphTactic(plan.graph_id, graph), why, now)

    def _charge_stop(self, model: Knowledge, change: ModelChange, now: float) -> Flow[None]:
        """Levels a/b, after a task: a charge stop when the battery is below the reactive threshold."""
        stop = charge_stop(
            self._env,
            model,
            threshold_mwh=self._planner.reactive_threshold * self._capacity,
            capacity_mwh=self._capacity,
            speed=self._settings.speed_mps,
        )
        if stop is None:
            return
        instructions, here = stop
        tactic = ChargeTactic(f"g{next(self._graphs)}", instructions, here)
        steps = plan_steps(self._env, instructions, here, model.robot.config)
        why = Enactment(steps=steps, origin=here, trigger="reactive-charge", problem_sim=change.sim_time)
        yield from self._enact(tactic, why, now)

    # --- following ---------------------------------------------------------------------------------------

    def on_change(self, model: Knowledge, change: ModelChange, now: float) -> Flow[None]:
        """Follow the model: report tasks, charge reactively (levels a, b), end the mission, ask the tracker."""
        self._replica = model
        mission = model.mission
        if self._holding is not None:
            self._holding.update(model, change)
        if isinstance(change.operation, OpTask):
            status = MissionStatus(sim_time=change.sim_time, tasks=self._tasks(), charge_mwh=model.robot.charge_mwh)
            yield Emit("mission/status", status, COMPONENT)
            if mission.level not in ADAPTIVE_LEVELS:
                yield from self._charge_stop(model, change, now)
        if isinstance(change.operation, OpOutcome) and mission.outcome:
            yield from self.cancel_robot(now)
            done = MissionDone(
                sim_time=change.sim_time,
                outcome=mission.outcome,  # type: ignore[arg-type]
                reason=mission.reason,
                tasks=self._tasks(),
                charge_mwh=model.robot.charge_mwh,
                adaptations=self._adaptations,
            )
            log.info("mission_ended", outcome=mission.outcome, reason=mission.reason)
            yield Emit("mission/done", done, COMPONENT)
            return
        if self._tracker is not None:
            for operation in self._tracker.on_change(model, change.operation):
                yield self._emit(change.sim_time, operation)

    def cancel_robot(self, now: float) -> Flow[None]:
        """Terminate the graph the robot holds, if any: it is cancelled whatever the answer (no longer ours)."""
        if self._holding is not None:
            yield from self._holding.terminate(self._at(now))
            self._holding = None

    def _tasks(self) -> list[TaskResult]:
        return task_results(self._replica)

    def component_lost(self, name: str, now: float) -> Flow[None]:
        """A component running in a process of its own went away (``arcus run --apart``): a running mission ends
        ``other-outcome`` with the reason, and the robot's graph is cancelled as at any outcome."""
        return self._gone(name, now, "component_lost", graph_gone=False, component=name)

    def robot_lost(self, now: float) -> Flow[None]:
        """The robot's liveliness token went: a running mission ends ``other-outcome`` (its graph went with it)."""
        return self._gone("robot", now, "robot_lost", graph_gone=True)

    def _gone(self, name: str, now: float, event: str, *, graph_gone: bool, **fields: str) -> Flow[None]:
        """The process ``name`` went away: a running mission ends ``other-outcome`` saying so (``graph_gone``: the
        robot's graph went with it, so there is nothing left to cancel)."""
        mission = self._replica.mission
        if mission.targets and not mission.outcome:
            if graph_gone:
                self._holding = None
            reason = gone_reason(name)
            log.warning(event, **fields, reason=reason)
            yield self._emit(self._at(now), OpOutcome(outcome="other-outcome", reason=reason))
