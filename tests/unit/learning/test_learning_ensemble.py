"""The ``ensemble`` learner: families scored by cross-validation, the best blended, written in Arcus's forms."""

from __future__ import annotations

import json

import numpy as np
import pytest

from runtime.domain.power import PolynomialModel, Term
from runtime.learning.ensemble import FAMILIES, _to_model, fit_ensemble, score_families
from runtime.learning.features import bits
from runtime.learning.learners import default_learner, learner
from runtime.learning.metrics import mre
from runtime.learning.predictor import ExpModel, SumModel, predictor_from_json

OPTIONS = tuple(f"x{i}" for i in range(6))
ALL = np.arange(64, dtype=np.int64)
#: log(performance): main effects and two interactions; performance = exp of it varies multiplicatively.
LOG_TRUTH = PolynomialModel(
    OPTIONS,
    3.0,
    (Term((0,), 0.8), Term((2,), -0.4), Term((3,), 0.3), Term((1, 4), 0.6), Term((2, 5), -0.5)),
)


def _sample(n: int, seed: int) -> np.ndarray:
    return np.sort(np.random.default_rng(seed).choice(ALL, n, replace=False))


def test_default_by_what_is_learned() -> None:
    """Tables get the ensemble; a robot's power and speed models stay polynomial."""
    assert default_learner(table=True) == "ensemble"
    assert default_learner(table=False) == "sparse"
    assert learner("ensemble").sampler == "uniform"


def test_multiplicative_truth_learned_on_the_log_scale() -> None:
    """Performance that multiplies across options is fitted on the log scale and predicted to well under 1 %."""
    configs = _sample(40, 1)
    y = np.exp(LOG_TRUTH.predict(configs))
    model = fit_ensemble(configs, y, OPTIONS, seed=2)
    assert isinstance(model, ExpModel)
    rest = np.setdiff1d(ALL, configs)
    assert mre(np.exp(LOG_TRUTH.predict(rest)), model.predict(rest)) < 1.0
    log, scores = score_families(configs, y, len(OPTIONS), 2)
    assert log
    assert min(scores, key=lambda k: scores[k]) == "polynomial"


def test_same_seed_same_model() -> None:
    """The learner is deterministic for a seed (trees, forest and GP optimiser are all seeded)."""
    configs = _sample(30, 4)
    y = np.exp(LOG_TRUTH.predict(configs)) * (1 + 0.02 * np.sin(configs))
    first = fit_ensemble(configs, y, OPTIONS, seed=5)
    assert json.dumps(first.to_json()) == json.dumps(fit_ensemble(configs, y, OPTIONS, seed=5).to_json())


def test_blends_the_best_by_cross_validation() -> None:
    """Noisy data no family fits exactly: the best seven, weighted by the inverse square of CV error, best first."""
    configs = _sample(48, 6)
    y = np.exp(LOG_TRUTH.predict(configs)) * (1 + 0.05 * np.random.default_rng(7).standard_normal(48))
    model = fit_ensemble(configs, y, OPTIONS, seed=8)
    assert isinstance(model, ExpModel)
    assert isinstance(model.inner, SumModel)
    _, scores = score_families(configs, y, len(OPTIONS), 8)
    best = sorted(scores, key=lambda k: scores[k])[:7]
    assert len(model.inner.parts) == 7 < len(scores)
    expected = np.asarray([1 / scores[k] ** 2 for k in best])
    assert model.inner.weights == pytest.approx(tuple(expected / expected.sum()))
    assert sum(model.inner.weights) == pytest.approx(1.0)


def test_zero_measurements_stay_on_the_measured_scale() -> None:
    """With a zero among the measurements (CP1's all-off configuration draws 0 W), no log is taken."""
    configs = np.concatenate([[0], _sample(30, 9)[1:]])
    y = np.clip(LOG_TRUTH.predict(configs) - 3.0, 0.0, None)
    y[0] = 0.0
    model = fit_ensemble(configs, y, OPTIONS, seed=1)
    assert not isinstance(model, ExpModel)
    assert np.all(np.isfinite(model.predict(ALL)))


def test_few_samples_fit_the_polynomial_alone() -> None:
    """Five samples are too few to cross-validate the families: the log-scale polynomial alone."""
    configs = _sample(5, 3)
    model = fit_ensemble(configs, np.exp(LOG_TRUTH.predict(configs)), OPTIONS)
    assert isinstance(model, ExpModel)
    assert isinstance(model.inner, PolynomialModel)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_written_form_predicts_what_the_estimator_predicts(family: str) -> None:
    """Each family's fitted estimator, turned into Arcus's JSON form and read back, predicts the same values."""
    configs = _sample(40, 11)
    z = LOG_TRUTH.predict(configs) + 0.05 * np.cos(configs)
    estimator = FAMILIES[family](bits(configs, 6), z, 3)
    again = predictor_from_json(json.loads(json.dumps(_to_model(estimator, OPTIONS).to_json())))
    assert again.predict(ALL) == pytest.approx(estimator.predict(bits(ALL, 6)), abs=1e-6)
