"""Storm as the oracle of the rescue (issue 29): no station can be reached dipping less, and the one chosen can.

The case: the robot standing on l4 (CP1's map) at 3,259.8 mWh, 4.8 mWh above the 3255 mWh floor, targets l5 and l8
left, where no plan keeps the floor. The replanner's rescue says how low the charge goes on its way to the station
(``lowest_mwh``). Storm checks, on a 5 mWh battery grid (which only rounds each action's energy up and the charge
down, so it can make a walk infeasible, never feasible): under a floor 2.5 mWh above that lowest charge (the
bisection's tolerance is 1 mWh) no station can be reached at all; under one a few grid steps below it the chosen
station can, with the optimum the native planner finds on the same grid. With a front too hungry for any station,
Storm finds none reachable even down to empty, as the replanner's reason says.
"""

from __future__ import annotations

import pytest

from arcus.runtime.domain import cp1
from arcus.runtime.messages import FrontEntry, OpInstruction, OpMission, OpSetCharge, OpSetPose, PlanStep, Problem
from arcus.runtime.model.knowledge import Knowledge, apply
from arcus.runtime.planning.native import plan_native
from arcus.runtime.planning.problem import FrontConfig, OperationsView, PlanningProblem, PowerView, build_problem
from arcus.runtime.planning.replanner import Replan, Replanner
from arcus.runtime.planning.storm_backend import plan_storm
from arcus.runtime.settings import PlannerSettings

pytestmark = pytest.mark.integration

FRONT = [FrontEntry(config=3, power_w=20.0, speed=0.5), FrontEntry(config=7, power_w=40.0, speed=0.9)]
HEAVY = [FrontEntry(config=3, power_w=600.0, speed=0.5), FrontEntry(config=7, power_w=1500.0, speed=0.9)]
CHARGE = 3259.8
QUANTUM = 5.0
#: One reconfiguration per plan keeps Storm's model small; the replanner is given the same K.
SETTINGS = PlannerSettings(reconfigurations=1)


def _standing(front: list[FrontEntry]) -> Knowledge:
    """The robot standing on l4 facing +x, its move from l3 done, at CHARGE, targets l5 and l8 left."""
    env = cp1.default_map()
    steps = [PlanStep(kind="move", to="l4", config=3), PlanStep(kind="move", to="l5", config=3)]
    model = apply(
        Knowledge(),
        OpMission(start="l3", targets=["l5", "l8"], level="c", graph_id="g", steps=steps, origin="l3", front=front),
        0.0,
    )
    model = apply(model, OpSetCharge(charge_mwh=CHARGE, charging=False, power_w=20.0, config=3), 1.0)
    l4 = env.waypoints["l4"]
    model = apply(model, OpSetPose(x=l4.x, y=l4.y, yaw=0.0, nearest="l4", distance_m=0.0), 2.0)
    done = OpInstruction(graph_id="g", index=0, status="succeeded", reason="", x=l4.x, y=l4.y, charge_mwh=CHARGE)
    return apply(model, done, 3.0)


def _replan(front: list[FrontEntry]) -> Replan:
    """The replanner's answer to an energy problem in that situation, with ``front``."""
    replanner = Replanner(cp1.default_map(), SETTINGS, capacity_mwh=32560.0, charge_rate=69.9555)
    problem = Problem(sim_time=3.0, kind="energy", graph_id="g", detail="test", version=1)
    return replanner.plan(_standing(front), problem)


def _leg(front: list[FrontEntry], station: str, floor: float) -> PlanningProblem:
    """The way from l4 to ``station`` as the replanner states it (powers times the margin), on the battery grid.

    The capacity is the charge: the leg is over once it reaches a station, so charging above it never matters, and
    Storm's state space stays small.
    """
    configs = [FrontConfig(i, SETTINGS.energy_margin * e.power_w, e.speed, e.config) for i, e in enumerate(front)]
    return build_problem(
        cp1.default_map(), configs, "l4", [station], CHARGE, heading=0.0, config=0, reconfs=SETTINGS.reconfigurations,
        operations=OperationsView(SETTINGS.omega_rad_s, SETTINGS.reconf_time_s, 69.9555),
        power=PowerView(capacity=CHARGE, floor=floor, quantum=QUANTUM),
    )  # fmt: skip


def test_no_station_can_be_reached_dipping_less_than_the_rescue() -> None:
    """Storm: under a floor 2.5 mWh above the rescue's lowest charge, none of CP1's four stations can be reached."""
    replan = _replan(FRONT)
    assert replan.status == "ok", replan.reason
    assert replan.rescue is not None
    floor = replan.rescue.lowest_mwh + 2.5
    for station in cp1.default_map().stations:
        storm = plan_storm(_leg(FRONT, station, floor))
        assert storm.status == "infeasible", (station, storm.time_s)


def test_the_chosen_station_can_be_reached_at_that_dip() -> None:
    """Storm: a few grid steps below the rescue's lowest charge, its station is reachable, with the same optimum as
    the native planner on the same grid."""
    replan = _replan(FRONT)
    assert replan.rescue is not None
    problem = _leg(FRONT, replan.rescue.station, replan.rescue.lowest_mwh - 6 * QUANTUM)
    storm, native = plan_storm(problem), plan_native(problem)
    assert storm.status == native.status == "ok", (storm.reason, native.reason)
    assert native.time_s == pytest.approx(storm.stats["storm_value"], rel=1e-6)


def test_a_give_up_is_right_that_no_station_is_in_reach() -> None:
    """With the hungry front the replanner gives up saying no station can be reached; Storm, down to empty (floor
    0), reaches none either."""
    replan = _replan(HEAVY)
    assert replan.status == "infeasible"
    assert "no charging station can be reached" in replan.reason
    for station in cp1.default_map().stations:
        assert plan_storm(_leg(HEAVY, station, 0.0)).status == "infeasible", station
