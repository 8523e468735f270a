"""MissionExecutor: starts missions on the robot, enacts plans, and ends missions with an outcome.

Serves ``mission/start``. In levels a and b (the reactive baseline) it sends the shortest route through the
targets in the default configuration, and after each task, below ``reactive_threshold`` of capacity, sends the
robot to the nearest station (fewest hops) to charge fully before going on. In levels c and d it records the
mission and the learned front in the model and enacts the plans the planner publishes (``plan/plans``): one at a
time, each replacing the robot's graph, each reported on ``tactic/outcome`` with its reaction time.

It follows ``model/changes`` with a replica and lets the :class:`MissionTracker` decide tasks and the outcome, and
watches the robot's liveliness token: if the robot goes, the mission ends ``other-outcome``.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import time
from typing import Literal

import structlog

from robot_sim import COMPONENT as ROBOT
from runtime.domain.envmap import EnvMap
from runtime.domain.options import DEFAULT_CONFIG
from runtime.domain.spec import parse_spec
from runtime.errors import BusError, InputError
from runtime.messages import (
    Cancel,
    EffectReply,
    FrontEntry,
    Message,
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
    RunGraph,
    TacticOutcome,
    TaskResult,
    decode,
)
from runtime.model.knowledge import Knowledge
from runtime.model.replica import follow_model
from runtime.planning.instructions import Instruction, format_graph, parse_graph
from runtime.planning.reactive import nearest_station
from runtime.ports import Bus, Sample
from runtime.receive import received
from runtime.settings import MissionSettings, PlannerSettings
from tactics.base import Outcome
from tactics.mission import ADAPTIVE_LEVELS, MissionTracker, plan_steps, route_instructions, route_path

__all__ = ["COMPONENT", "MissionExecutor"]

COMPONENT = "executor"

_EFFECT_TIMEOUT_S = 10.0
log = structlog.get_logger(component=COMPONENT)


class MissionExecutor:
    """One mission at a time; ``run`` until cancelled."""

    def __init__(
        self, bus: Bus, env: EnvMap, settings: MissionSettings, planner: PlannerSettings, capacity_mwh: float
    ) -> None:
        self._bus = bus
        self._env = env
        self._settings = settings
        self._planner = planner
        self._capacity = capacity_mwh
        self._replica = Knowledge()
        self._tracker: MissionTracker | None = None
        self._graphs = itertools.count(1)
        self._running_graph = False
        self._adaptations: list[TacticOutcome] = []
        self._lock = asyncio.Lock()  # one adaptation at a time

    def _key(self, layer: str, name: str) -> str:
        return self._bus.keys.key(layer, name)

    async def _emit(self, sim_time: float, operation: Operation) -> None:
        await self._bus.publish(self._key("tactic", "ops"), ModelOp(sim_time=sim_time, operation=operation), COMPONENT)

    # --- starting ----------------------------------------------------------------------------------------

    async def _start(self, sample: Sample) -> Message:
        try:
            request = decode(MissionStart, sample.payload, sample.key)
            spec = parse_spec(request.spec, "mission/start")
            spec.check_against(self._env, "mission/start")
        except InputError as exc:
            log.warning("mission_refused", error=str(exc))
            return EffectReply(sim_time=self._replica.sim_time, ok=False, cause="bad-spec", message=str(exc))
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
            await self._emit(t, mission)
            log.info("mission_started", level=level, targets=list(spec.targets), front=len(request.front))
            return EffectReply(sim_time=t, ok=True, message="waiting for the first plan")
        moves = route_instructions(self._env, path, self._settings.speed_mps)
        graph_id = f"g{next(self._graphs)}"
        steps = plan_steps(self._env, moves, spec.start, DEFAULT_CONFIG)
        await self._emit(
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
        outcome, why = await self._run_graph(RunGraph(sim_time=t, graph_id=graph_id, graph=format_graph(moves)))
        log.info("mission_started", level=level, graph=graph_id, targets=list(spec.targets), tactic=outcome.value)
        if outcome is not Outcome.DONE:
            await self._emit(t, OpOutcome(outcome="other-outcome", reason=f"robot refused: {why}"))
            return EffectReply(sim_time=t, ok=False, cause="robot-refused", message=why)
        return EffectReply(sim_time=t, ok=True, message=graph_id)

    # --- tactics -----------------------------------------------------------------------------------------

    async def _run_graph(self, request: RunGraph) -> tuple[Outcome, str]:
        """The run-graph tactic; the graph sent is published on ``tactic/graph`` so recordings hold it."""
        await self._bus.publish(self._key("tactic", "graph"), request, COMPONENT)
        try:
            sample = await self._bus.query(self._key("effect", "run_graph"), request, _EFFECT_TIMEOUT_S)
            reply = decode(EffectReply, sample.payload, sample.key)
        except BusError as exc:
            return Outcome.TIMED_OUT, str(exc)
        except InputError as exc:
            return Outcome.FAILED, str(exc)
        self._running_graph = reply.ok
        return (Outcome.DONE, "") if reply.ok else (Outcome.FAILED, f"{reply.cause}: {reply.message}")

    async def _enact(
        self,
        graph_id: str,
        instructions: list[Instruction],
        steps: list[PlanStep],
        origin: str,
        trigger: str,
        *,
        problem_sim: float,
        problem_wall_ns: int,
        planning_wall_s: float | None,
        front: list[FrontEntry] | None = None,
    ) -> None:
        """Replace the robot's graph: record the plan in the model, send it, report the tactic's outcome."""
        t = self._replica.sim_time
        await self._emit(t, OpPlan(graph_id=graph_id, steps=steps, origin=origin, trigger=trigger, front=front or []))
        request = RunGraph(sim_time=t, graph_id=graph_id, graph=format_graph(instructions))
        outcome, why = await self._run_graph(request)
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
            reaction_wall_s=(time.time_ns() - problem_wall_ns) / 1e9 if problem_wall_ns else None,
            planning_wall_s=planning_wall_s,
            configs_used=configs,
            reconfigurations=reconfigurations,
        )
        self._adaptations.append(report)
        log.info("tactic_enacted", graph=graph_id, trigger=trigger, outcome=outcome.value)
        await self._bus.publish(self._key("tactic", "outcome"), report, COMPONENT)
        if outcome is not Outcome.DONE:
            await self._emit(t, OpOutcome(outcome="other-outcome", reason=f"the robot did not take the plan: {why}"))

    async def _on_plan(self, plan: PlanMessage) -> None:
        async with self._lock:
            mission = self._replica.mission
            if mission.outcome or plan.for_graph != mission.graph_id:
                log.info("plan_dropped", graph=plan.graph_id, for_graph=plan.for_graph, current=mission.graph_id)
                return
            if plan.status == "unchanged":
                log.info("plan_unchanged", graph=plan.graph_id, for_graph=plan.for_graph)
                if plan.front:
                    # The plan stays, but what was re-learned is knowledge: later checks use the new front.
                    await self._emit(self._replica.sim_time, OpFront(trigger=plan.trigger, front=plan.front))
                return
            if plan.status == "infeasible":
                await self._emit(
                    self._replica.sim_time, OpOutcome(outcome="other-outcome", reason=f"no plan: {plan.reason}")
                )
                return
            await self._enact(
                plan.graph_id,
                parse_graph(plan.graph, f"plan {plan.graph_id}"),
                plan.steps,
                plan.origin,
                plan.trigger,
                problem_sim=plan.problem_sim_time,
                problem_wall_ns=plan.problem_seen_wall_ns,
                planning_wall_s=plan.planning_wall_s,
                front=plan.front,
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

    async def _follow(self, model: Knowledge, change: ModelChange) -> None:
        self._replica = model
        mission = model.mission
        if isinstance(change.operation, OpTask):
            status = MissionStatus(sim_time=change.sim_time, tasks=self._tasks(), charge_mwh=model.robot.charge_mwh)
            await self._bus.publish(self._key("mission", "status"), status, COMPONENT)
            if mission.level not in ADAPTIVE_LEVELS and (reactive := self._reactive_charge(model)):
                instructions, here = reactive
                graph_id = f"g{next(self._graphs)}"
                steps = plan_steps(self._env, instructions, here, model.robot.config)
                async with self._lock:
                    await self._enact(
                        graph_id,
                        instructions,
                        steps,
                        here,
                        "reactive-charge",
                        problem_sim=change.sim_time,
                        problem_wall_ns=0,
                        planning_wall_s=None,
                    )
        if isinstance(change.operation, OpOutcome) and mission.outcome:
            if self._running_graph:
                await self._cancel_robot()
            done = MissionDone(
                sim_time=change.sim_time,
                outcome=mission.outcome,  # type: ignore[arg-type]
                reason=mission.reason,
                tasks=self._tasks(),
                charge_mwh=model.robot.charge_mwh,
                adaptations=self._adaptations,
            )
            log.info("mission_ended", outcome=mission.outcome, reason=mission.reason)
            await self._bus.publish(self._key("mission", "done"), done, COMPONENT)
            return
        if self._tracker is not None:
            for operation in self._tracker.on_change(model, change.operation):
                await self._emit(change.sim_time, operation)

    async def _cancel_robot(self) -> None:
        with contextlib.suppress(BusError):
            await self._bus.query(self._key("effect", "cancel"), Cancel(sim_time=self._replica.sim_time), 2.0)
        self._running_graph = False

    def _tasks(self) -> list[TaskResult]:
        mission = self._replica.mission
        return [
            TaskResult(target=t, reached_at=mission.reached_at[i] if i < len(mission.reached_at) else None)
            for i, t in enumerate(mission.targets)
        ]

    async def _plans(self) -> None:
        async with self._bus.subscribe(self._key("plan", "plans")) as inbox:
            async for _, plan in received(inbox, PlanMessage, log):
                await self._on_plan(plan)

    async def _health(self) -> None:
        """End a running mission when the robot's liveliness token goes."""
        async with self._bus.watch_alive(self._bus.keys.alive(ROBOT)) as changes:
            async for change in changes:
                mission = self._replica.mission
                if not change.alive and mission.targets and not mission.outcome:
                    self._running_graph = False
                    reason = "the robot process went away (its liveliness token was dropped)"
                    log.warning("robot_lost", reason=reason)
                    await self._emit(self._replica.sim_time, OpOutcome(outcome="other-outcome", reason=reason))

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Serve until cancelled; on the way out, stop the robot if a graph of ours is running."""
        try:
            following = asyncio.Event()
            async with (
                self._bus.alive(COMPONENT),
                self._bus.serve(self._key("mission", "start"), self._start),
                asyncio.TaskGroup() as group,
            ):
                group.create_task(follow_model(self._bus, COMPONENT, self._follow, following))
                group.create_task(self._plans())
                group.create_task(self._health())
                await following.wait()
                if ready is not None:
                    ready.set()
        finally:
            if self._running_graph:
                with contextlib.suppress(TimeoutError, asyncio.CancelledError):
                    async with asyncio.timeout(3.0):
                        await self._cancel_robot()
