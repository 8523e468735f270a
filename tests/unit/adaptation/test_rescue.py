"""The floor is a margin: when no plan keeps it, the planner heads for a station instead of giving up.

Issue 15, below the floor (d_hard, RoboTest hard battery drops): the robot a few metres from its last target with
the charge just under the 3255 mWh floor, and the planner answering "no plan: the start charge is below the floor
and l7 is not a charging station", ending a mission the robot could still finish.

Issue 29, just above it: after three hard drops a mission stood at 3,259.8 mWh, 4.8 mWh above the floor, away from a
station, and the planner answered "no plan keeps the charge at or above the floor", ending the mission with the
battery still holding 3,260 mWh. Now it plans a rescue: the station reachable losing the least charge below the
floor, a charge there, the rest with the floor; it gives up only when no station can be reached at all.
"""

from __future__ import annotations

import math

import pytest
from model_changes import model_change

from arcus.analyzers.energy import EnergyPredictor
from arcus.runtime.domain import cp1
from arcus.runtime.messages import (
    FrontEntry,
    ModelChange,
    OpInstruction,
    OpMission,
    OpPlan,
    OpSetCharge,
    OpSetPose,
    PlanStep,
    Problem,
)
from arcus.runtime.model.knowledge import Knowledge, apply
from arcus.runtime.planning.problem import MWH_PER_JOULE
from arcus.runtime.planning.replanner import Replanner
from arcus.runtime.settings import PlannerSettings

FRONT = [FrontEntry(config=3, power_w=20.0, speed=0.5), FrontEntry(config=7, power_w=40.0, speed=0.9)]
#: A front too hungry to reach any station on what is left: 11.4 m to l9 takes 4,180 mWh at 600 W (x1.1), 0.5 m/s.
HEAVY = [FrontEntry(config=3, power_w=600.0, speed=0.5), FrontEntry(config=7, power_w=1500.0, speed=0.9)]
FLOOR = 3255.0
ISSUE_CHARGE = 3259.8  # issue 29's first case: 4.8 mWh above the floor after three hard drops


def _driving(
    targets: list[str],
    path: list[str],
    *,
    charge: float,
    at: float,
    steps: list[PlanStep] | None = None,
    front: list[FrontEntry] | None = None,
    yaw: float = 0.0,
) -> Knowledge:
    """The robot on the edge path[0] -> path[1], ``at`` of the way along it facing ``yaw``, the charge as given."""
    env = cp1.default_map()
    steps = steps or [PlanStep(kind="move", to=w, config=3) for w in path[1:]]
    model = apply(
        Knowledge(),
        OpMission(
            start=path[0], targets=targets, level="c", graph_id="g", steps=steps, origin=path[0], front=front or FRONT
        ),
        0.0,
    )
    model = apply(model, OpSetCharge(charge_mwh=charge, charging=False, power_w=20.0, config=3), 1.0)
    a, b = env.waypoints[path[0]], env.waypoints[path[1]]
    model = apply(
        model, OpInstruction(graph_id="g", index=0, status="started", reason="", x=a.x, y=a.y, charge_mwh=charge), 1.0
    )
    x, y = a.x + at * (b.x - a.x), a.y + at * (b.y - a.y)
    return apply(model, OpSetPose(x=x, y=y, yaw=yaw, nearest=path[1], distance_m=1.0), 2.0)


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
    from arcus.analyzers.energy import EnergyPredictor
    from arcus.runtime.messages import ModelChange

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


def _standing(
    targets: list[str], path: list[str], *, charge: float, front: list[FrontEntry] | None = None
) -> Knowledge:
    """The robot standing on path[1], the move there done (no lead-in: the plan starts there with all the charge)."""
    model = _driving(targets, path, charge=charge, at=1.0, front=front)
    wp = cp1.default_map().waypoints[path[1]]
    done = OpInstruction(graph_id="g", index=0, status="succeeded", reason="", x=wp.x, y=wp.y, charge_mwh=charge)
    return apply(model, done, 3.0)


def _change(charge: float, version: int = 9) -> ModelChange:
    """A battery report of ``charge`` as the model manager announces it."""
    operation = OpSetCharge(charge_mwh=charge, charging=False, power_w=20.0, config=3)
    return model_change(operation, 4.0, version=version, source="battery_gauge")


class TestRescueAboveTheFloor:
    """Issue 29: no plan keeps the floor, the charge a few mWh above it, away from a station."""

    def test_the_native_planner_alone_finds_no_plan(self) -> None:
        """The premise: from l4 on 3,259.8 mWh no plan to l5 and l8 keeps the floor (the answer the issue saw)."""
        from arcus.runtime.planning.native import plan_native
        from arcus.runtime.planning.problem import FrontConfig, build_problem

        configs = [FrontConfig(i, 1.1 * e.power_w, e.speed, e.config) for i, e in enumerate(FRONT)]
        problem = build_problem(cp1.default_map(), configs, "l4", ["l5", "l8"], ISSUE_CHARGE, reconfs=6)
        plan = plan_native(problem)
        assert plan.status == "infeasible"
        assert "no plan keeps the charge at or above the floor" in plan.reason

    def test_drives_to_a_station_charges_and_goes_on_to_the_targets(self) -> None:
        """Standing on l4 at 3,259.8 mWh, targets l5 and l8 left: drive to l9 (the nearest station, 11.4 m), charge,
        then l5 and l8; the plan says it is a rescue, where it charges and how far below the floor it expects to go."""
        env = cp1.default_map()
        replan = _replanner().plan(_standing(["l5", "l8"], ["l3", "l4"], charge=ISSUE_CHARGE), _problem())
        assert replan.status == "ok", replan.reason
        rescue = replan.rescue
        assert rescue is not None
        assert rescue.station == "l9"
        assert [s.kind for s in replan.steps[: rescue.charge_step + 1]] == ["move", "charge"]
        assert replan.steps[rescue.charge_step].to == "l9"
        # 11.4 m at 22 W (20 W x the margin) and 0.5 m/s, and a quarter turn at 0.3 rad/s: about 140 + 32 mWh.
        assert 100.0 < rescue.below_floor_mwh < 250.0
        assert rescue.lowest_mwh == pytest.approx(FLOOR - rescue.below_floor_mwh)
        moves = _moves(replan)
        l5, l8 = env.waypoints["l5"], env.waypoints["l8"]
        assert (l5.x, l5.y) in moves[1:]
        assert moves[-1] == (l8.x, l8.y)
        charge = next(i for i in replan.instructions if i.op == "Charge")
        assert charge.args[0] > FLOOR  # it charges back above the floor, and plans the rest with it

    def test_the_rescue_takes_the_station_that_dips_least(self) -> None:
        """Of l9 (11.4 m) and l3 (22.4 m back), the rescue goes to l9: it loses less charge below the floor."""
        replan = _replanner().plan(_standing(["l8"], ["l3", "l4"], charge=FLOOR + 30.0), _problem())
        assert replan.rescue is not None
        assert replan.rescue.station == "l9"

    def test_turning_back_to_a_station_counts(self) -> None:
        """Mid-edge l3 -> l4, 4.8 mWh above the floor: the station l3 just behind is the rescue (driving on to l4 and
        then to l9 would dip further)."""
        replan = _replanner().plan(_driving(["l5", "l8"], ["l3", "l4"], charge=ISSUE_CHARGE, at=0.5), _problem())
        assert replan.status == "ok", replan.reason
        assert replan.rescue is not None
        assert replan.rescue.station == "l3"
        l3 = cp1.default_map().waypoints["l3"]
        assert _moves(replan)[0] == (l3.x, l3.y)

    @pytest.mark.parametrize(("yaw", "turn"), [(0.0, math.pi), (math.pi / 2, math.pi / 2), (math.pi, 0.0)])
    def test_a_lead_in_that_turns_back_costs_the_turn(self, yaw: float, turn: float) -> None:
        """Mid-edge l3 -> l4 (heading 0) facing ``yaw``, the rescue turns back to l3: the lead-in is costed as a
        planned Move, the turn onto its heading (``turn`` rad at 0.3 rad/s; pi, 10.5 s, when facing l4) and then the
        11.2 m at 0.5 m/s, both at 22 W (20 W x the margin). The rescue's lowest charge is what is left there."""
        replan = _replanner().plan(
            _driving(["l5", "l8"], ["l3", "l4"], charge=ISSUE_CHARGE, at=0.5, yaw=yaw), _problem()
        )
        assert replan.status == "ok", replan.reason
        assert replan.rescue is not None
        assert replan.rescue.station == "l3"
        env = cp1.default_map()
        l3, l4 = env.waypoints["l3"], env.waypoints["l4"]
        seconds = turn / PlannerSettings().omega_rad_s + 0.5 * math.hypot(l4.x - l3.x, l4.y - l3.y) / 0.5
        assert replan.rescue.lowest_mwh == pytest.approx(ISSUE_CHARGE - 22.0 * seconds * MWH_PER_JOULE, abs=1e-6)

    def test_a_turn_back_whose_drive_alone_keeps_the_floor_is_a_rescue(self) -> None:
        """Facing l4 mid-edge, the charge 30 mWh more than the 137 mWh drive back to l3 needs: the turn back (64 mWh)
        takes it 34 mWh below the floor, so the plan is a rescue that says so, not one that keeps the floor."""
        l3, l4 = cp1.default_map().waypoints["l3"], cp1.default_map().waypoints["l4"]
        drive = 22.0 * 0.5 * math.hypot(l4.x - l3.x, l4.y - l3.y) / 0.5 * MWH_PER_JOULE  # 11.2 m at 0.5 m/s: 137.1 mWh
        turn = 22.0 * math.pi / 0.3 * MWH_PER_JOULE  # pi at 0.3 rad/s and 22 W: 64.0 mWh
        model = _driving(["l5", "l8"], ["l3", "l4"], charge=FLOOR + drive + 30.0, at=0.5)
        replan = _replanner().plan(model, _problem())
        assert replan.status == "ok", replan.reason
        assert replan.rescue is not None
        assert replan.rescue.station == "l3"
        assert replan.rescue.below_floor_mwh == pytest.approx(turn - 30.0, abs=0.01)

    def test_just_past_a_station_below_the_floor_it_still_drives_on_to_the_last_target(self) -> None:
        """Below the floor a tenth of the way from l3 (a station) to l4, the last target: the robot drives on to l4,
        which ends the mission, rather than turning back to charge."""
        model = _driving(["l4"], ["l3", "l4"], charge=FLOOR - 100.0, at=0.1)
        replan = _replanner().plan(model, _problem())
        l4 = cp1.default_map().waypoints["l4"]
        assert replan.status == "ok", replan.reason
        assert _moves(replan) == [(l4.x, l4.y)]
        assert replan.rescue is None

    def test_no_station_in_reach_gives_up_saying_why(self) -> None:
        """With a front that needs 4,180 mWh to reach even l9, 3,259.8 mWh reaches no station: infeasible, and the
        reason says no station can be reached and how far the nearest is."""
        model = _standing(["l5", "l8"], ["l3", "l4"], charge=ISSUE_CHARGE, front=HEAVY)
        replan = _replanner().plan(model, _problem())
        assert replan.status == "infeasible"
        assert replan.rescue is None
        assert "no plan keeps the charge at or above the floor" in replan.reason
        assert "no charging station can be reached on the 3259.8 mWh left, even down to empty" in replan.reason
        assert "the nearest, l9, is 11.4 m away" in replan.reason

    def test_a_plan_that_keeps_the_floor_is_no_rescue(self) -> None:
        """Plenty of charge: the optimal plan, which keeps the floor, says nothing of a rescue."""
        replan = _replanner().plan(_standing(["l5", "l8"], ["l3", "l4"], charge=20000.0), _problem())
        assert replan.status == "ok"
        assert replan.rescue is None

    def test_the_rescue_is_the_same_every_time(self) -> None:
        """Pure and deterministic: the same model and problem give the same rescue, to the bit."""
        model = _standing(["l5", "l8"], ["l3", "l4"], charge=ISSUE_CHARGE)
        first, second = _replanner().plan(model, _problem()), _replanner().plan(model, _problem())
        assert first == second


class TestPredictorAndRescue:
    """The energy predictor does not flag a rescue for going below the floor, only for not reaching its station."""

    def _rescuing(self, charge: float) -> Knowledge:
        """The rescue from l4 running (recorded in the model as the executor records it), the battery at ``charge``."""
        model = _standing(["l5", "l8"], ["l3", "l4"], charge=ISSUE_CHARGE)
        replan = _replanner().plan(model, _problem())
        assert replan.rescue is not None
        plan = OpPlan(
            graph_id="p1", steps=list(replan.steps), origin=replan.origin, trigger="energy", rescue=replan.rescue
        )
        model = apply(model, plan, 3.5)
        return apply(model, OpSetCharge(charge_mwh=charge, charging=False, power_w=20.0, config=3), 4.0)

    def test_a_rescue_above_the_floor_is_not_flagged(self) -> None:
        """Cycle: the rescue plan runs at 3,259.8 mWh, needing about 170 mWh to l9 with 4.8 above the floor -> no
        problem (it would be one on every tick, and each replan would find the same rescue)."""
        model = self._rescuing(ISSUE_CHARGE)
        assert model.mission.rescue is not None
        assert EnergyPredictor(cp1.default_map(), FLOOR).on_change(model, _change(ISSUE_CHARGE)) == []

    def test_a_rescue_that_cannot_reach_its_station_is_flagged(self) -> None:
        """The battery drops to 100 mWh during the rescue: l9 is out of reach even down to empty -> energy."""
        model = self._rescuing(100.0)
        (finding,) = EnergyPredictor(cp1.default_map(), FLOOR).on_change(model, _change(100.0))
        assert finding.kind == "energy"
        assert "left" in finding.detail

    def test_the_same_plan_without_the_rescue_mark_is_flagged(self) -> None:
        """The mark is what lets it through: the same steps as an ordinary plan above the floor are a problem."""
        model = self._rescuing(ISSUE_CHARGE)
        plain = OpPlan(graph_id="p2", steps=list(model.mission.steps), origin=model.mission.origin, trigger="energy")
        model = apply(model, plain, 4.5)
        assert model.mission.rescue is None
        assert EnergyPredictor(cp1.default_map(), FLOOR).on_change(model, _change(ISSUE_CHARGE, 10))
