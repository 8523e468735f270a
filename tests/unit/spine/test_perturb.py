"""Perturbations on the robot engine (CP1's test-adapter API): obstacles and battery drops."""

from __future__ import annotations

import pytest

from arcus.robot_sim.engine import SimEngine
from arcus.robot_sim.kinematic_world import KinematicWorld
from arcus.runtime.domain import cp1
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.messages import Battery, IgEvent, PlaceObstacle, RemoveObstacle, Reset, RunGraph, Scan, SetBattery
from arcus.runtime.planning.instructions import Instruction, format_graph
from arcus.runtime.settings import SimSettings

FLAT_30W = PolynomialModel(("a",), 30.0, ())


def _engine() -> SimEngine:
    env = cp1.default_map()
    engine = SimEngine(KinematicWorld(), env, SimSettings())
    l2 = env.waypoints["l2"]
    engine.reset(Reset(sim_time=0, x=l2.x, y=l2.y, yaw=0.0, config=DEFAULT_CONFIG, power_model=FLAT_30W.to_json()))
    return engine


def _drive_to_l3(engine: SimEngine) -> list[IgEvent]:
    l3 = cp1.default_map().waypoints["l3"]
    graph = format_graph([Instruction("MoveAbsH", (l3.x, l3.y, 0.68, 0.0))])
    assert engine.run_graph(RunGraph(sim_time=0, graph_id="g", graph=graph))[0].ok
    events = []
    for _ in range(100_000):
        if not engine.running:
            break
        events += [m for _, m in engine.step() if isinstance(m, IgEvent)]
    return events


class TestObstacles:
    def test_obstacle_on_the_corridor_fails_the_move(self) -> None:
        """An obstacle halfway l2 -> l3 is seen by the scan; the move fails obstacle-ahead before it."""
        engine = _engine()
        reply, outputs = engine.place_obstacle(PlaceObstacle(sim_time=0, x=-10.0, y=10.97))
        assert reply.ok
        assert reply.obstacle_id == "obstacle-1"
        assert {k for k, _ in outputs} == {"sim/scene", "sim/scan"}
        events = _drive_to_l3(engine)
        assert (events[-1].status, events[-1].reason) == ("graph-failed", "obstacle-ahead")
        assert -13.5 < events[-1].x < -10.9  # stopped short of the box's face at x = -10.9

    def test_removed_obstacle_no_longer_blocks(self) -> None:
        """After remove_obstacle, the same move reaches l3."""
        engine = _engine()
        obstacle = engine.place_obstacle(PlaceObstacle(sim_time=0, x=-10.0, y=10.97))[0].obstacle_id
        assert engine.remove_obstacle(RemoveObstacle(sim_time=0, obstacle_id=obstacle))[0].ok
        assert _drive_to_l3(engine)[-1].status == "graph-done"

    @pytest.mark.parametrize(
        ("x", "y", "why"),
        [(-21.0, 11.0, "on waypoint l2"), (0.0, 40.0, "off the map"), (-20.5, 11.08, "on waypoint l2")],
    )
    def test_bad_coordinates_are_refused(self, x: float, y: float, why: str) -> None:
        """An obstacle on a waypoint or off the map is refused with bad-coordinates; the world is unchanged."""
        engine = _engine()
        reply, outputs = engine.place_obstacle(PlaceObstacle(sim_time=0, x=x, y=y))
        assert (reply.ok, reply.cause) == (False, "bad-coordinates")
        assert why in reply.message
        assert outputs == []
        assert _drive_to_l3(engine)[-1].status == "graph-done"

    def test_unknown_obstacle_id(self) -> None:
        """Removing an id never given out is refused with bad-obstacleid."""
        reply, _ = _engine().remove_obstacle(RemoveObstacle(sim_time=0, obstacle_id="obstacle-9"))
        assert (reply.ok, reply.cause) == (False, "bad-obstacleid")

    def test_scan_marks_obstacle_hits(self) -> None:
        """The scan right after placing reports the obstacle's range straight ahead, flagged as an obstacle."""
        engine = _engine()
        _, outputs = engine.place_obstacle(PlaceObstacle(sim_time=0, x=-16.0, y=11.08))
        scan = next(m for k, m in outputs if isinstance(m, Scan))
        middle = len(scan.ranges) // 2
        assert scan.intensities[middle] == 1.0
        assert scan.ranges[middle] == pytest.approx(-16.9 - (-21.081), abs=0.05)


class TestBatteryPerturbation:
    def test_set_battery_lowers_the_charge(self) -> None:
        """Setting the battery below its charge takes effect and is reported at once."""
        engine = _engine()
        reply, outputs = engine.set_battery(SetBattery(sim_time=0, charge_mwh=1000.0))
        assert reply.ok
        (battery,) = [m for _, m in outputs if isinstance(m, Battery)]
        assert battery.charge_mwh == 1000.0

    def test_set_battery_above_the_charge_is_refused(self) -> None:
        """A charge above the current one is refused with bad-charge, and nothing changes."""
        engine = _engine()
        engine.set_battery(SetBattery(sim_time=0, charge_mwh=1000.0))
        reply, outputs = engine.set_battery(SetBattery(sim_time=0, charge_mwh=2000.0))
        assert (reply.ok, reply.cause, outputs) == (False, "bad-charge", [])
        assert engine.set_battery(SetBattery(sim_time=0, charge_mwh=999.0))[0].ok

    def test_battery_set_to_zero_stops_the_mission(self) -> None:
        """A battery set to 0 mid-graph fails the graph out-of-battery at the next step."""
        engine = _engine()
        engine.set_battery(SetBattery(sim_time=0, charge_mwh=0.0))
        l3 = cp1.default_map().waypoints["l3"]
        graph = format_graph([Instruction("MoveAbsH", (l3.x, l3.y, 0.68, 0.0))])
        reply, _ = engine.run_graph(RunGraph(sim_time=0, graph_id="g", graph=graph))
        assert (reply.ok, reply.cause) == (False, "out-of-battery")
