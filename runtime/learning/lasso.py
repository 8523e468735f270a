"""The relaxed lasso: a lasso with a cross-validated alpha, then least squares on the terms it keeps.

Its own module because two learners use it: ``lasso`` (and ``shrunk``/``sparse``'s signed fit) in
:mod:`arcus.runtime.learning.learners`, and the ensemble's polynomial member in :mod:`arcus.runtime.learning.ensemble`.
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.learning.features import TINY, pairwise_terms, to_polynomial

__all__ = ["FOLDS", "fit_lasso", "relaxed_lasso", "relaxed_lasso_cv"]

#: Folds of the cross-validation that chooses alpha (and of the learners' own CV).
FOLDS = 5


def relaxed_lasso_cv(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], seed: int
) -> tuple[float, float, npt.NDArray[np.float64]]:
    """A lasso with alpha chosen by cross-validation, then least squares on the terms it keeps.

    Returns the cross-validated mean squared error at the chosen alpha (``FOLDS`` shuffled folds), the
    intercept and the coefficients.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import LassoCV, LinearRegression
    from sklearn.model_selection import KFold

    n = x.shape[0]
    folds = min(FOLDS, n)
    if n < 4 or float(np.ptp(y)) == 0.0:
        return float(np.var(y)), float(np.mean(y)), np.zeros(x.shape[1])
    with warnings.catch_warnings():
        # A path point that stops short of tol still ranks alphas correctly; the refit below is exact.
        warnings.simplefilter("ignore", ConvergenceWarning)
        lasso = LassoCV(alphas=30, cv=KFold(folds, shuffle=True, random_state=seed)).fit(x, y)
    cv = float(np.min(np.mean(lasso.mse_path_, axis=1)))
    coef = np.asarray(lasso.coef_, dtype=np.float64)
    support = np.flatnonzero(np.abs(coef) > TINY * max(float(np.abs(coef).max(initial=0.0)), 1e-300))
    if 0 < support.size <= n - 2:
        refit = LinearRegression().fit(x[:, support], y)
        coef = np.zeros(x.shape[1])
        coef[support] = refit.coef_
        return cv, float(refit.intercept_), coef
    return cv, float(lasso.intercept_), coef


def relaxed_lasso(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], seed: int
) -> tuple[float, npt.NDArray[np.float64]]:
    """The relaxed lasso's intercept and coefficients (see :func:`relaxed_lasso_cv`)."""
    _, intercept, coef = relaxed_lasso_cv(x, y, seed)
    return intercept, coef


def fit_lasso(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int = 0
) -> PolynomialModel:
    """Fit the signed relaxed lasso over every option and pair."""
    candidates = pairwise_terms(len(options))
    intercept, coef = relaxed_lasso(candidates.matrix(configs), np.asarray(y, dtype=np.float64), seed)
    return to_polynomial(options, candidates, intercept, coef)
