"""The ``ensemble`` learner: families scored by cross-validation, the best blended, written in Arcus's forms."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.learning import ensemble
from arcus.runtime.learning.ensemble import FAMILIES, _Gp, _to_model, fit_ensemble
from arcus.runtime.learning.features import bits, config_ids
from arcus.runtime.learning.learners import default_learner, learner
from arcus.runtime.learning.metrics import mre
from arcus.runtime.learning.oracle import load_table
from arcus.runtime.learning.predictor import ExpModel, SumModel, predictor_from_json
from arcus.runtime.learning.sampling import sample

PERF = Path(__file__).resolve().parents[3] / ".." / "shared" / "reference" / "perf_datasets"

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
    assert default_learner(table=False) == "shrunk"
    assert learner("ensemble").sampler == "uniform"


def _scores_seen(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, float]]:
    """The cross-validation scores each fit_ensemble computes, kept (so a test need not score the families again)."""
    seen: list[dict[str, float]] = []
    real = ensemble._scores

    def keep(*args: Any) -> dict[str, float]:
        seen.append(real(*args))
        return seen[-1]

    monkeypatch.setattr(ensemble, "_scores", keep)
    return seen


def test_multiplicative_truth_learned_on_the_log_scale(monkeypatch: pytest.MonkeyPatch) -> None:
    """Performance that multiplies across options is fitted on the log scale and predicted to well under 1 %."""
    configs = _sample(40, 1)
    y = np.exp(LOG_TRUTH.predict(configs))
    seen = _scores_seen(monkeypatch)
    model = fit_ensemble(configs, y, OPTIONS, seed=2)
    assert isinstance(model, ExpModel)
    rest = np.setdiff1d(ALL, configs)
    assert mre(np.exp(LOG_TRUTH.predict(rest)), model.predict(rest)) < 1.0
    (scores,) = seen
    assert min(scores, key=lambda k: scores[k]) == "polynomial"


def test_same_seed_same_model() -> None:
    """The learner is deterministic for a seed (trees, forest and GP optimiser are all seeded)."""
    configs = _sample(30, 4)
    y = np.exp(LOG_TRUTH.predict(configs)) * (1 + 0.02 * np.sin(configs))
    first = fit_ensemble(configs, y, OPTIONS, seed=5)
    assert json.dumps(first.to_json()) == json.dumps(fit_ensemble(configs, y, OPTIONS, seed=5).to_json())


def test_blends_the_best_by_cross_validation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Noisy data no family fits exactly: the best seven, weighted by the inverse square of CV error, best first."""
    configs = _sample(48, 6)
    y = np.exp(LOG_TRUTH.predict(configs)) * (1 + 0.05 * np.random.default_rng(7).standard_normal(48))
    seen = _scores_seen(monkeypatch)
    model = fit_ensemble(configs, y, OPTIONS, seed=8)
    assert isinstance(model, ExpModel)
    assert isinstance(model.inner, SumModel)
    (scores,) = seen
    best = sorted(scores, key=lambda k: scores[k])[:7]
    assert len(model.inner.parts) == 7 < len(scores) == len(FAMILIES)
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


def test_rows_and_ids_round_trip() -> None:
    """``config_ids`` is the inverse of ``bits``: the families work on 0/1 rows, the model forms on ids."""
    assert np.array_equal(config_ids(bits(ALL, 6)), ALL)


def test_line_plus_trees_beats_trees_on_a_nearly_additive_truth() -> None:
    """Five main effects and one small pair: the line takes the main effects, the trees need only the pair."""
    additive = PolynomialModel(
        OPTIONS, 3.0, (*(Term((i,), c) for i, c in enumerate((0.8, -0.4, 0.3, 0.5, 0.2))), Term((1, 4), 0.1))
    )
    configs = _sample(30, 12)
    z = additive.predict(configs)
    rest = np.setdiff1d(ALL, configs)
    truth = np.exp(additive.predict(rest))

    def error(family: str) -> float:
        estimator = FAMILIES[family](bits(configs, 6), z, 1)
        return mre(truth, np.exp(estimator.predict(bits(rest, 6))))

    assert error("linear-trees") < 0.3 * error("extra-trees")


def _llvm(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """55 uniform samples of the measured LLVM table (log scale), and the rest of its rows."""
    if not (PERF / "LLVM.csv").is_file():
        pytest.skip("shared/reference/perf_datasets is not beside this checkout")
    table = load_table(PERF / "LLVM.csv")
    rows = np.searchsorted(table.configs, sample("uniform", len(table.options), 55, seed, table.configs))
    rest = np.setdiff1d(np.arange(len(table.configs)), rows)
    n = len(table.options)
    return bits(table.configs[rows], n), np.log(table.values[rows]), bits(table.configs[rest], n), table.values[rest]


@pytest.mark.parametrize("seed", [0, 1])
def test_gp_keeps_the_likeliest_of_its_starts(seed: int) -> None:
    """Each start is optimised and the fit with the greatest marginal likelihood of them is kept."""
    x, z, _, _ = _llvm(seed)
    starts = ((1.0, 1e-3), (3.0, 1e-3))
    alone = [_Gp(x, z, 0, linear=False, starts=(start,)).gp.log_marginal_likelihood_value_ for start in starts]
    kept = _Gp(x, z, 0, linear=False, starts=starts).gp.log_marginal_likelihood_value_
    assert kept == pytest.approx(max(alone))
    assert max(alone) > min(alone) + 10  # LLVM: started at length 3 alone, white noise explains everything


@pytest.mark.parametrize("seed", [0, 1])
def test_gps_on_llvm_are_not_stuck_at_the_mean(seed: int) -> None:
    """On LLVM the GPs predict well below the mean's error, and the smoothing GP better than a straight line."""
    from sklearn.linear_model import LinearRegression

    x, z, x_rest, y_rest = _llvm(seed)
    mean_error = mre(y_rest, np.full(len(y_rest), np.exp(z.mean())))
    line_error = mre(y_rest, np.exp(LinearRegression().fit(x, z).predict(x_rest)))
    gp, smooth = (mre(y_rest, np.exp(FAMILIES[k](x, z, 0).predict(x_rest))) for k in ("gp", "gp-smooth"))
    assert gp < 0.75 * mean_error
    assert smooth < line_error


def test_line_plus_trees_is_described_as_a_sum() -> None:
    """``arcus learn`` shows the line's coefficients and then the trees, as two parts of a sum (not a blend)."""
    from arcus.runtime.learning.cli import _describe

    configs = _sample(30, 13)
    estimator = FAMILIES["linear-trees"](bits(configs, 6), LOG_TRUTH.predict(configs), 1)
    lines = _describe("perf", _to_model(estimator, OPTIONS))
    assert lines[0] == "perf: sum of 2, offset 0.0000"
    assert lines[1].startswith("  part 1: 6 terms, intercept ")
    assert [line.split()[-1] for line in lines[2:8]] == list(OPTIONS)
    assert lines[8] == "  part 2: 200 trees, offset 0.0000"
