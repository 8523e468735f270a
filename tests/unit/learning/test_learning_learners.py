"""The learners by name: the default recovers CP1 models, every learner is deterministic and copes with tiny budgets."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.domain.options import CP1_OPTIONS
from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.errors import InputError
from arcus.runtime.learning import DEFAULT_LEARNER, LEARNERS, ModelOracle, learn, learner
from arcus.runtime.learning.generate import shipped_speed_model
from arcus.runtime.learning.metrics import mape, spearman
from arcus.runtime.learning.sampling import sample
from arcus.runtime.learning.space import space_values


def test_default_is_shrunk() -> None:
    """The default learner is the shrunk one, fed by the pairwise design; sparse and stepwise stay available."""
    assert DEFAULT_LEARNER == "shrunk"
    assert learner("shrunk").sampler == "pairwise"
    assert learner("sparse").sampler == "pairwise"
    assert learner("stepwise").sampler == "random"
    assert set(LEARNERS) >= {"shrunk", "sparse", "stepwise", "stepwise-flat", "cart", "lasso"}


def test_unknown_learner() -> None:
    """An unknown learner is an input error listing the choices."""
    with pytest.raises(InputError, match="stepwise"):
        learner("forest")


def test_sparse_recovers_cp1_hard_model() -> None:
    """At budget 100 the default learner finds CP1 hard model 24 exactly (its coefficients have two decimals)."""
    truth = power_model(24)
    configs = sample("pairwise", 20, 100, seed=24)
    model = learner("sparse").fit(configs, truth.predict(configs), CP1_OPTIONS, 24)
    assert isinstance(model, PolynomialModel)
    assert mape(space_values(truth), space_values(model)) < 1e-6


def test_sparse_learns_signed_speed() -> None:
    """A speed model with a negative effect is learned too: cross-validation picks the signed lasso."""
    truth = shipped_speed_model(3)
    assert any(t.coef < 0 for t in truth.terms)
    configs = sample("pairwise", 20, 60, seed=3)
    model = learner("sparse").fit(configs, truth.predict(configs), CP1_OPTIONS, 3)
    assert mape(space_values(truth), space_values(model)) < 1e-6


@pytest.mark.parametrize("name", sorted(set(LEARNERS) - {"ensemble"}))
def test_deterministic_for_a_seed(name: str) -> None:
    """Two runs with the same seed learn identical models. (The ensemble's determinism is tested on its own, on
    30 measurements rather than 40: test_learning_ensemble.py::test_same_seed_same_model.)"""
    runs = []
    for _ in range(2):
        oracle = ModelOracle(power_model(8), shipped_speed_model(8), 40, noise=0.02, seed=1)
        runs.append(learn(oracle, name, seed=1).models)
    a, b = runs
    ids = np.arange(0, 2**20, 997)
    for target in a:
        assert np.array_equal(a[target].predict(ids), b[target].predict(ids))


@pytest.mark.parametrize("name", sorted(LEARNERS))
@pytest.mark.parametrize("budget", [2, 3, 10])
def test_tiny_budgets(name: str, budget: int) -> None:
    """Every learner returns a finite model from as few as two measurements."""
    oracle = ModelOracle(power_model(0), shipped_speed_model(0), budget, seed=2)
    result = learn(oracle, name, seed=2)
    assert oracle.remaining == 0
    for model in result.models.values():
        assert np.isfinite(model.predict(np.arange(0, 2**20, 4099))).all()


def test_sparse_exact_small_model() -> None:
    """All 64 configurations of a 6-option model give back exactly its terms."""
    options = tuple("abcdef")
    truth = PolynomialModel(options, 2.0, (Term((0,), 1.5), Term((2,), 4.0), Term((1, 3), 2.25)))
    configs = np.arange(64, dtype=np.int64)
    model = learner("sparse").fit(configs, truth.predict(configs), options, 0)
    assert isinstance(model, PolynomialModel)
    assert {t.indices: t.coef for t in model.terms} == {(0,): 1.5, (2,): 4.0, (1, 3): 2.25}
    assert model.intercept == 2.0


def test_pursuit_recovers_past_nnls() -> None:
    """CP1 medium model 57 at budget 100: NNLS misses it, the reweighted non-negative basis pursuit finds it."""
    from arcus.runtime.learning.features import pairwise_terms, to_polynomial
    from arcus.runtime.learning.learners import _nnls

    truth = power_model(57)
    configs = sample("pairwise", 20, 100, seed=57)
    y = truth.predict(configs)
    nnls = to_polynomial(CP1_OPTIONS, pairwise_terms(20), *_nnls(pairwise_terms(20).matrix(configs), y, 57))
    assert mape(space_values(truth), space_values(nnls)) > 1.0
    model = learner("sparse").fit(configs, y, CP1_OPTIONS, 57)
    assert mape(space_values(truth), space_values(model)) < 1e-6


def test_front_first_spends_the_budget_on_distinct_configs() -> None:
    """The default spends exactly the budget on distinct configurations, the learned front's among the last."""
    from arcus.runtime.learning.pareto import pareto_front

    oracle = ModelOracle(power_model(70), shipped_speed_model(70), 100, seed=70)
    result = learn(oracle, DEFAULT_LEARNER, seed=70)
    assert oracle.remaining == 0
    assert len(set(result.configs.tolist())) == result.configs.size == 100
    front = set(pareto_front(result.models["power"], result.models["speed"]).configs.tolist())
    assert front & set(result.configs[90:].tolist())


@pytest.mark.parametrize(
    ("budget", "share", "expected"),
    [
        (5, 0.1, (0, 0)),
        (10, 0.1, (3, 2)),
        (50, 0.1, (15, 2)),
        (100, 0.1, (10, 10)),
        (250, 0.1, (25, 25)),
        (50, 0.0, (0, 0)),
    ],
)
def test_front_schedule(budget: int, share: float, expected: tuple[int, int]) -> None:
    """None below 8 or without a share; 30 % in rounds of 2 below 100; the learner's share in one round from 100."""
    from arcus.runtime.learning.runner import front_schedule

    assert front_schedule(budget, share) == expected


def test_front_rounds_spend_the_budget_on_distinct_configs() -> None:
    """At small budgets the front share is spent in rounds: still exactly the budget, no configuration twice."""
    from arcus.runtime.learning.runner import front_schedule

    budget = 10
    reserve, per_round = front_schedule(budget, learner(DEFAULT_LEARNER).front_share)
    assert 0 < per_round < reserve < budget
    oracle = ModelOracle(power_model(41), shipped_speed_model(41), budget, seed=41)
    result = learn(oracle, DEFAULT_LEARNER, seed=41)
    assert oracle.remaining == 0
    assert len(set(result.configs.tolist())) == result.configs.size == budget
    assert np.array_equal(result.configs[: budget - reserve], sample("pairwise", 20, budget - reserve, seed=41))


def test_stepwise_is_not_front_first() -> None:
    """Stepwise measures exactly its own sampler's design: only the default keeps budget for the front."""
    oracle = ModelOracle(power_model(3), shipped_speed_model(3), 60, seed=3)
    result = learn(oracle, "stepwise", seed=3)
    assert np.array_equal(result.configs, sample("random", 20, 60, seed=3))


def test_ten_samples_still_rank_configurations() -> None:
    """With 10 measurements of a 210-candidate space the default learns terms, not a constant (the mean)."""
    oracle = ModelOracle(power_model(77), shipped_speed_model(77), 10, seed=77)
    power = learn(oracle, DEFAULT_LEARNER, seed=77).models["power"]
    assert isinstance(power, PolynomialModel)
    assert power.terms
    ids = np.arange(0, 2**20, 101)
    assert spearman(power_model(77).predict(ids), power.predict(ids)) > 0.3


class TestShrunkOrSparse:
    """The default chooses between the shrunk fit and the sparse one by cross-validation on the samples alone."""

    def test_sparse_truth_comes_back_exactly(self) -> None:
        """CP1 hard model 24 at budget 100: the sparse fit predicts held-out samples exactly, so it is kept."""
        truth = power_model(24)
        configs = sample("pairwise", 20, 100, seed=24)
        model = learner("shrunk").fit(configs, truth.predict(configs), CP1_OPTIONS, 24)
        assert mape(space_values(truth), space_values(model)) < 1e-6

    def test_dense_truth_from_few_samples_beats_sparse(self) -> None:
        """CP1 medium model 55 (56 pairs) at budget 50: the default ranks configurations better than sparse alone."""
        truth = power_model(55)
        configs = sample("pairwise", 20, 50, seed=55)
        y = truth.predict(configs)
        t = space_values(truth)
        shrunk = space_values(learner("shrunk").fit(configs, y, CP1_OPTIONS, 55))
        sparse = space_values(learner("sparse").fit(configs, y, CP1_OPTIONS, 55))
        assert spearman(t, shrunk) > spearman(t, sparse)
        assert mape(t, shrunk) < mape(t, sparse)

    def test_signed_speed_is_learned(self) -> None:
        """A speed model with an option that slows the robot is learned exactly at 60 samples (no sign forced)."""
        truth = shipped_speed_model(3)
        configs = sample("pairwise", 20, 60, seed=3)
        model = learner("shrunk").fit(configs, truth.predict(configs), CP1_OPTIONS, 3)
        assert mape(space_values(truth), space_values(model)) < 1e-6


class TestSignedPursuit:
    """Where no non-negative model fits (a speed), the default's sparse candidate is the signed basis pursuit."""

    def test_signed_sparse_truth_from_25_samples(self) -> None:
        """Two options that speed up, one that slows down and a pair: back exactly from 25 pairwise samples."""
        truth = PolynomialModel(
            CP1_OPTIONS, 0.5, (Term((1,), 0.3), Term((4,), 0.2), Term((5,), -0.15), Term((2, 7), 0.1))
        )
        configs = sample("pairwise", 20, 25, seed=8)
        model = learner("shrunk").fit(configs, truth.predict(configs), CP1_OPTIONS, 8)
        assert isinstance(model, PolynomialModel)
        assert {t.indices: round(t.coef, 9) for t in model.terms} == {(1,): 0.3, (4,): 0.2, (5,): -0.15, (2, 7): 0.1}

    def test_fits_every_sample_when_underdetermined(self) -> None:
        """On fewer samples than terms the pursuit's model reproduces every measurement."""
        from arcus.runtime.learning.learners import _signed_pursuit

        rng = np.random.default_rng(3)
        x = rng.integers(0, 2, size=(12, 30)).astype(np.float64)
        y = rng.normal(size=12)
        intercept, coef = _signed_pursuit(x, y, 0)
        assert np.allclose(x @ coef + intercept, y, atol=1e-8)


def test_folds_are_scikit_learns() -> None:
    """The folds the learners cross-validate on are scikit-learn's shuffled KFold folds for the same seed."""
    from sklearn.model_selection import KFold

    from arcus.runtime.learning.learners import kfold

    for n, seed in ((7, 0), (50, 57), (90, 3)):
        ours = [(a.tolist(), b.tolist()) for a, b in kfold(n, 5, seed)]
        theirs = [(a.tolist(), b.tolist()) for a, b in KFold(5, shuffle=True, random_state=seed).split(np.zeros(n))]
        assert ours == theirs


class TestSpareEquations:
    """An exact sparse fit is evidence of a sparse truth only when the samples did not force it."""

    def test_generic_samples_with_equations_to_spare(self) -> None:
        """Forty pairwise-design samples fitted exactly by 21 mains and 2 pairs: 16 equations to spare."""
        from arcus.runtime.learning.features import pairwise_terms
        from arcus.runtime.learning.learners import _overdetermined

        x = pairwise_terms(20).matrix(sample("pairwise", 20, 40, seed=1))
        coef = np.zeros(x.shape[1])
        coef[:20] = 1.0
        coef[[25, 90]] = 2.0
        assert _overdetermined(x, 0.5, coef, 40)
        assert not _overdetermined(x[:23], 0.5, coef, 23)

    def test_one_option_samples_prove_nothing(self) -> None:
        """CP1 model 60 from the designed sample (each option alone first) at budget 25: the pursuit fits all 25
        samples with 22 terms, 3 to spare, yet that is no evidence, because the one-option rows force the fit."""
        from arcus.runtime.learning.features import pairwise_terms
        from arcus.runtime.learning.learners import _overdetermined, _sparse_cv

        oracle = ModelOracle(power_model(60), shipped_speed_model(60), 25, seed=60)
        result = learn(oracle, "shrunk", "designed", seed=60)
        x = pairwise_terms(20).matrix(result.configs)
        intercept, coef, _, pursuit = _sparse_cv(x, result.measured["power"], 20, 60, lasso_if_nonneg=False)
        assert pursuit
        assert np.count_nonzero(coef) + 1 <= 22
        assert not _overdetermined(x, intercept, coef, 25)

    def test_a_recovered_model_is_taken(self) -> None:
        """CP1 hard model 24 from 100 pairwise samples: the pursuit's fit has equations to spare and is kept."""
        from arcus.runtime.learning.features import pairwise_terms
        from arcus.runtime.learning.learners import _overdetermined, _sparse_cv

        truth = power_model(24)
        configs = sample("pairwise", 20, 100, seed=24)
        x = pairwise_terms(20).matrix(configs)
        intercept, coef, _, pursuit = _sparse_cv(x, truth.predict(configs), 20, 24, lasso_if_nonneg=False)
        assert pursuit
        assert _overdetermined(x, intercept, coef, 100)
