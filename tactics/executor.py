"""MissionExecutor: starts missions on the robot, enacts plans, and ends missions with an outcome.

Serves ``mission/start``. In levels a and b (the reactive baseline) it sends the shortest route through the
targets in the default configuration, and after each task, below ``reactive_threshold`` of capacity, sends the
robot to the nearest station (fewest hops) to charge fully before going on. In levels c and d it records the
mission and the learned front in the model and enacts the plans the planner publishes (``plan/plans``): one at a
time, each replacing the robot's graph, each reported on ``tactic/outcome`` with its reaction time.

It is given every model change by the loop and lets the :class:`MissionTracker` decide tasks and the outcome; if
the robot's liveliness token goes (the loop's driver tells it), the mission ends ``other-outcome``.

Every handler is a :mod:`runtime.flow` generator: it emits messages and queries the robot by yielding, so the loop
runs it the same way live and in replay (where the robot's replies come from the recording).
"""

from __future__ import annotations

import itertools
from typing import Literal

import structlog

from runtime.domain.envmap import EnvMap
from runtime.domain.options import DEFAULT_CONFIG
from runtime.domain.spec import parse_spec
from runtime.errors import InputError
from runtime.flow import Emit, Flow, Query
from runtime.messages import (
    Cancel,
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
    RunGraph,
    TacticOutcome,
    TaskResult,
)
from runtime.model.knowledge import Knowledge
from runtime.planning.instructions import Instruction, format_graph
from runtime.planning.reactive import nearest_station
from runtime.ports import Clock
from runtime.settings import MissionSettings, PlannerSettings
from tactics.base import Outcome
from tactics.mission import ADAPTIVE_LEVELS, MissionTracker, plan_steps, route_instructions, route_path

__all__ = ["COMPONENT", "NO_ANSWER", "MissionExecutor"]

COMPONENT = "executor"

_EFFECT_TIMEOUT_S = 10.0
#: The cause the loop's driver gives a query nobody answered (the tactic timed out).
NO_ANSWER = "no-answer"
log = structlog.get_logger(component=COMPONENT)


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
        self.running_graph = False
        self._adaptations: list[TacticOutcome] = []
        self._clock = clock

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
        if level in ADAPTIVE_LEVELS:  # the planner makes the first plan (the mission analyzer asks for it)
            mission = OpMission(
                start=spec.start,
                targets=list(spec.targets),
                level=level,
                front=request.front,
                learning=request.learning,
            )
            yield self._emit(t, mission)
            log.info("mission_started", level=level, targets=list(spec.targets), front=len(request.front))
            return EffectReply(sim_time=t, ok=True, message="waiting for the first plan")
        moves = route_instructions(self._env, path, self._settings.speed_mps)
        graph_id = f"g{next(self._graphs)}"
        steps = plan_steps(self._env, moves, spec.start, DEFAULT_CONFIG)
        yield self._emit(
            t,
            OpMission(
                start=spec.start,
                targets=list(spec.targets),
                level=level,
                graph_id=graph_id,
                steps=steps,
                origin=spec.start,
            ),
        )
        outcome, why = yield from self._run_graph(RunGraph(sim_time=t, graph_id=graph_id, graph=format_graph(moves)))
        log.info("mission_started", level=level, graph=graph_id, targets=list(spec.targets), tactic=outcome.value)
        if outcome is not Outcome.DONE:
            yield self._emit(t, OpOutcome(outcome="other-outcome", reason=f"robot refused: {why}"))
            return EffectReply(sim_time=t, ok=False, cause="robot-refused", message=why)
        return EffectReply(sim_time=t, ok=True, message=graph_id)

    # --- tactics -----------------------------------------------------------------------------------------

    def _run_graph(self, request: RunGraph) -> Flow[tuple[Outcome, str]]:
        """The run-graph tactic; the graph sent is published on ``tactic/graph`` so recordings hold it."""
        yield Emit("tactic/graph", request, COMPONENT)
        reply: EffectReply = yield Query("effect/run_graph", request, _EFFECT_TIMEOUT_S)
        if reply.cause == NO_ANSWER:
            return Outcome.TIMED_OUT, reply.message
        self.running_graph = reply.ok
        return (Outcome.DONE, "") if reply.ok else (Outcome.FAILED, f"{reply.cause}: {reply.message}")

    def _enact(
        self,
        graph_id: str,
        graph: str,
        steps: list[PlanStep],
        origin: str,
        trigger: str,
        *,
        now: float,
        problem_sim: float,
        problem_wall_ns: int,
        planning_wall_s: float | None,
        front: list[FrontEntry] | None = None,
        rescue: Rescue | None = None,
    ) -> Flow[None]:
        """Replace the robot's graph: record the plan in the model, send it, report the tactic's outcome."""
        t = self._at(now)
        yield self._emit(
            t,
            OpPlan(graph_id=graph_id, steps=steps, origin=origin, trigger=trigger, front=front or [], rescue=rescue),
        )
        request = RunGraph(sim_time=t, graph_id=graph_id, graph=graph)
        outcome, why = yield from self._run_graph(request)
        configs = sorted({s.config for s in steps})
        reconfigurations = sum(1 for s in steps if s.kind == "config")
        report = TacticOutcome(
            sim_time=t,
            tactic="run-graph",
            graph_id=graph_id,
            outcome=outcome.value,
            reason=why,
            trigger=trigger,
            reaction_sim_s=max(0.0, t - problem_sim),
            reaction_wall_s=(self._clock.wall_ns() - problem_wall_ns) / 1e9 if problem_wall_ns else None,
            planning_wall_s=planning_wall_s,
            configs_used=configs,
            reconfigurations=reconfigurations,
            rescue=rescue,
        )
        self._adaptations.append(report)
        log.info("tactic_enacted", graph=graph_id, trigger=trigger, outcome=outcome.value)
        yield Emit("tactic/outcome", report, COMPONENT)
        if outcome is not Outcome.DONE:
            yield self._emit(t, OpOutcome(outcome="other-outcome", reason=f"the robot did not take the plan: {why}"))

    def on_plan(self, plan: PlanMessage, now: float) -> Flow[None]:
        """Enact a plan for the running graph (drop one for another; an unreadable graph ends the mission)."""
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
        yield from self._enact(
            plan.graph_id,
            plan.graph if plan.instructions else format_graph([]),  # the planner wrote the text (no graph: "")
            plan.steps,
            plan.origin,
            plan.trigger,
            now=now,
            problem_sim=plan.problem_sim_time,
            problem_wall_ns=plan.problem_seen_wall_ns,
            planning_wall_s=plan.planning_wall_s,
            front=plan.front,
            rescue=plan.rescue,
        )

    def _reactive_charge(self, model: Knowledge) -> tuple[list[Instruction], str] | None:
        """Levels a/b: after a task, below the threshold, go to the nearest station, charge fully, go on."""
        mission = model.mission
        remaining = list(mission.targets[mission.next_task :])
        if not remaining or model.robot.charge_mwh >= self._planner.reactive_threshold * self._capacity:
            return None
        here = mission.targets[mission.next_task - 1]
        to_station = nearest_station(self._env, here)
        if to_station is None:
            return None
        station = to_station[-1]
        onward = route_path(self._env.without_edges(mission.blocked), station, remaining)
        if onward is None:
            return None
        speed = self._settings.speed_mps
        instructions = route_instructions(self._env, to_station, speed) if len(to_station) > 1 else []
        instructions.append(Instruction("Charge", (self._capacity,)))
        instructions += route_instructions(self._env, onward, speed)
        return instructions, here

    # --- following ---------------------------------------------------------------------------------------

    def on_change(self, model: Knowledge, change: ModelChange, now: float) -> Flow[None]:
        """Follow the model: report tasks, charge reactively (levels a, b), end the mission, ask the tracker."""
        self._replica = model
        mission = model.mission
        if isinstance(change.operation, OpTask):
            status = MissionStatus(sim_time=change.sim_time, tasks=self._tasks(), charge_mwh=model.robot.charge_mwh)
            yield Emit("mission/status", status, COMPONENT)
            if mission.level not in ADAPTIVE_LEVELS and (reactive := self._reactive_charge(model)):
                instructions, here = reactive
                graph_id = f"g{next(self._graphs)}"
                steps = plan_steps(self._env, instructions, here, model.robot.config)
                yield from self._enact(
                    graph_id,
                    format_graph(instructions),
                    steps,
                    here,
                    "reactive-charge",
                    now=now,
                    problem_sim=change.sim_time,
                    problem_wall_ns=0,
                    planning_wall_s=None,
                )
        if isinstance(change.operation, OpOutcome) and mission.outcome:
            if self.running_graph:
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
        """Stop the robot's graph (whatever the answer: the graph is no longer ours)."""
        yield Query("effect/cancel", Cancel(sim_time=self._at(now)), 2.0)
        self.running_graph = False

    def _tasks(self) -> list[TaskResult]:
        mission = self._replica.mission
        return [
            TaskResult(target=t, reached_at=mission.reached_at[i] if i < len(mission.reached_at) else None)
            for i, t in enumerate(mission.targets)
        ]

    def robot_lost(self, now: float) -> Flow[None]:
        """The robot's liveliness token went: a running mission ends ``other-outcome``."""
        mission = self._replica.mission
        if mission.targets and not mission.outcome:
            self.running_graph = False
            reason = "the robot process went away (its liveliness token was dropped)"
            log.warning("robot_lost", reason=reason)
            yield self._emit(self._at(now), OpOutcome(outcome="other-outcome", reason=reason))
