"""Where RoboTest's perturbations land: battery severity and the point on the remaining path."""

from __future__ import annotations

import math

import pytest

from arcus.runtime.domain import cp1
from arcus.runtime.errors import InputError
from arcus.runtime.harness.perturbations import battery_after, obstacle_on_path, remaining_route
from arcus.runtime.messages import OpInstruction, OpMission, OpSetPose, PlanStep
from arcus.runtime.model.knowledge import Knowledge, apply, knowledge_from_json


def _model_at_l2_heading_to_l4() -> Knowledge:
    env = cp1.default_map()
    model = apply(
        Knowledge(),
        OpMission(
            start="l1",
            targets=["l4"],
            graph_id="g",
            steps=[PlanStep(kind="move", to=w, config=0) for w in ("l2", "l3", "l4")],
        ),
        0.0,
    )
    l2 = env.waypoints["l2"]
    done = OpInstruction(graph_id="g", index=0, status="succeeded", reason="", x=l2.x, y=l2.y, charge_mwh=9.0)
    model = apply(model, done, 10.0)
    return apply(model, OpSetPose(x=l2.x + 1.0, y=l2.y, yaw=0.0, nearest="l2", distance_m=1.0), 11.0)


class TestBattery:
    def test_robotest_formula(self) -> None:
        """Severity r sets charge - r x (charge - 3255)."""
        assert battery_after(20000.0, 0.5) == pytest.approx(20000.0 - 0.5 * (20000.0 - 3255.0))
        assert battery_after(20000.0, 0.0) == 20000.0

    def test_below_the_floor_is_unchanged(self) -> None:
        """A battery already below 3255 mWh is left as it is."""
        assert battery_after(3000.0, 0.8) == 3000.0

    def test_ratio_outside_range(self) -> None:
        """A ratio above 1 is refused naming --ratio."""
        with pytest.raises(InputError, match="--ratio"):
            battery_after(1000.0, 1.5)


class TestObstacleOnPath:
    def test_route_starts_at_the_robot_and_ends_at_the_target(self) -> None:
        """After reaching l2, what is left runs robot -> l3 -> l4."""
        env = cp1.default_map()
        route = remaining_route(env, _model_at_l2_heading_to_l4())
        assert route[0] == (env.waypoints["l2"].x + 1.0, env.waypoints["l2"].y)
        assert route[1:] == [(env.waypoints[w].x, env.waypoints[w].y) for w in ("l3", "l4")]

    def test_point_at_ratio_of_the_remaining_length(self) -> None:
        """Ratio 0.5 lands halfway along the remaining polyline."""
        route = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]
        assert obstacle_on_path(route, 0.5) == pytest.approx((10.0, 0.0))
        assert obstacle_on_path(route, 0.25) == pytest.approx((5.0, 0.0))

    def test_clearances_are_kept(self) -> None:
        """Ratio 0 lands 3 m from the robot; ratio 1 lands 2 m short of the target."""
        route = [(0.0, 0.0), (20.0, 0.0)]
        assert obstacle_on_path(route, 0.0) == pytest.approx((3.0, 0.0))
        assert obstacle_on_path(route, 1.0) == pytest.approx((18.0, 0.0))

    def test_no_room(self) -> None:
        """With less than 5 m left there is nowhere to put it."""
        with pytest.raises(InputError, match="no room"):
            obstacle_on_path([(0.0, 0.0), (4.0, 0.0)], 0.5)

    def test_no_mission(self) -> None:
        """Without a mission there is no path."""
        with pytest.raises(InputError, match="no mission"):
            remaining_route(cp1.default_map(), Knowledge())


def test_snapshot_round_trip() -> None:
    """A model sent as a snapshot reads back equal."""
    model = _model_at_l2_heading_to_l4()
    assert knowledge_from_json(model.to_json()) == model
    assert math.isclose(knowledge_from_json(model.to_json()).robot.x, model.robot.x)
