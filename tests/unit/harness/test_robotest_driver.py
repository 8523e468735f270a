"""The perturbation driver places perturbations as RoboTest's harness did, and records what it skipped and why.

One component (the driver) on an in-process bus; the robot's perturbation queryables answer like the robot.
"""

from __future__ import annotations

from typing import Any

from arcus.runtime.bus.memory_bus import MemoryBus
from arcus.runtime.domain import cp1
from arcus.runtime.harness.driver import Perturbation, PerturbationDriver
from arcus.runtime.harness.perturbations import cut_edges
from arcus.runtime.messages import (
    EffectReply,
    Keys,
    OpInstruction,
    OpMission,
    OpSetCharge,
    OpSetPose,
    OpTask,
    PlaceObstacle,
    PlanStep,
    decode,
)
from arcus.runtime.model.knowledge import Knowledge, apply

ENV = cp1.default_map()


def _on_edge(targets: list[str], path: list[str], at: float, *, charge: float = 20000.0, charging: bool = False):
    """The robot ``at`` of the way along path[0] -> path[1], driving the plan ``path`` to ``targets``."""
    steps = [PlanStep(kind="move", to=w, config=0) for w in path[1:]]
    model = apply(Knowledge(), OpMission(start=path[0], targets=targets, level="c", graph_id="g", steps=steps), 0.0)
    model = apply(model, OpSetCharge(charge_mwh=charge, charging=charging, power_w=10.0, config=0), 1.0)
    a, b = ENV.waypoints[path[0]], ENV.waypoints[path[1]]
    started = OpInstruction(graph_id="g", index=0, status="started", reason="", x=a.x, y=a.y, charge_mwh=charge)
    model = apply(model, started, 1.0)
    x, y = a.x + at * (b.x - a.x), a.y + at * (b.y - a.y)
    return apply(model, OpSetPose(x=x, y=y, yaw=0.0, nearest=path[1], distance_m=1.0), 2.0)


class Robot:
    """Answers the perturbation queries as the robot does (every spot accepted) and keeps what was asked."""

    def __init__(self) -> None:
        self.placed: list[tuple[float, float]] = []
        self.removed: list[str] = []
        self.batteries: list[float] = []

    async def place(self, sample: Any) -> EffectReply:
        request = decode(PlaceObstacle, sample.payload, sample.key)
        self.placed.append((request.x, request.y))
        return EffectReply(sim_time=0.0, ok=True, obstacle_id=f"obstacle-{len(self.placed)}")

    async def remove(self, sample: Any) -> EffectReply:
        self.removed.append("x")
        return EffectReply(sim_time=0.0, ok=True)

    async def battery(self, sample: Any) -> EffectReply:
        self.batteries.append(1.0)
        return EffectReply(sim_time=0.0, ok=True)


async def _drive(schedule: list[Perturbation], models: list[Knowledge]) -> tuple[PerturbationDriver, Robot]:
    bus = MemoryBus(Keys("t"))
    robot = Robot()
    keys = bus.keys
    async with (
        bus.serve(keys.key("perturb", "place_obstacle"), robot.place),
        bus.serve(keys.key("perturb", "remove_obstacle"), robot.remove),
        bus.serve(keys.key("perturb", "set_battery"), robot.battery),
    ):
        driver = PerturbationDriver(bus, ENV, schedule)
        for model in models:
            await driver._consider(model, adapting=False)
    return driver, robot


def _near(x: float, y: float, a: str, b: str) -> bool:
    """Whether (x, y) lies on the segment a-b."""
    pa, pb = ENV.waypoints[a], ENV.waypoints[b]
    cross = (pb.x - pa.x) * (y - pa.y) - (pb.y - pa.y) * (x - pa.x)
    return abs(cross) < 1e-6 * max(1.0, abs(pb.x - pa.x) + abs(pb.y - pa.y))


def test_cp1s_cut_edges_are_the_stubs_to_targets() -> None:
    """On CP1's map, an edge whose loss leaves a target unreachable is a dead-end stub's (RoboTest left out l1, l8)."""
    cut = cut_edges(ENV, "l3", ["l1", "l4"])
    assert ("l2", "l1") in cut
    assert ("l1", "l2") in cut
    assert ("l7", "l8") not in cut  # l8 is no target here
    assert all("l1" in edge for edge in cut)


async def test_no_obstacle_on_the_stub_to_the_target() -> None:
    """Heading l3 -> l2 -> l1 (target l1), a ratio that would land on the l2-l1 stub lands on l3-l2 instead."""
    path = ["l3", "l2", "l1"]
    begun, due = _on_edge(["l1"], path, 0.0), _on_edge(["l1"], path, 0.75)  # due: half the leg is left
    driver, robot = await _drive([Perturbation(0, "op_hard", "obstacle", 0.95)], [begun, due])
    assert len(robot.placed) == 1
    x, y = robot.placed[0]
    assert _near(x, y, "l3", "l2")
    assert not _near(x, y, "l2", "l1")
    assert driver.applied[0].ok


async def test_waits_while_the_robot_is_near_a_waypoint_then_applies() -> None:
    """Within 1 m of a waypoint nothing is placed; a moment later, clear of it, the obstacle is placed."""
    path = ["l3", "l4", "l9"]
    length = ENV.length("l3", "l4")
    begun = _on_edge(["l9"], path, 0.0)
    close = _on_edge(["l9"], path, (length - 0.5) / length)  # 0.5 m before l4, past half of the leg
    clear = _on_edge(["l9"], path, 1.0)
    clear = apply(clear, OpInstruction(graph_id="g", index=0, status="succeeded", reason="", x=0, y=0, charge_mwh=1), 3)
    l4, l9 = ENV.waypoints["l4"], ENV.waypoints["l9"]
    clear = apply(
        clear,
        OpSetPose(x=l4.x + 0.1 * (l9.x - l4.x), y=l4.y + 0.1 * (l9.y - l4.y), yaw=0.0, nearest="l4", distance_m=2.0),
        3.0,
    )
    driver, robot = await _drive([Perturbation(0, "op_easy", "obstacle", 0.5)], [begun, close, close])
    assert robot.placed == []
    assert driver.applied == []
    driver, robot = await _drive([Perturbation(0, "op_easy", "obstacle", 0.5)], [begun, close, clear])
    assert len(robot.placed) == 1


async def test_nothing_while_charging() -> None:
    """A battery drop due while the robot charges waits."""
    path = ["l3", "l4", "l9"]
    begun, charging = _on_edge(["l9"], path, 0.0), _on_edge(["l9"], path, 0.9, charging=True)
    driver, robot = await _drive([Perturbation(0, "bp_hard", "battery", 0.5)], [begun, charging])
    assert robot.batteries == []
    assert driver.applied == []
    driver, robot = await _drive([Perturbation(0, "bp_hard", "battery", 0.5)], [begun, _on_edge(["l9"], path, 0.9)])
    assert len(robot.batteries) == 1


async def test_a_battery_drop_below_the_floor_is_skipped_and_recorded() -> None:
    """At or below RoboTest's 3255 mWh floor a battery set is not made; the record says so."""
    path = ["l3", "l4", "l9"]
    begun, low = _on_edge(["l9"], path, 0.0, charge=3000.0), _on_edge(["l9"], path, 0.9, charge=3000.0)
    driver, robot = await _drive([Perturbation(0, "bp_hard", "battery", 0.5)], [begun, low])
    assert robot.batteries == []
    [record] = driver.applied
    assert (record.ok, record.cause) == (False, "skipped")
    assert "floor" in record.message


def _reached_l4(model: Knowledge) -> Knowledge:
    l4 = ENV.waypoints["l4"]
    done = OpInstruction(graph_id="g", index=0, status="succeeded", reason="", x=l4.x, y=l4.y, charge_mwh=20000.0)
    model = apply(model, OpSetPose(x=l4.x, y=l4.y, yaw=0.0, nearest="l4", distance_m=0.0), 3.0)
    return apply(apply(model, done, 3.0), OpTask(index=0, target="l4"), 3.0)


async def test_a_leg_that_ends_first_records_its_perturbations_as_skipped() -> None:
    """Perturbations of a leg not yet due when its target is reached are skipped, with why, not dropped silently."""
    path = ["l3", "l4", "l9"]
    begun = _on_edge(["l4", "l9"], path, 0.0)
    schedule = [Perturbation(0, "op_easy", "obstacle", 0.1), Perturbation(1, "bp_easy", "battery", 0.9)]
    driver, _ = await _drive(schedule, [begun, _reached_l4(begun)])
    skipped = [r for r in driver.applied if r.cause == "skipped"]
    assert [r.leg for r in skipped] == [0]
    assert "leg ended" in skipped[0].message


async def test_the_obstacle_is_removed_once_its_target_is_reached() -> None:
    """RoboTest removed an obstacle when its leg's target was reached (and kept it until then)."""
    path = ["l3", "l4", "l9"]
    begun, due = _on_edge(["l4", "l9"], path, 0.0), _on_edge(["l4", "l9"], path, 0.55)
    _, robot = await _drive([Perturbation(0, "op_easy", "obstacle", 0.1)], [begun, due, due])
    assert len(robot.placed) == 1
    assert robot.removed == []
    _driver, robot = await _drive([Perturbation(0, "op_easy", "obstacle", 0.1)], [begun, due, _reached_l4(due)])
    assert len(robot.placed) == 1
    assert robot.removed == ["x"]
