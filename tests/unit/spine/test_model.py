"""The Knowledge and its apply step; the mission tracker's decisions."""

from __future__ import annotations

from arcus.runtime.domain import cp1
from arcus.runtime.messages import OpInstruction, OpMission, OpOutcome, OpSetCharge, OpTask, PlanStep
from arcus.runtime.model.knowledge import Knowledge, apply
from arcus.tactics.mission import MissionTracker, route_instructions, route_path


def _ig(status: str, x: float, y: float, reason: str = "", graph: str = "g1") -> OpInstruction:
    return OpInstruction(graph_id=graph, index=0, status=status, reason=reason, x=x, y=y, charge_mwh=1.0)  # type: ignore[arg-type]


def _mission(targets: list[str]) -> Knowledge:
    return apply(
        Knowledge(),
        OpMission(
            start="l1", targets=targets, graph_id="g1", steps=[PlanStep(kind="move", to=w, config=0) for w in targets]
        ),
        0.0,
    )


class TestApply:
    def test_each_operation_is_one_version(self) -> None:
        """Every applied operation moves the model one version on and keeps the latest sim time."""
        model = _mission(["l2"])
        model = apply(model, OpSetCharge(charge_mwh=100.0, charging=False, power_w=30.0, config=5), 3.0)
        assert model.version == 2
        assert model.sim_time == 3.0
        assert model.robot.charge_mwh == 100.0

    def test_tasks_count_only_in_order(self) -> None:
        """A task is recorded only when it is the next one; a repeat or a skip changes nothing."""
        model = _mission(["l2", "l4"])
        model = apply(model, OpTask(index=1, target="l4"), 5.0)
        assert model.mission.reached_at == ()
        model = apply(model, OpTask(index=0, target="l2"), 6.0)
        model = apply(model, OpTask(index=0, target="l2"), 7.0)
        assert model.mission.reached_at == (6.0,)

    def test_outcome_is_final(self) -> None:
        """The first outcome sticks."""
        model = _mission(["l2"])
        model = apply(model, OpOutcome(outcome="at-goal", reason=""), 9.0)
        model = apply(model, OpOutcome(outcome="other-outcome", reason="late"), 10.0)
        assert (model.mission.outcome, model.mission.ended_at) == ("at-goal", 9.0)


class TestTheNextMission:
    def test_a_mission_after_one_that_timed_out_is_not_timed_out_at_once(self) -> None:
        """A daemon's mission timed out at 1,000 sim s (the model's time 1,000.5); the robot is reset (sim time back
        to 0) and the next mission starts at 0: the model's time is 0 again, and its tracker does not end it at once
        "after 1000 sim s" (before: the model's time stayed at the old maximum, so every later mission ended so)."""
        old = apply(_mission(["l2"]), OpOutcome(outcome="other-outcome", reason="mission timeout"), 1000.5)
        steps = [PlanStep(kind="move", to="l2", config=0)]
        model = apply(old, OpMission(start="l1", targets=["l2"], graph_id="g2", steps=steps), 0.0)
        assert model.sim_time == 0.0
        tracker = MissionTracker(cp1.default_map(), task_radius_m=2.0, timeout_s=1000.0)
        assert tracker.on_change(model, _ig("started", 0.0, 0.0, graph="g2")) == []


class TestTracker:
    def setup_method(self) -> None:
        self.env = cp1.default_map()
        self.tracker = MissionTracker(self.env, task_radius_m=2.0, timeout_s=1000.0)

    def test_task_within_two_metres(self) -> None:
        """cycle 1: an instruction succeeds 1.5 m from l2 -> task 0 reached."""
        l2 = self.env.waypoints["l2"]
        ops = self.tracker.on_change(_mission(["l2", "l4"]), _ig("succeeded", l2.x + 1.5, l2.y))
        assert ops == [OpTask(index=0, target="l2")]

    def test_no_task_beyond_two_metres(self) -> None:
        """cycle 1: an instruction succeeds 2.5 m from l2 -> nothing."""
        l2 = self.env.waypoints["l2"]
        assert self.tracker.on_change(_mission(["l2"]), _ig("succeeded", l2.x + 2.5, l2.y)) == []

    def test_graph_done_after_all_tasks_is_at_goal(self) -> None:
        """cycle 1: task reached; cycle 2: graph done -> at-goal, even before the model has the task."""
        l2 = self.env.waypoints["l2"]
        model = _mission(["l2"])
        self.tracker.on_change(model, _ig("succeeded", l2.x, l2.y))
        assert self.tracker.on_change(model, _ig("graph-done", l2.x, l2.y)) == [OpOutcome(outcome="at-goal", reason="")]

    def test_graph_done_with_tasks_left(self) -> None:
        """Graph done with a task not reached -> other-outcome."""
        out = self.tracker.on_change(_mission(["l2"]), _ig("graph-done", 0.0, 0.0))
        assert [o.outcome for o in out if isinstance(o, OpOutcome)] == ["other-outcome"]

    def test_out_of_battery(self) -> None:
        """Graph failed for lack of battery -> out-of-battery."""
        out = self.tracker.on_change(_mission(["l2"]), _ig("graph-failed", 0.0, 0.0, "out-of-battery"))
        assert [o.outcome for o in out if isinstance(o, OpOutcome)] == ["out-of-battery"]

    def test_other_graphs_are_ignored(self) -> None:
        """Events of a graph that is not the mission's change nothing."""
        assert self.tracker.on_change(_mission(["l2"]), _ig("graph-done", 0.0, 0.0, graph="old")) == []


class TestRoute:
    def test_route_ends_on_each_waypoint(self) -> None:
        """The route graph moves to every waypoint of the shortest path, at the given speed."""
        env = cp1.default_map()
        path = route_path(env, "l1", ["l2", "l4"])
        assert path == ["l1", "l2", "l3", "l4"]
        moves = route_instructions(env, path, 0.68)
        assert [(m.args[0], m.args[1]) for m in moves] == [
            (env.waypoints[w].x, env.waypoints[w].y) for w in ("l2", "l3", "l4")
        ]
        assert {m.args[2] for m in moves} == {0.68}
