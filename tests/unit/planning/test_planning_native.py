"""The native planner: exact, battery-safe, multi-target plans over the front."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planning_fixtures import cp1_map, cp1_problems, paper_map, problem, synthetic_front

from arcus.runtime.planning.bounds import Bounds
from arcus.runtime.planning.greedy import plan_greedy
from arcus.runtime.planning.native import plan_native
from arcus.runtime.planning.plan import Action, Charge, Move, Reconfigure, evaluate
from arcus.runtime.planning.problem import FrontConfig, PlanningProblem
from arcus.runtime.planning.reactive import plan_reactive
from arcus.runtime.planning.tables import compile_problem

SLOW_FAST = [FrontConfig(0, 20.0, 0.35, 1), FrontConfig(1, 60.0, 0.68, 2)]


class TestSmallCases:
    def test_single_config_time_is_turns_plus_distance(self) -> None:
        """One configuration, paper map l1 -> l5: time is the 13 m path at 0.35 m/s plus the turns it needs."""
        p = problem(paper_map(), SLOW_FAST[:1], "l1", ["l5"], 30000, floor=0, heading=-math.pi / 2)
        plan = plan_native(p)
        assert plan.status == "ok"
        assert plan.optimal
        # l1 -> l2 (south, no turn), turn west (pi/2), l2 -> l3 -> l5: 3 + 5 + 5 m.
        assert plan.time_s == pytest.approx(13 / 0.35 + (math.pi / 2) / 0.3)
        assert plan.legs[0].path == ("l1", "l2", "l3", "l5")

    def test_reconfigures_to_fast_when_battery_allows(self) -> None:
        """With charge to spare the plan switches to the fast configuration first."""
        p = problem(paper_map(), SLOW_FAST, "l1", ["l5"], 30000, floor=0, reconf_time=1.0)
        plan = plan_native(p)
        assert isinstance(plan.actions[0], Reconfigure)
        assert plan.actions[0].config == 1

    def test_stays_slow_when_fast_would_cross_floor(self) -> None:
        """Without stations and little charge, the fast configuration is ruled out by the floor."""
        p = problem(paper_map(), SLOW_FAST, "l1", ["l5"], 1000 + 300, floor=1000, reconf_time=1.0)
        plan = plan_native(p)
        assert plan.status == "ok"
        assert not any(isinstance(a, Reconfigure) for a in plan.actions)
        assert min(s.charge_after for s in plan.steps) >= 1000

    def test_no_reconfiguration_with_k_zero(self) -> None:
        """K=0 never reconfigures, even when it would be faster."""
        p = problem(paper_map(), SLOW_FAST, "l1", ["l5"], 30000, floor=0, reconfs=0)
        assert not any(isinstance(a, Reconfigure) for a in plan_native(p).actions)

    def test_targets_in_order(self) -> None:
        """Legs end at the targets in the order given, revisits included."""
        p = problem(cp1_map(), synthetic_front(5, 1), "l1", ["l2", "l4", "l2", "l5", "l8"], 30000, reconfs=2)
        plan = plan_native(p)
        assert [leg.target for leg in plan.legs] == ["l2", "l4", "l2", "l5", "l8"]
        assert plan.legs[-1].path[-1] == "l8"

    def test_start_on_target_counts(self) -> None:
        """A target equal to the start is visited at time zero."""
        plan = plan_native(problem(paper_map(), SLOW_FAST, "l1", ["l1"], 30000))
        assert plan.status == "ok"
        assert plan.time_s == 0
        assert plan.actions == ()


class TestCharging:
    def test_charges_just_enough_and_never_below_floor(self) -> None:
        """Low on charge on CP1's map, the plan charges at a station only what it needs and keeps the floor."""
        p = problem(cp1_map(), synthetic_front(4, 2), "l1", ["l4", "l8"], 4000, reconfs=1)
        plan = plan_native(p)
        assert plan.status == "ok"
        charges = [a for a in plan.actions if isinstance(a, Charge)]
        assert charges
        assert min(s.charge_after for s in plan.steps) >= p.floor - 1e-6
        assert plan.steps[-1].charge_after == pytest.approx(p.floor)  # nothing charged beyond need

    def test_start_below_floor_at_station_charges_first(self) -> None:
        """Below the floor at a station, the first action is to charge."""
        plan = plan_native(problem(cp1_map(), synthetic_front(3, 3), "l3", ["l4"], 1000))
        assert plan.status == "ok"
        assert isinstance(plan.actions[0], Charge)

    def test_charge_above_floor_and_capacity_respected_with_quantum(self) -> None:
        """On a battery grid every charge level in the plan is a multiple of the quantum."""
        p = problem(cp1_map(), synthetic_front(3, 4), "l1", ["l8"], 4500, quantum=100)
        plan = plan_native(p)
        assert plan.status == "ok"
        for step in plan.steps:
            assert step.charge_after / 100 == pytest.approx(round(step.charge_after / 100))


class TestInfeasible:
    def test_not_enough_charge_without_stations(self) -> None:
        """No station and too little charge: infeasible, with the floor in the reason."""
        plan = plan_native(problem(paper_map(), SLOW_FAST, "l1", ["l5"], 1100, floor=1000))
        assert plan.status == "infeasible"
        assert "floor" in plan.reason
        assert math.isinf(plan.time_s)

    def test_unreachable_target(self) -> None:
        """A target cut off by blocked edges is infeasible and the reason names it."""
        p = problem(paper_map(), SLOW_FAST, "l1", ["l5"], 30000, blocked=[("l3", "l5")])
        plan = plan_native(p)
        assert plan.status == "infeasible"
        assert "l5" in plan.reason
        assert "cannot be reached" in plan.reason

    def test_below_floor_off_station(self) -> None:
        """Starting below the floor away from a station is infeasible."""
        plan = plan_native(problem(cp1_map(), SLOW_FAST, "l1", ["l2"], 1000))
        assert plan.status == "infeasible"
        assert "below the floor" in plan.reason


class TestBound:
    def test_expansion_bound_flags_answer(self) -> None:
        """Hitting the expansion bound returns a flagged answer, never an optimal claim."""
        p = problem(cp1_map(), synthetic_front(20, 5), "l1", ["l4", "l8", "l12"], 20000, reconfs=3)
        plan = plan_native(p, max_expansions=2)
        assert plan.bounded
        assert not plan.optimal
        assert plan.fallback in {"best_so_far", "reactive"}

    def test_zero_expansions_returns_greedy_incumbent(self) -> None:
        """With a bound of zero expansions the greedy incumbent is returned, flagged best-so-far and valid."""
        p = problem(cp1_map(), synthetic_front(20, 6), "l1", ["l12", "l7", "l6", "l11", "l3"], 5000, reconfs=3)
        plan = plan_native(p, max_expansions=0)
        assert plan.bounded
        assert not plan.optimal
        assert plan.fallback == "best_so_far"
        assert plan.status == "ok"
        greedy = plan_greedy(p)
        assert greedy is not None
        assert plan.time_s == pytest.approx(greedy.time_s)
        assert evaluate(p, plan.actions).time_s == pytest.approx(plan.time_s)

    def test_fallback_used_when_nothing_found(self) -> None:
        """When neither the search nor the greedy plan has an answer at the bound, the fallback's is returned."""
        p = problem(paper_map(), SLOW_FAST, "l1", ["l5"], 1100, floor=1000)
        assert plan_greedy(p) is None
        plan = plan_native(p, max_expansions=0, fallback=plan_reactive)
        assert plan.bounded
        assert plan.fallback == "reactive"
        assert "planning bound hit" in plan.reason

    def test_bounded_answer_is_deterministic(self) -> None:
        """The same expansion bound gives the same plan twice (no wall-clock dependence)."""
        p = problem(cp1_map(), synthetic_front(30, 8), "l1", ["l12", "l7", "l6", "l11"], 5000, reconfs=3, quantum=100)
        a, b = plan_native(p, max_expansions=5), plan_native(p, max_expansions=5)
        assert a.actions == b.actions
        assert a.time_s == b.time_s


class TestGreedy:
    @settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(
        cp1_problems(
            "l2", "l1 l3 l5 l7 l8 l10 l12", configs=8, charge=(3255, 32560), reconfs=3, targets=5, quantums=(0, 0, 100)
        )
    )
    def test_greedy_is_a_valid_plan_no_better_than_optimum(self, p: PlanningProblem) -> None:
        """The greedy incumbent, when found, replays as a feasible plan and is never faster than the optimum."""
        greedy = plan_greedy(p)
        optimum = plan_native(p)
        if greedy is None:
            return
        assert greedy.status == "ok"
        replay = evaluate(p, greedy.actions)
        assert replay.status == "ok"
        assert replay.time_s == pytest.approx(greedy.time_s)
        assert sum(isinstance(a, Reconfigure) for a in greedy.actions) <= p.reconfs
        assert min(s.charge_after for s in replay.steps) >= p.floor - 1e-6
        assert optimum.status == "ok"
        assert optimum.time_s <= greedy.time_s + 1e-6


def _bound_along(p: PlanningProblem, actions: Sequence[Action]) -> list[tuple[float, float]]:
    """(bound, true remaining time) at the start and after each move or reconfiguration of a feasible plan."""
    tables = compile_problem(p)
    bounds = Bounds(p, tables)
    total = evaluate(p, actions).time_s
    here, heading, cfg, k = p.start, p.heading, p.config, p.reconfs
    charge, clock = p.charge, 0.0
    tidx = tables.advance(0, tables.start)
    out: list[tuple[float, float]] = []

    def record() -> None:
        node = tables.nodes.index(here)
        h = min(range(len(tables.headings)), key=lambda j: abs(tables.headings[j] - heading))
        slack = p.capacity - charge if here in p.map.stations else 0.0
        b = bounds.bound(bounds.index[(node, h, tidx)], cfg, k, charge - p.floor, slack)
        out.append((b, total - clock))

    if charge >= p.floor:
        record()
    for action in actions:
        if isinstance(action, Charge):
            clock += (action.until - charge) / p.charge_rate
            charge = action.until
            continue
        if isinstance(action, Reconfigure):
            cfg, k = action.config, k - 1
            clock += p.reconf_time
            charge -= p.energy(p.configs[cfg].drain * p.reconf_time)
        else:
            to = p.map.heading(action.frm, action.to)
            seconds = p.turn_time(heading, to) + p.map.length(action.frm, action.to) / p.configs[cfg].speed
            clock += seconds
            charge -= p.energy(p.configs[cfg].drain * seconds)
            here, heading = action.to, to
            tidx = tables.advance(tidx, tables.nodes.index(here))
        record()
    return out


class TestBoundSoundness:
    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(
        cp1_problems(
            "l3",
            "l1 l4 l5 l7 l8 l11 l12",
            configs=10,
            charge=(3300, 12000),
            reconfs=4,
            targets=6,
            quantums=(0, 0, 10, 100),
            reconf_times=(0, 2, 5),
        )
    )
    def test_bound_never_exceeds_remaining_time_of_optimal_plan(self, p: PlanningProblem) -> None:
        """Along the optimal plan, the lower bound at every step is at most the time the plan still takes."""
        plan = plan_native(p)
        assert plan.status == "ok"
        for b, remaining in _bound_along(p, plan.actions):
            assert b <= remaining + 1e-6 * max(1.0, remaining)

    @settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(seed=st.integers(0, 10_000), n=st.integers(2, 40), u=st.floats(0, 30000), s=st.floats(0, 30000))
    def test_vectorised_bound_is_no_tighter_than_scalar(self, seed: int, n: int, u: float, s: float) -> None:
        """The per-configuration vectorised bound never exceeds the scalar one (it may only be rougher)."""
        p = problem(cp1_map(), synthetic_front(n, seed), "l1", ["l8", "l4"], 10000, reconfs=2, quantum=50)
        bounds = Bounds(p, compile_problem(p))
        for state in list(bounds.index.values())[::7]:
            many = bounds.bound_all(state, 1, np.full(n, u), np.full(n, s))
            for c in range(n):
                assert many[c] <= bounds.bound(state, c, 1, u, s) + 1e-9 * max(1.0, many[c])


class TestEvaluate:
    def test_rejects_floor_crossing(self) -> None:
        """Replaying a plan that drains past the floor reports where."""
        p = problem(paper_map(), SLOW_FAST, "l1", ["l2"], 1010, floor=1000)
        plan = evaluate(p, [Move("l1", "l2")])
        assert plan.status == "infeasible"
        assert "action 0" in plan.reason

    def test_rejects_charge_off_station(self) -> None:
        """Charging away from a station is not allowed."""
        plan = evaluate(problem(paper_map(), SLOW_FAST, "l1", ["l2"], 5000), [Charge(6000)])
        assert plan.status == "infeasible"
        assert "not a charging station" in plan.reason


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cp1_problems("l3", "l1 l2 l4 l5 l8 l11 l12", configs=6, charge=(3300, 32560), reconfs=3, targets=4))
def test_properties_on_cp1(p: PlanningProblem) -> None:
    """The optimum replays to the same time, is no slower than the reactive plan, and more K never hurts."""
    plan = plan_native(p)
    assert plan.status == "ok"  # CP1's map is connected and has stations
    assert "search_time_s" not in plan.stats
    replay = evaluate(p, plan.actions)
    assert replay.time_s == pytest.approx(plan.time_s, rel=1e-9)
    reactive = plan_reactive(p)
    if reactive.status == "ok":
        assert plan.time_s <= reactive.time_s + 1e-6
    if p.reconfs > 0:
        fewer = plan_native(replace(p, reconfs=p.reconfs - 1))
        assert plan.time_s <= fewer.time_s + 1e-6
