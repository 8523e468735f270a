"""Level d: the drift analyzer, and re-learning the power model from what the battery showed."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.analyzers.drift import DriftAnalyzer
from arcus.runtime.domain.options import CP1_OPTIONS
from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.messages import (
    FrontEntry,
    LearningState,
    ModelChange,
    OpFront,
    OpMission,
    OpPlan,
    OpSetCharge,
    PlanStep,
)
from arcus.runtime.model.knowledge import Knowledge, apply
from arcus.runtime.planning.replanner import relearn

#: 30 W base, +20 W with localization (o0), +10 W with kinect (o1), +15 W more with both.
TRUTH = PolynomialModel(CP1_OPTIONS, 30.0, (Term((0,), 20.0), Term((1,), 10.0), Term((0, 1), 15.0)))
SPEED = PolynomialModel(CP1_OPTIONS, 0.5, (Term((0,), 0.3), Term((1,), 0.2)))
BOTH = 0b11


def _learning(configs: list[int]) -> LearningState:
    return LearningState(
        learner="sparse",
        seed=0,
        options=list(CP1_OPTIONS),
        configs=configs,
        power_w=[float(TRUTH.value(c)) for c in configs],
        speed_model=SPEED.to_json(),
    )


def _change(version: int, op: object) -> ModelChange:
    return ModelChange(
        sim_time=float(version),
        op_sim_time=float(version),
        version=version,
        operation=op,  # type: ignore[arg-type]
        from_key="k",
        from_source="s",
        from_seq=1,
    )


def _model(front: list[FrontEntry], level: str = "d") -> Knowledge:
    mission = OpMission(start="l1", targets=["l2"], level=level, front=front, learning=_learning([0, 1, 2]))  # type: ignore[arg-type]
    model = apply(Knowledge(), mission, 0.0)
    plan = OpPlan(
        graph_id="p1", steps=[PlanStep(kind="move", to="l2", config=BOTH)], origin="l1", trigger="new-mission"
    )
    return apply(model, plan, 0.0)


class TestDriftAnalyzer:
    def test_raises_once_when_observation_departs(self) -> None:
        """cycle 1: config 0b11 learned 60 W, battery shows 75 W -> drift; cycle 2: the same again -> nothing."""
        model = _model([FrontEntry(config=BOTH, power_w=60.0, speed=1.0)])
        analyzer = DriftAnalyzer()
        report = OpSetCharge(charge_mwh=1000.0, charging=False, power_w=75.0, config=BOTH)
        first = analyzer.on_change(apply(model, report, 1.0), _change(3, report))
        second = analyzer.on_change(apply(model, report, 2.0), _change(4, report))
        assert [f.kind for f in first] == ["drift"]
        assert "learned 60.0 W, observed 75.0 W" in first[0].detail
        assert second == []

    def test_within_tolerance_is_quiet(self) -> None:
        """An observation within 10 % (and 2 W) of the learned power raises nothing."""
        model = _model([FrontEntry(config=BOTH, power_w=74.0, speed=1.0)])
        report = OpSetCharge(charge_mwh=1000.0, charging=False, power_w=75.0, config=BOTH)
        assert DriftAnalyzer().on_change(apply(model, report, 1.0), _change(3, report)) == []

    def test_only_level_d(self) -> None:
        """In level c the same departure raises nothing (level c does not re-learn)."""
        model = _model([FrontEntry(config=BOTH, power_w=60.0, speed=1.0)], level="c")
        report = OpSetCharge(charge_mwh=1000.0, charging=False, power_w=75.0, config=BOTH)
        assert DriftAnalyzer().on_change(apply(model, report, 1.0), _change(3, report)) == []


class TestRelearn:
    def test_observation_corrects_the_missed_interaction(self) -> None:
        """Learned from all-off, o0 and o1 alone, the o0*o1 interaction is invisible; observing config 0b11 adds it."""
        learning = _learning([0, 1, 2])
        before = relearn(learning, ())
        after = relearn(learning, ((BOTH, TRUTH.value(BOTH)),))
        power_before = {e.config: e.power_w for e in before}
        power_after = {e.config: e.power_w for e in after}
        assert power_before[BOTH] == pytest.approx(60.0, abs=1.0)  # 30 + 20 + 10: no interaction learned
        assert power_after[BOTH] == pytest.approx(75.0, abs=1.0)

    def test_deterministic(self) -> None:
        """The same measurements give the same front."""
        learning = _learning([0, 1, 2])
        observed = ((BOTH, 75.0),)
        assert relearn(learning, observed) == relearn(learning, observed)

    def test_front_is_pareto_in_energy_and_time(self) -> None:
        """Every configuration of the re-learned front is not dominated in (P/v, 1/v) by another."""
        front = relearn(_learning([0, 1, 2]), ((BOTH, 75.0),))
        e = np.array([f.power_w / f.speed for f in front])
        t = np.array([1 / f.speed for f in front])
        for i in range(len(front)):
            assert not np.any((e <= e[i]) & (t <= t[i]) & ((e < e[i]) | (t < t[i])))


def test_relearned_front_replaces_the_mission_front_and_keeps_the_plan() -> None:
    """``OpFront`` (a re-learned front whose best plan is the running one) changes the front, not the plan."""
    model = _model([FrontEntry(config=BOTH, power_w=60.0, speed=1.0)])
    relearned = [FrontEntry(config=BOTH, power_w=75.0, speed=1.0), FrontEntry(config=1, power_w=50.0, speed=0.8)]
    after = apply(model, OpFront(trigger="drift", front=relearned), 5.0)
    assert after.mission.front == tuple(relearned)
    assert after.mission.graph_id == "p1"
    assert after.mission.steps == model.mission.steps
    assert after.mission.plans == model.mission.plans
    report = OpSetCharge(charge_mwh=900.0, charging=False, power_w=75.0, config=BOTH)
    assert DriftAnalyzer().on_change(apply(after, report, 6.0), _change(4, report)) == []
