"""The engine on real PyBullet (DIRECT): the Husky drives to waypoints, obstacles are bodies it cannot pass."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from arcus.robot_sim.engine import SimEngine
from arcus.robot_sim.pybullet_world import PyBulletWorld
from arcus.runtime.domain import cp1
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.messages import IgEvent, PlaceObstacle, Reset, RunGraph
from arcus.runtime.planning.instructions import Instruction, format_graph
from arcus.runtime.settings import SimSettings

pytestmark = pytest.mark.integration


@pytest.fixture
def engine() -> Iterator[SimEngine]:
    """An engine on a fresh PyBullet world with the robot at l2 facing l3."""
    env = cp1.default_map()
    settings = SimSettings()
    world = PyBulletWorld(env, settings.time_step_s)
    engine = SimEngine(world, env, settings)
    l2 = env.waypoints["l2"]
    reset = Reset(
        sim_time=0,
        x=l2.x,
        y=l2.y,
        yaw=env.heading("l2", "l3"),
        config=DEFAULT_CONFIG,
        power_model=cp1.power_model(0).to_json(),
    )
    assert engine.reset(reset)[0].ok
    yield engine
    world.close()


def _drive(engine: SimEngine, to: str) -> list[IgEvent]:
    wp = cp1.default_map().waypoints[to]
    graph = format_graph([Instruction("MoveAbsH", (wp.x, wp.y, 0.68, 0.0))])
    assert engine.run_graph(RunGraph(sim_time=0, graph_id="g", graph=graph))[0].ok
    events: list[IgEvent] = []
    while engine.running and engine.sim_time < 120:
        events += [m for _, m in engine.step() if isinstance(m, IgEvent)]
    return events


def test_husky_reaches_l3_at_the_commanded_speed(engine: SimEngine) -> None:
    """The Husky drives l2 -> l3 (21.6 m) and arrives within tolerance, at about 0.68 m/s."""
    events = _drive(engine, "l3")
    l3 = cp1.default_map().waypoints["l3"]
    assert events[-1].status == "graph-done"
    assert math.hypot(events[-1].x - l3.x, events[-1].y - l3.y) < 0.5
    assert 21.6 / 0.68 - 1 < engine.sim_time < 21.6 / 0.68 + 6


def test_obstacle_body_stops_the_husky(engine: SimEngine) -> None:
    """A 1.8 m box on the corridor is hit by the scan; the move fails obstacle-ahead short of the box."""
    assert engine.place_obstacle(PlaceObstacle(sim_time=0, x=-10.0, y=10.97))[0].ok
    events = _drive(engine, "l3")
    assert (events[-1].status, events[-1].reason) == ("graph-failed", "obstacle-ahead")
    assert events[-1].x < -10.9 - 0.4  # never reached the box's face
