"""Below the floor the floor is a margin: the planner heads for a station instead of giving up (issue 15).

The case the evaluation showed (d_hard, RoboTest hard battery drops): the robot a few metres from its last target
with the charge just under the 3255 mWh floor, and the planner answering "no plan: the start charge is below the
floor and l7 is not a charging station", ending a mission the robot could still finish.
"""

from __future__ import annotations

from runtime.domain import cp1
from runtime.messages import FrontEntry, OpInstruction, OpMission, OpSetCharge, OpSetPose, PlanStep, Problem
from runtime.model.knowledge import Knowledge, apply
from runtime.settings import PlannerSettings
from tactics.planner import Replanner

FRONT = [FrontEntry(config=3, power_w=20.0, speed=0.5), FrontEntry(config=7, power_w=40.0, speed=0.9)]
FLOOR = 3255.0


def _driving(
    targets: list[str], path: list[str], *, charge: float, at: float, steps: list[PlanStep] | None = None
) -> Knowledge:
    """The robot on the edge path[0] -> path[1], ``at`` of the way along it, the charge as given."""
    env = cp1.default_map()
    steps = steps or [PlanStep(kind="move", to=w, config=3) for w in path[1:]]
    model = apply(
        Knowledge(),
        OpMission(start=path[0], targets=targets, level="c", graph_id="g", steps=steps, origin=path[0], front=FRONT),
        0.0,
    )
    model = apply(model, OpSetCharge(charge_mwh=charge, charging=False, power_w=20.0, config=3), 1.0)
    a, b = env.waypoints[path[0]], env.waypoints[path[1]]
    model = apply(
        model, OpInstruction(graph_id="g", index=0, status="started", reason="", x=a.x, y=a.y, charge_mwh=charge), 1.0
    )
    x, y = a.x + at * (b.x - a.x), a.y + at * (b.y - a.y)
    return apply(model, OpSetPose(x=x, y=y, yaw=0.0, nearest=path[1], distance_m=1.0), 2.0)


def _replanner() -> Replanner:
    return Replanner(cp1.default_map(), PlannerSettings(), capacity_mwh=32560.0, charge_rate=69.9555)


def _problem() -> Problem:
    return Problem(sim_time=2.0, kind="energy", graph_id="g", detail="test", version=1)


def _moves(replan: object) -> list[tuple[float, float]]:
    return [(i.args[0], i.args[1]) for i in replan.instructions if i.op == "MoveAbsH"]  # type: ignore[attr-defined]


def test_a_few_metres_from_the_last_target_below_the_floor_drives_on() -> None:
    """Just under the floor, 90 % of the way to l7, its last target: the plan is to drive on to l7."""
    model = _driving(["l7"], ["l6", "l7"], charge=FLOOR - 100.0, at=0.9)
    replan = _replanner().plan(model, _problem())
    l7 = cp1.default_map().waypoints["l7"]
    assert replan.status == "ok", replan.reason
    assert _moves(replan)[-1] == (l7.x, l7.y)
    assert all(i.op != "Charge" for i in replan.instructions)


def test_below_the_floor_away_from_a_station_charges_first() -> None:
    """Under the floor with targets left, not at a station: the plan drives to a station, charges, goes on."""
    env = cp1.default_map()
    model = _driving(["l5", "l8"], ["l3", "l4"], charge=FLOOR - 50.0, at=0.5)  # l4 is no station
    replan = _replanner().plan(model, _problem())
    assert replan.status == "ok", replan.reason
    ops = [i.op for i in replan.instructions]
    assert "Charge" in ops
    before_charge = _moves(replan)[: ops[: ops.index("Charge")].count("MoveAbsH")]
    stations = {(env.waypoints[s].x, env.waypoints[s].y) for s in env.stations}
    assert before_charge[-1] in stations
    targets = [(env.waypoints[t].x, env.waypoints[t].y) for t in ("l5", "l8")]
    assert not set(targets) & set(before_charge)  # no target before the charge stop
    assert _moves(replan)[-1] == targets[-1]


def test_above_the_floor_the_plan_is_the_optimal_one() -> None:
    """The rescue is only for below the floor: above it the single optimal plan is kept."""
    model = _driving(["l1", "l8"], ["l4", "l3"], charge=20000.0, at=0.5)
    replan = _replanner().plan(model, _problem())
    assert replan.status == "ok"
    assert "Charge" not in [i.op for i in replan.instructions]


def test_the_energy_predictor_lets_a_rescue_spend_below_the_floor() -> None:
    """Under the floor, a plan whose next stop charges may use what is left; one that does not charge is flagged."""
    from analyzers.energy import EnergyPredictor
    from runtime.messages import ModelChange

    env = cp1.default_map()
    change = ModelChange(
        sim_time=2.0,
        version=3,
        op_sim_time=2.0,
        from_key="gauge/ops",
        from_source="battery_gauge",
        from_seq=1,
        operation=OpSetCharge(charge_mwh=3000.0, charging=False, power_w=20.0, config=3),
    )
    driving = _driving(["l5"], ["l3", "l4", "l9", "l5"], charge=3000.0, at=0.5)
    assert EnergyPredictor(env, FLOOR).on_change(driving, change)  # no charge ahead: below the floor is a problem
    steps = [*driving.mission.steps[:2], PlanStep(kind="charge", to="l9", config=3), driving.mission.steps[2]]
    rescue = _driving(["l5"], ["l3", "l4", "l9", "l5"], charge=3000.0, at=0.5, steps=steps)
    assert EnergyPredictor(env, FLOOR).on_change(rescue, change) == []
