"""The shrunk fit: the polynomial closest to "every option alike, every pair alike" that fits every sample.

With fewer samples than the 1 + n + n(n-1)/2 terms of a pairwise model, many polynomials fit the samples exactly,
and which one a learner returns decides how it predicts the rest of the space. A sparse fit (NNLS, basis
pursuit, the lasso) returns one with few terms; it is right when the truth has few, and CP1's power models do not:
almost every option draws power and, in most models, dozens of the 190 pairs do. The shrunk fit returns instead the
model whose main effects deviate least from their common mean and whose pairs deviate least from theirs (least
squares, the two means estimated from the samples by regressing them on the number of options and of pairs on),
subject to fitting every sample: the posterior mean of a Gaussian prior with those means, conditioned on the
measurements. With no sample beyond the extremes it predicts from the counts alone; each measurement pins one
more direction. ``nonneg`` also keeps every option and pair coefficient at or above zero (power draws add up),
which is a quadratic program solved as one non-negative least-squares problem (scipy's NNLS) with the samples as
heavily weighted rows.

Main effects cost :data:`MAIN_WEIGHT` per unit of deviation against 1 for a pair, so where the samples leave both
open, the difference goes to the main effects (an option alone is the likelier explanation than its pairs).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.learning.features import pairwise_terms, to_polynomial

__all__ = ["MAIN_WEIGHT", "fit_shrunk", "shrunk_coefficients"]

#: Weight of a main effect's deviation from the mean of the main effects (a pair's is 1).
MAIN_WEIGHT = 1.0
#: Weight of each sample's equation against the prior's (large: the samples are fitted, up to rounding).
SAMPLE_WEIGHT = 1e4
#: Weight of the intercept's deviation from zero (small: the intercept is all but free).
INTERCEPT_WEIGHT = 1e-4


def _means(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], mains: int) -> tuple[float, float]:
    """Least-squares mean main effect and mean pair effect, from the counts of options and pairs on."""
    k = x[:, :mains].sum(axis=1)
    counts = np.column_stack([np.ones(len(y)), k, x[:, mains:].sum(axis=1)])
    solution = np.linalg.lstsq(counts, y, rcond=None)[0]
    return float(solution[1]), float(solution[2]) if x.shape[1] > mains else 0.0


def shrunk_coefficients(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], mains: int, *, nonneg: bool
) -> tuple[float, npt.NDArray[np.float64]]:
    """Return the intercept and coefficients of the shrunk fit of ``y`` on the columns of ``x``.

    Args:
        x: the design matrix, the ``mains`` main-effect columns first, then the pairs.
        y: the measurements.
        mains: how many leading columns are main effects.
        nonneg: keep every coefficient (not the intercept) at or above zero.
    """
    n, p = x.shape
    mean_main, mean_pair = _means(x, y, mains)
    if nonneg:
        mean_main, mean_pair = max(mean_main, 0.0), max(mean_pair, 0.0)
    prior = np.full(p, mean_pair)
    prior[:mains] = mean_main
    weights = np.ones(p)
    weights[:mains] = MAIN_WEIGHT
    scale = max(float(np.abs(y).max(initial=0.0)), 1e-12)
    ys = y / scale
    prior_s = prior / scale
    if not nonneg:
        # Closed form: beta = prior + W^-2 A^T (A W^-2 A^T)^+ (y - A prior), intercept nearly free.
        a = np.column_stack([np.ones(n), x])
        w2 = np.concatenate([[INTERCEPT_WEIGHT**-2], weights**-2])
        start = np.concatenate([[0.0], prior_s])
        gram = (a * w2) @ a.T
        correction = w2 * (a.T @ np.linalg.lstsq(gram, ys - a @ start, rcond=None)[0])
        beta = (start + correction) * scale
        return float(beta[0]), beta[1:]
    from scipy.optimize import nnls

    # Variables: intercept as (c+, c-), then the coefficients, all >= 0.
    a = np.column_stack([np.ones(n), -np.ones(n), x])
    rows = np.vstack([SAMPLE_WEIGHT * a, np.diag(np.concatenate([[INTERCEPT_WEIGHT] * 2, weights]))])
    rhs = np.concatenate([SAMPLE_WEIGHT * ys, [0.0, 0.0], weights * prior_s])
    solution = np.asarray(nnls(rows, rhs, maxiter=50 * rows.shape[1])[0], dtype=np.float64) * scale
    return float(solution[0] - solution[1]), solution[2:]


def fit_shrunk(
    configs: npt.NDArray[np.int64],
    y: npt.NDArray[np.float64],
    options: tuple[str, ...],
    seed: int = 0,
    *,
    nonneg: bool = True,
) -> PolynomialModel:
    """Fit the shrunk polynomial over every option and pair (``seed`` is unused: it is exact)."""
    del seed
    candidates = pairwise_terms(len(options))
    intercept, coef = shrunk_coefficients(
        candidates.matrix(configs), np.asarray(y, dtype=np.float64), len(options), nonneg=nonneg
    )
    return to_polynomial(options, candidates, intercept, coef)
