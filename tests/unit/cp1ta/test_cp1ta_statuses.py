"""What the harness is told, read off the model: one status per event, the plan to the next target, the outcome."""

from __future__ import annotations

from typing import Any

from arcus.runtime.cp1ta.adapter import done_outcome
from arcus.runtime.cp1ta.statuses import StatusTracker, charge_int, plan_to_target
from arcus.runtime.domain import cp1
from arcus.runtime.messages import (
    ModelChange,
    OpInstruction,
    OpMission,
    OpPlan,
    OpSetCharge,
    OpTask,
    PlanMessage,
    PlanStep,
    Problem,
)
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.replica import Replica

ENV = cp1.default_map()


def _moves(*names: str) -> list[PlanStep]:
    return [PlanStep(kind="move", to=name, config=0) for name in names]


class Run:
    """A replica and a tracker fed the same changes, as the gate feeds them."""

    def __init__(self) -> None:
        self.replica = Replica()
        self.tracker = StatusTracker(ENV, "l1", 32560.0)
        self.version = 0

    def change(self, operation: Any, t: float) -> list[str]:
        self.version += 1
        change = ModelChange(
            sim_time=t,
            version=self.version,
            operation=operation,
            op_sim_time=t,
            from_key="k",
            from_source="s",
            from_seq=1,
        )
        return [s.status for s in self.tracker.on_change(self.replica.apply(change), change)]

    @property
    def model(self) -> Knowledge:
        return self.replica.model


def _level_c_running() -> Run:
    run = Run()
    run.tracker.live(run.model, ("l2", "l4"))
    run.tracker.started = True
    assert run.change(OpMission(start="l1", targets=["l2", "l4"], level="c"), 0.0) == []
    plan = OpPlan(graph_id="g1", steps=_moves("l2", "l3", "l4"), origin="l1", trigger="new-mission")
    assert run.change(plan, 0.0) == [], "the first plan is the path live announced: no adaptation"
    return run


class TestStatuses:
    def test_a_task_reached_is_one_at_waypoint_with_the_plan_to_the_next(self) -> None:
        """Task 1 reached at l2: at-waypoint, where the robot was, the plan l2 -> l3 -> l4."""
        run = _level_c_running()
        run.change(
            OpInstruction(graph_id="g1", index=0, status="succeeded", reason="", x=-21.2, y=11.0, charge_mwh=3e4), 12.3
        )
        codes = run.change(OpTask(index=0, target="l2"), 12.3)
        assert codes == ["at-waypoint"]
        assert run.tracker.announced == ["l2", "l3", "l4"]
        finished = run.tracker.finished[0]
        assert (finished.name, finished.x, finished.sim_time) == ("l2", -21.2, 12)
        assert run.change(OpTask(index=0, target="l2"), 12.5) == [], "the same task is not reported twice"

    def test_charging_starts_and_stops(self) -> None:
        """The battery's charging flag going on and off: charging-started, then charging-done, once each."""
        run = _level_c_running()
        on = OpSetCharge(charge_mwh=5000.0, charging=True, power_w=0.0, config=0)
        off = OpSetCharge(charge_mwh=30000.0, charging=False, power_w=20.0, config=0)
        assert run.change(on, 50.0) == ["charging-started"]
        assert run.change(on, 51.0) == []
        assert run.change(off, 400.0) == ["charging-done"]

    def test_a_problem_then_a_new_plan_is_adapt_started_then_adapt_done(self) -> None:
        """A blocked edge on the running plan, then a plan around it: adapt-done has it from where the robot heads."""
        run = _level_c_running()
        run.change(
            OpInstruction(graph_id="g1", index=0, status="succeeded", reason="", x=-21, y=11, charge_mwh=3e4), 12
        )
        assert run.change(OpTask(index=0, target="l2"), 12.0) == ["at-waypoint"]
        problem = Problem(sim_time=40.0, kind="blocked-edge", graph_id="g1", detail="l3-l4", version=run.version)
        assert [s.status for s in run.tracker.on_problem(run.model, problem)] == ["adapt-started"]
        assert run.tracker.on_problem(run.model, problem) == [], "one adapt-started per problem answered"
        around = _moves("l10", "l7", "l6", "l5", "l9", "l4")
        assert run.change(OpPlan(graph_id="g2", steps=around, origin="l2", trigger="blocked-edge"), 41.0) == [
            "adapt-done"
        ]
        assert run.tracker.announced == ["l2", "l10", "l7", "l6", "l5", "l9", "l4"]

    def test_a_plan_that_answers_without_replacing_is_adapt_done(self) -> None:
        """The planner keeps the running plan (unchanged): adapt-done with it."""
        run = _level_c_running()
        problem = Problem(sim_time=40.0, kind="energy", graph_id="g1", detail="", version=run.version)
        run.tracker.on_problem(run.model, problem)
        kept = PlanMessage(
            sim_time=40.0,
            trigger="energy",
            for_graph="g1",
            graph_id="g1",
            status="unchanged",
            planning_wall_s=0.0,
            problem_sim_time=40.0,
        )
        assert [s.status for s in run.tracker.on_plan(run.model, kept)] == ["adapt-done"]

    def test_nothing_before_start(self) -> None:
        """Until /start, model changes (the robot placed) say nothing to the harness."""
        run = Run()
        assert run.change(OpSetCharge(charge_mwh=1.0, charging=True, power_w=0.0, config=0), 0.0) == []


class TestPlanAndNumbers:
    def test_the_plan_runs_to_the_next_target_only(self) -> None:
        """A plan through two targets shows the harness the way to the first."""
        run = _level_c_running()
        assert plan_to_target(run.model) == ["l1", "l2"]
        assert plan_to_target(run.model, heading=True) == ["l2"]

    def test_charges_are_rounded_down_and_never_negative(self) -> None:
        """The contract's integer charge never claims more than the battery has."""
        assert charge_int(1234.99) == 1234
        assert charge_int(-0.5) == 0
        assert charge_int(float("nan")) == 0

    def test_outcomes_map_onto_the_two_the_harness_knows(self) -> None:
        """at-goal and out-of-battery stay; other-outcome is at-goal with fewer tasks (an incomplete mission)."""
        assert done_outcome("at-goal") == "at-goal"
        assert done_outcome("out-of-battery") == "out-of-battery"
        assert done_outcome("other-outcome") == "at-goal"
