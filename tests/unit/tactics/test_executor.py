"""The executor and the planner component, through the flow driver, against the robot engine on a fake world.

A :class:`Bench` is the whole loop (``build_loop``) run by :func:`arcus.runtime.loop.flow.run_flow` with a ``Driver``
whose queries the robot engine answers (``SimEngine`` on ``KinematicWorld``, no physics library), or nobody answers
when the test says so; the robot's telemetry goes back into the loop, step by step. What is asserted is what the
executor and the planner publish, and what the robot was asked.
"""

from __future__ import annotations

from typing import Any

from model_changes import model_change

from arcus.robot_sim.engine import Output, SimEngine
from arcus.robot_sim.kinematic_world import KinematicWorld
from arcus.runtime.clock import ManualClock
from arcus.runtime.domain import cp1
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.loop.dataflow import Loop, build_loop
from arcus.runtime.loop.flow import Driver, Offload, Publish, Query, inline, run_flow
from arcus.runtime.messages import (
    EffectReply,
    FrontEntry,
    IgEvent,
    Message,
    MissionDone,
    MissionStart,
    ModelChange,
    OpInstruction,
    PlaceObstacle,
    PlanMessage,
    Problem,
    Reset,
    RunGraph,
    SetBattery,
    TacticOutcome,
)
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.settings import ArcusSettings, SimSettings
from arcus.tactics.base import NO_ANSWER, Outcome, Status
from arcus.tactics.run_graph import RunGraphTactic
from arcus.tactics.set_config import SetConfigTactic

FLAT_30W = PolynomialModel(("a",), 30.0, ())
FRONT = [FrontEntry(config=DEFAULT_CONFIG, power_w=30.0, speed=0.68)]
WALL_NS = 1_700_000_000 * 10**9


class Bench:
    """The loop over a fake robot: start a mission, step the robot, read what was published and asked."""

    def __init__(self, *, start: str = "l1", silent: tuple[str, ...] = ()) -> None:
        self.env = cp1.default_map()
        self.clock = ManualClock(wall_ns=WALL_NS)
        self.loop: Loop = build_loop(self.env, ArcusSettings(), self.clock)
        self.robot = SimEngine(KinematicWorld(), self.env, SimSettings())
        self.silent = set(silent)  # effects nobody answers (the query times out)
        self.published: list[tuple[str, Message]] = []
        self.asked: list[tuple[str, Message]] = []
        self.heard: list[Message] = []  # what the robot published
        self._seq = 0
        wp = self.env.waypoints[start]
        reset = Reset(sim_time=0, x=wp.x, y=wp.y, yaw=0.0, config=DEFAULT_CONFIG, power_model=FLAT_30W.to_json())
        reply, outputs = self.robot.reset(reset)
        assert reply.ok
        self._pending = outputs
        self.driver: Driver[Any] = Driver(publish=self._publish, query=self._query, offload=self._offload)

    def _publish(self, request: Publish) -> None:
        self.published.append((request.key, request.message))

    def _offload(self, request: Offload) -> Any:
        return inline(request)

    def _query(self, request: Query) -> EffectReply:
        self.asked.append((request.key, request.request))
        effect = request.key.removeprefix("effect/")
        if effect in self.silent:
            return EffectReply(sim_time=request.request.sim_time, ok=False, cause=NO_ANSWER, message="no answer")
        reply, outputs = getattr(self.robot, effect)(request.request)
        self._pending += outputs
        return reply  # type: ignore[no-any-return]

    def feed(self, outputs: list[Output]) -> None:
        """What the robot said outside a query (a perturbation's effect), delivered with the next step."""
        self._pending += outputs

    def run(self, flow: Any) -> Any:
        """Run one of the loop's flows to its end; then what the robot said meanwhile."""
        value = run_flow(flow, self.driver)
        self._deliver()
        return value

    def _deliver(self) -> None:
        while self._pending:
            batch, self._pending = self._pending, []
            for key, message in batch:
                self._seq += 1
                stamped = message.model_copy(update={"seq": self._seq, "source": "robot_sim"})
                self.heard.append(stamped)
                run_flow(self.loop.feed(key, stamped), self.driver)

    def start(self, targets: tuple[str, ...], level: str = "a") -> EffectReply:
        spec = MissionSpec(start="l1", targets=targets, level=level)
        front = FRONT if level in ("c", "d") else []
        reply = self.run(self.loop.start(MissionStart(sim_time=0.0, spec=spec.to_json(), front=front)))
        assert isinstance(reply, EffectReply)
        return reply

    def step(self, until: Any, limit: int = 200_000) -> None:
        """Step the robot (feeding the loop) until ``until()`` holds; fail past ``limit`` steps."""
        for _ in range(limit):
            if until():
                return
            self._pending += self.robot.step()
            self.clock.advance(self.robot._dt)
            self._deliver()
        raise AssertionError(f"not reached in {limit} steps")

    def of(self, cls: type[Message], key: str | None = None) -> list[Any]:
        return [m for k, m in self.published if isinstance(m, cls) and (key is None or k == key)]

    def done(self) -> MissionDone | None:
        found = self.of(MissionDone)
        return found[-1] if found else None

    def effects(self) -> list[str]:
        return [key for key, _ in self.asked]


class TestStartingAMission:
    def test_level_a_sends_the_route_as_one_graph_and_holds_it(self) -> None:
        """A level-a start: the route's graph is published on tactic/graph, sent, taken; the robot runs it."""
        bench = Bench()
        reply = bench.start(("l2",))
        assert reply.ok
        assert reply.message == "g1"
        (graph,) = bench.of(RunGraph, "tactic/graph")
        assert bench.effects() == ["effect/run_graph"]
        sent = bench.asked[0][1]
        assert isinstance(sent, RunGraph)
        assert (sent.graph_id, sent.graph) == (graph.graph_id, graph.graph)
        assert graph.graph.startswith("P(V(1, do MoveAbsH(")
        assert bench.loop.executor.running_graph
        assert bench.robot.running

    def test_a_start_the_robot_does_not_answer_ends_the_mission_refused(self) -> None:
        """run_graph times out: the start is refused with the driver's cause, and the mission ends other-outcome."""
        bench = Bench(silent=("run_graph",))
        reply = bench.start(("l2",))
        assert (reply.ok, reply.cause) == (False, "robot-refused")
        assert reply.message == "no answer"
        done = bench.done()
        assert done is not None
        assert done.outcome == "other-outcome"
        assert not bench.loop.executor.running_graph
        assert bench.effects() == ["effect/run_graph"]  # nothing of ours to cancel: the robot never took it


class TestEndingAMission:
    def test_at_goal_the_graph_is_cancelled_once_and_the_mission_done(self) -> None:
        """The robot reaches the target: tasks reported, the mission done at-goal, the graph terminated (a cancel)."""
        bench = Bench()
        bench.start(("l2",))
        bench.step(until=bench.done)
        done = bench.done()
        assert done is not None
        assert done.outcome == "at-goal"
        assert [t.target for t in done.tasks if t.reached_at is not None] == ["l2"]
        assert bench.effects() == ["effect/run_graph", "effect/cancel"]
        assert not bench.loop.executor.running_graph
        assert list(bench.run(bench.loop.stop()) or []) == []
        assert bench.effects()[-1] == "effect/cancel"

    def test_a_failed_instruction_ends_a_level_a_mission_and_cancels(self) -> None:
        """The robot cannot move (stuck): its instruction fails for no progress; level a does not adapt, so the
        mission ends other-outcome naming the failure, and the graph is cancelled."""
        bench = Bench()
        bench.start(("l2",))
        bench.robot._world.blocked = True  # type: ignore[attr-defined]
        bench.step(until=bench.done)
        done = bench.done()
        assert done is not None
        assert done.outcome == "other-outcome"
        assert "instruction failed: no-progress" in done.reason
        assert bench.effects() == ["effect/run_graph", "effect/cancel"]

    def test_stopping_the_loop_mid_graph_cancels_the_robots_graph(self) -> None:
        """Loop.stop while the robot drives: one cancel, and the robot stands still after it."""
        bench = Bench()
        bench.start(("l2",))
        bench.step(until=lambda: bench.robot.sim_time > 2.0)
        bench.run(bench.loop.stop())
        assert bench.effects() == ["effect/run_graph", "effect/cancel"]
        assert not bench.robot.running
        assert not bench.loop.executor.running_graph


class TestPlans:
    def test_level_c_waits_for_the_planner_and_runs_its_first_plan(self) -> None:
        """Level c: the start records the mission; the planner's first plan (for no graph yet) is run as sent."""
        bench = Bench()
        reply = bench.start(("l2",), level="c")
        assert reply.ok
        assert reply.message == "waiting for the first plan"
        bench.step(until=lambda: bench.of(TacticOutcome))
        (plan,) = bench.of(PlanMessage)
        (report,) = bench.of(TacticOutcome)
        (sent,) = bench.of(RunGraph, "tactic/graph")
        assert (plan.for_graph, plan.status) == ("", "ok")
        assert sent.graph_id == plan.graph_id
        assert sent.graph == plan.graph
        assert (report.outcome, report.trigger, report.graph_id) == ("done", "new-mission", plan.graph_id)
        assert report.planning_wall_s == 0.0  # the injected clock stood still while it planned

    def test_a_plan_arriving_while_a_graph_runs_replaces_it(self) -> None:
        """The battery drops while the first plan drives: the energy predictor's problem is planned for, and the new
        graph replaces the running one on the robot (which reports it cancelled, replaced: no cancel is sent)."""
        bench = Bench()
        bench.start(("l5",), level="c")
        bench.step(until=lambda: bench.robot.running and bench.robot.sim_time > 1.0)
        first = bench.of(RunGraph, "tactic/graph")[-1].graph_id
        reply, outputs = bench.robot.set_battery(SetBattery(sim_time=bench.robot.sim_time, charge_mwh=3000.0))
        assert reply.ok
        bench.feed(outputs)
        bench.step(until=lambda: len(bench.of(TacticOutcome)) >= 2)
        replan = bench.of(PlanMessage)[-1]
        assert (replan.for_graph, replan.trigger, replan.status) == (first, "energy", "ok")
        assert bench.of(RunGraph, "tactic/graph")[-1].graph_id == replan.graph_id
        assert bench.of(TacticOutcome)[-1].outcome == "done"
        bench.step(until=bench.done)
        ends = [
            (m.graph_id, m.status, m.reason) for m in bench.heard if isinstance(m, IgEvent) and m.status != "started"
        ]
        assert (first, "graph-cancelled", "replaced") in ends
        assert bench.effects() == ["effect/run_graph", "effect/run_graph", "effect/cancel"]
        done = bench.done()
        assert done is not None
        assert done.outcome == "at-goal", done.reason

    def test_a_failed_instruction_in_level_c_is_planned_around(self) -> None:
        """An obstacle stops the robot (its instruction fails, obstacle-ahead): level c adapts, blocking the edge and
        sending a plan around it, and the mission still reaches its target."""
        bench = Bench()
        bench.start(("l5",), level="c")
        bench.step(until=lambda: bench.robot.running and bench.robot.sim_time > 1.0)
        first = bench.of(RunGraph, "tactic/graph")[-1].graph_id
        a, b = bench.env.waypoints["l2"], bench.env.waypoints["l3"]  # on the way, with a way around
        reply, outputs = bench.robot.place_obstacle(PlaceObstacle(sim_time=1.0, x=(a.x + b.x) / 2, y=(a.y + b.y) / 2))
        assert reply.ok, reply
        bench.feed(outputs)
        bench.step(until=bench.done)
        failed = [m for m in bench.heard if isinstance(m, IgEvent) and m.status == "graph-failed"]
        assert [(m.graph_id, m.reason) for m in failed] == [(first, "obstacle-ahead")]
        replan = bench.of(PlanMessage)[-1]
        assert (replan.for_graph, replan.trigger, replan.status) == (first, "blocked-edge", "ok")
        done = bench.done()
        assert done is not None
        assert done.outcome == "at-goal", done.reason

    def test_a_plan_for_a_graph_no_longer_running_is_dropped(self) -> None:
        """A plan answering an older graph is not sent: the robot keeps the graph it runs."""
        bench = Bench()
        bench.start(("l2",))
        stale = PlanMessage(
            sim_time=0.5, trigger="energy", for_graph="g0", graph_id="p9", status="ok",
            planning_wall_s=0.0, problem_sim_time=0.5,
        )  # fmt: skip
        bench.run(bench.loop.executor.on_plan(stale, bench.loop.sim_time))
        assert bench.effects() == ["effect/run_graph"]
        assert bench.loop.executor.running_graph

    def test_a_plan_the_robot_does_not_answer_is_reported_timed_out_and_ends_the_mission(self) -> None:
        """The first plan's run_graph times out: the tactic is reported timed-out and the mission ends."""
        bench = Bench(silent=("run_graph",))
        bench.start(("l2",), level="c")
        bench.step(until=bench.done, limit=10)
        (report,) = bench.of(TacticOutcome)
        assert (report.outcome, report.reason) == ("timed-out", "no answer")
        done = bench.done()
        assert done is not None
        assert done.outcome == "other-outcome"
        assert "did not take the plan" in done.reason


class TestPlannerComponent:
    def _problem(self, bench: Bench, graph_id: str) -> Problem:
        model = bench.loop.model
        return Problem(sim_time=model.sim_time, kind="energy", graph_id=graph_id, detail="test", version=model.version)

    def test_a_problem_about_a_graph_no_longer_running_is_merged(self) -> None:
        """Once the first plan runs, a problem about another graph is merged: no plan comes of it."""
        bench = Bench()
        bench.start(("l2",), level="c")
        bench.step(until=lambda: bench.of(TacticOutcome))
        assert bench.run(bench.loop.planner.on_problem(self._problem(bench, "p0"))) is None

    def test_a_problem_about_the_running_plan_is_answered_once(self) -> None:
        """The first problem about the running plan gets a plan for it; a second about the same plan is merged
        (the plan it would replace is already replaced), unless the answer was that the plan stays."""
        bench = Bench()
        bench.start(("l5",), level="c")
        bench.step(until=lambda: bench.of(TacticOutcome))
        running = bench.loop.model.mission.graph_id
        answer = bench.run(bench.loop.planner.on_problem(self._problem(bench, running)))
        assert isinstance(answer, PlanMessage)
        assert answer.for_graph == running
        again = bench.run(bench.loop.planner.on_problem(self._problem(bench, running)))
        assert (again is None) == (answer.status != "unchanged")

    def test_a_second_adaptive_mission_on_the_same_loop_gets_its_first_plan(self) -> None:
        """A long-lived daemon: after a level c mission ends at-goal, the next level c mission's first problem (about
        no graph yet, as the first one's was) is planned for, not merged as already answered."""
        bench = Bench()
        bench.start(("l2",), level="c")
        bench.step(until=lambda: bench.done() is not None)
        assert bench.done().outcome == "at-goal"  # type: ignore[union-attr]
        bench.published.clear()
        reply, outputs = bench.robot.reset(
            Reset(sim_time=0, x=bench.env.waypoints["l1"].x, y=bench.env.waypoints["l1"].y, yaw=0.0,
                  config=DEFAULT_CONFIG, power_model=FLAT_30W.to_json())
        )  # fmt: skip
        assert reply.ok
        bench.feed(outputs)
        assert bench.start(("l2",), level="c").ok
        bench.step(until=lambda: bench.done() is not None)
        (plan,) = [p for p in bench.of(PlanMessage) if p.trigger == "new-mission"]
        assert plan.status == "ok"
        assert bench.done().outcome == "at-goal"  # type: ignore[union-attr]


class TestTacticLifecycle:
    def _change(self, status: str) -> ModelChange:
        op = OpInstruction(graph_id="g7", index=0, status=status, reason="", x=0.0, y=0.0, charge_mwh=1.0)  # type: ignore[arg-type]
        return model_change(op, 3.0, version=2, source="ig_gauge")

    def test_a_run_graph_tactic_runs_once_taken_succeeds_on_graph_done_and_cancels_on_terminate(self) -> None:
        """start: published and sent, RUNNING; update: SUCCESS on the robot's graph-done for its graph (another
        graph's report changes nothing); terminate: a cancel at the time given, INVALID after."""
        asked: list[Message] = []

        def query(request: Query) -> EffectReply:
            asked.append(request.request)
            return EffectReply(sim_time=request.request.sim_time, ok=True)

        def driver(request: Any) -> Any:
            return query(request) if isinstance(request, Query) else None  # a tactic's Emit stays with the executor

        tactic = RunGraphTactic("g7", "P(V(1, end)::\nnil)")
        assert run_flow(tactic.start(2.0), driver) is Outcome.DONE
        assert tactic.status is Status.RUNNING
        other = self._change("graph-done").model_copy(
            update={"operation": self._change("graph-done").operation.model_copy(update={"graph_id": "g6"})}
        )
        assert tactic.update(Knowledge(), other) is Status.RUNNING
        assert tactic.update(Knowledge(), self._change("graph-done")) is Status.SUCCESS
        run_flow(tactic.terminate(4.0), driver)
        assert tactic.status is Status.INVALID  # type: ignore[comparison-overlap]  # terminate changed it
        assert [type(m).__name__ for m in asked] == ["RunGraph", "Cancel"]
        assert asked[1].sim_time == 4.0

    def test_a_refused_graph_is_a_failure_with_the_robots_cause(self) -> None:
        """The robot refuses: FAILED, the status FAILURE, the reason its cause and message."""
        refuse = EffectReply(sim_time=0.0, ok=False, cause="bad-graph", message="line 1")
        tactic = RunGraphTactic("g1", "nonsense")
        assert run_flow(tactic.start(0.0), lambda r: refuse if isinstance(r, Query) else None) is Outcome.FAILED
        assert (tactic.status, tactic.reason) == (Status.FAILURE, "bad-graph: line 1")

    def test_set_config_is_done_as_soon_as_the_robot_takes_it(self) -> None:
        """SetConfigTactic asks effect/set_config with its configuration; taken, it has succeeded."""
        asked: list[Query] = []

        def query(request: Query) -> EffectReply:
            asked.append(request)
            return EffectReply(sim_time=0.0, ok=True)

        tactic = SetConfigTactic(5)
        assert run_flow(tactic.start(1.0), Driver(publish=lambda r: None, query=query, offload=inline)) is Outcome.DONE
        assert tactic.status is Status.SUCCESS
        assert asked[0].key == "effect/set_config"
        assert asked[0].request.config == 5  # type: ignore[attr-defined]
