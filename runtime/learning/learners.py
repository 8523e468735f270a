"""The learners, by name: each turns measured configurations into a :class:`~arcus.runtime.learning.Predictor`.

- ``shrunk`` (the default): the shrunk polynomial (:mod:`arcus.runtime.learning.shrunk`: main effects as alike as the
  samples allow, pairs likewise, every sample fitted), non-negative or signed, or ``sparse``'s fit, whichever
  cross-validates best on the samples (5 folds). Sampler ``pairwise``; part of the budget on the learned front.
- ``sparse``: every option and pair as a candidate; two sparse fits — non-negative least squares
  (NNLS), and a signed lasso (alpha by cross-validation) refitted by least squares on the terms it keeps — and the one
  with the lower 5-fold cross-validated error on the samples wins and is refitted on all of them (when NNLS
  already predicts held-out samples to rounding error, the lasso is not tried). Its sampler is
  ``pairwise``. Power draws are sums of non-negative contributions, and then NNLS recovers sparse models from
  fewer samples than candidates; speeds (options that slow the robot) are not, and then the lasso wins. The
  choice is the data's, per target.
- ``lasso``: the signed relaxed lasso alone.
- ``stepwise``: the paper's stepwise regression (:mod:`arcus.runtime.learning.stepwise`), sampler ``random`` (the
  paper's: uniformly at random, the extremes not forced in): a pair enters only once both its options have.
  ``stepwise-flat`` lets every pair compete from the first step (sampler ``uniform``, as before).
- ``cart``: scikit-learn's ``DecisionTreeRegressor`` with its defaults (the paper's baseline), sampler ``random``.
- ``ensemble`` (the default for measured tables): a cross-validated blend of polynomial, boosted-tree, forest and
  Gaussian-process families (:mod:`arcus.runtime.learning.ensemble`), sampler ``uniform``.

The default depends on what is learned: ``shrunk`` for a robot's power and speed models (polynomials the front
evaluates over all 2^20 configurations in milliseconds, and the truths are sums of option contributions),
``ensemble`` for a table of measured configurations (:func:`default_learner`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.errors import InputError
from arcus.runtime.learning.features import TINY, bits, pairwise_terms, to_polynomial
from arcus.runtime.learning.lasso import FOLDS, fit_lasso, relaxed_lasso_cv
from arcus.runtime.learning.predictor import CartModel, Predictor

__all__ = [
    "DEFAULT_LEARNER",
    "DEFAULT_TABLE_LEARNER",
    "LEARNERS",
    "Learner",
    "default_learner",
    "fit_cart",
    "fit_lasso",
    "fit_shrunk_or_sparse",
    "fit_sparse",
    "learner",
]

#: ``(configs, measurements, option names, seed) -> model``
FitFn = Callable[[npt.NDArray[np.int64], npt.NDArray[np.float64], tuple[str, ...], int], Predictor]

#: ``(design matrix, measurements, seed) -> (intercept, coefficients)``
FitCoef = Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64], int], tuple[float, npt.NDArray[np.float64]]]

DEFAULT_LEARNER = "shrunk"
DEFAULT_TABLE_LEARNER = "ensemble"
#: Cross-validated error (relative to the variance) below which a fit counts as exact.
EXACT_CV = 1e-12
#: Rounds of reweighting in the non-negative basis pursuit.
REWEIGHT_ROUNDS = 4
#: Share of the budget the default keeps for the configurations its first fit puts on the front.
FRONT_SHARE = 0.1
#: A basis-pursuit fit with this many fewer terms than samples is kept without cross-validation.
SPARE_EQUATIONS = 3
#: The signed fit of the default learner when no non-negative model fits: ``pursuit`` (linear programs) or ``lasso``.
SIGNED_FIT = "pursuit"
#: The lasso replaces the pursuit only when its cross-validated error is below this share of the pursuit's.
PURSUIT_MARGIN = 0.5


@dataclass(frozen=True, slots=True)
class Learner:
    """A named learning recipe: how to fit, and which sampler it is meant to be fed by."""

    name: str
    fit: FitFn
    sampler: str
    summary: str
    #: Share of a model oracle's budget that :func:`~arcus.runtime.learning.learn` keeps for the first fit's front.
    front_share: float = 0.0


def _nnls(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], seed: int) -> tuple[float, npt.NDArray[np.float64]]:
    """Least squares with every term coefficient non-negative; the intercept is free (centred data)."""
    from scipy.optimize import nnls

    del seed
    x_mean, y_mean = x.mean(axis=0), float(y.mean())
    coef = np.asarray(nnls(x - x_mean, y - y_mean, maxiter=50 * x.shape[1])[0], dtype=np.float64)
    return y_mean - float(x_mean @ coef), coef


#: ``weights -> (intercept, coefficients)`` of the exact fit of least weighted size, or None when none fits.
Program = Callable[[npt.NDArray[np.float64]], tuple[float, npt.NDArray[np.float64]] | None]


def _min_l1(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], *, signed: bool) -> Program:
    """The coefficients of least weighted sum that fit every sample exactly (a linear program), non-negative or
    ``signed`` (each coefficient split into its positive and negative parts, the weighted sum of magnitudes)."""
    from arcus.runtime.learning.lp import EqualityProgram

    n, p = x.shape
    scale = max(float(np.abs(y).max(initial=0.0)), 1e-300)
    parts = [x, -x] if signed else [x]
    program = EqualityProgram(np.column_stack([*parts, np.ones(n)]), y / scale)

    def solve(weights: npt.NDArray[np.float64]) -> tuple[float, npt.NDArray[np.float64]] | None:
        solution = program.solve(np.concatenate([*([weights] * len(parts)), [0.0]]))
        if solution is None:
            return None
        solution = solution * scale
        coef = solution[:p] - solution[p : 2 * p] if signed else solution[:p]
        return float(solution[-1]), coef

    return solve


def _reweighted_l1(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], seed: int, mains: int, rounds: int = REWEIGHT_ROUNDS
) -> tuple[float, npt.NDArray[np.float64]]:
    """Non-negative basis pursuit over the pairs, reweighted (Candes, Wakin and Boyd 2008); main effects are free.

    Fits every sample exactly with non-negative coefficients, minimising the weighted sum of the interaction
    coefficients; each round reweights a pair by ``1 / (coef + eps)`` so that large pairs cost little and small
    ones are pushed to zero, which recovers sparser models than plain NNLS from the same samples. Falls back to
    NNLS when no non-negative model fits the samples exactly.
    """
    best = _reweighted(x, y, free=mains, rounds=rounds, signed=False)
    return best if best is not None else _nnls(x, y, seed)


def _reweighted(
    x: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    *,
    free: int,
    rounds: int,
    signed: bool,
) -> tuple[float, npt.NDArray[np.float64]] | None:
    """The reweighting both pursuits share: :func:`_min_l1` (``signed`` or not) solved with weights
    ``1 / (magnitude + eps)``, the first ``free`` terms unpenalised, ``eps`` a tenth of the largest penalised
    magnitude, then halved each round; the last exact fit, or None when the first has none. ``signed``: magnitudes
    are absolute values."""
    solve = _min_l1(x, y, signed=signed)
    weights = np.ones(x.shape[1])
    weights[:free] = 0.0
    best: tuple[float, npt.NDArray[np.float64]] | None = None
    eps = 0.0
    for round_ in range(rounds):
        fitted = solve(weights)
        if fitted is None:
            break
        best = fitted
        magnitude = np.abs(fitted[1]) if signed else fitted[1]
        top = float(magnitude[free:].max(initial=0.0))
        if top <= 0.0:
            break
        eps = 0.1 * top if round_ == 0 else 0.5 * eps
        weights = 1.0 / (magnitude + eps)
        weights[:free] = 0.0
    return best


def _signed_pursuit(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], seed: int, rounds: int = REWEIGHT_ROUNDS
) -> tuple[float, npt.NDArray[np.float64]]:
    """Signed basis pursuit over every term, reweighted by ``1 / (|coef| + eps)`` (Candes, Wakin and Boyd 2008).

    The signed counterpart of :func:`_reweighted_l1` for models with options that lower the target (speeds): it
    fits every sample exactly with the fewest-looking terms, main effects penalised like pairs (a speed model has
    a few influential options). Falls back to the minimum-norm least-squares fit when no model fits exactly.
    """
    del seed
    best = _reweighted(x, y, free=0, rounds=rounds, signed=True)
    if best is not None:
        return best
    design = np.column_stack([np.ones(len(y)), x])
    solution = np.linalg.lstsq(design, y, rcond=None)[0]
    return float(solution[0]), np.asarray(solution[1:], dtype=np.float64)


def kfold(n: int, folds: int, seed: int) -> list[tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]]:
    """The (train, test) index pairs of scikit-learn's ``KFold(folds, shuffle=True, random_state=seed)``.

    The same folds, without importing scikit-learn (a few tenths of a second) where only folds are needed.
    """
    order = np.arange(n, dtype=np.int64)
    np.random.RandomState(seed).shuffle(order)  # KFold's own generator and shuffle, so the folds are identical
    sizes = np.full(folds, n // folds, dtype=np.int64)
    sizes[: n % folds] += 1
    out = []
    start = 0
    for size in sizes.tolist():
        test = order[start : start + size]
        mask = np.ones(n, dtype=bool)
        mask[test] = False
        out.append((np.flatnonzero(mask).astype(np.int64), np.sort(test)))
        start += size
    return out


def _cv_error(
    fit: FitCoef,
    x: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    seed: int,
) -> float:
    errors = []
    for train, test in kfold(len(y), min(FOLDS, len(y)), seed):
        intercept, coef = fit(x[train], y[train], seed)
        errors.append(np.mean((x[test] @ coef + intercept - y[test]) ** 2))
    return float(np.mean(errors))


def _sparse_cv(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], mains: int, seed: int, *, lasso_if_nonneg: bool = True
) -> tuple[float, npt.NDArray[np.float64], float, bool]:
    """The ``sparse`` learner's intercept and coefficients, the 5-fold CV error of the fit it chose, and whether
    that fit is the basis pursuit.

    The error is the one that chose it (NNLS's, the pursuit's at two rounds, or the lasso's), on the folds of
    :func:`_cv_error`; infinite below 4 samples, where nothing is cross-validated. Without ``lasso_if_nonneg``
    the lasso is tried only when no non-negative model fits the samples (the caller has a signed fit of its own).
    """
    if len(y) < 4:
        # Too few to cross-validate: the minimum-norm least-squares fit spreads each difference over the terms.
        design = np.column_stack([np.ones(len(y)), x])
        solution = np.linalg.lstsq(design, y, rcond=None)[0]
        return float(solution[0]), np.asarray(solution[1:], dtype=np.float64), np.inf, False
    exact = EXACT_CV * float(np.var(y))
    full: tuple[float, npt.NDArray[np.float64]] | None = None
    if lasso_if_nonneg:
        nn = _cv_error(_nnls, x, y, seed)
        if nn <= exact:
            # NNLS predicting held-out samples to rounding error cannot be beaten; skip the rest.
            intercept, coef = _nnls(x, y, seed)
            return intercept, coef, nn, False
        intercept, coef = _nnls(x, y, seed)
        interpolates = _mse(x, intercept, coef, y) <= exact
    else:
        # Whether some non-negative model fits every sample is whether the pursuit's first program is feasible:
        # NNLS (the costliest fit at 100 samples) and its folds only where a comparison needs them, and an exact
        # pursuit fit is kept before any fold.
        nn = np.nan
        full = _reweighted(x, y, free=mains, rounds=REWEIGHT_ROUNDS, signed=False)
        interpolates = full is not None and _mse(x, *full, y) <= exact
        if not interpolates:
            full = None
    if interpolates and not lasso_if_nonneg:
        lasso_cv, lasso_intercept, lasso_coef = np.inf, 0.0, np.zeros(x.shape[1])
    elif not interpolates and SIGNED_FIT == "pursuit" and not lasso_if_nonneg:
        # No non-negative model fits (a speed): the signed pursuit, scored like the non-negative one, and kept
        # without cross-validation when it is sparse evidence (see _overdetermined).
        signed_intercept, signed_coef = _signed_pursuit(x, y, seed)
        fits_all = _mse(x, signed_intercept, signed_coef, y) <= exact
        if (
            fits_all
            and len(y) >= mains + 1 + SPARE_EQUATIONS
            and _overdetermined(x, signed_intercept, signed_coef, len(y))
        ):
            return signed_intercept, signed_coef, 0.0, True
        signed_cv = _cv_error(partial(_signed_pursuit, rounds=2), x, y, seed)
        nn = _cv_error(_nnls, x, y, seed)
        if nn <= signed_cv:
            intercept, coef = _nnls(x, y, seed)
            return intercept, coef, nn, False
        return signed_intercept, signed_coef, signed_cv, True
    else:
        if not lasso_if_nonneg:
            intercept, coef = _nnls(x, y, seed)
        lasso_cv, lasso_intercept, lasso_coef = relaxed_lasso_cv(x, y, seed)
    if not np.any(lasso_coef):
        # A lasso that keeps no term predicts the mean: it says nothing about any option, so it never wins (with
        # ten samples of CP1's 210 candidates its folds often prefer the mean to any term).
        lasso_cv = np.inf
    if interpolates:
        # Some non-negative model interpolates the samples: take the sparsest such, unless the lasso is far
        # better. Cross-validation undersells the pursuit near the recovery threshold (each fold fits 4/5 of the
        # samples, too few to recover what all of them recover), hence the margin.
        pursuit = partial(_reweighted_l1, mains=mains)
        if full is not None and len(y) >= mains + 1 + SPARE_EQUATIONS and _overdetermined(x, full[0], full[1], len(y)):
            # The caller keeps a pursuit fit that is sparse evidence outright: kept before any fold.
            return full[0], full[1], 0.0, True
        # Two rounds per fold (of four on all samples) rank the pursuit against the lasso well enough.
        pursuit_cv = _cv_error(partial(pursuit, rounds=2), x, y, seed)
        if lasso_cv >= PURSUIT_MARGIN * pursuit_cv:
            intercept, coef = full if full is not None else pursuit(x, y, seed)
            return intercept, coef, pursuit_cv, True
    else:
        if np.isnan(nn):
            nn = _cv_error(_nnls, x, y, seed)
        if nn <= lasso_cv:
            return intercept, coef, nn, False
    return lasso_intercept, lasso_coef, lasso_cv, False


def _mse(
    x: npt.NDArray[np.float64], intercept: float, coef: npt.NDArray[np.float64], y: npt.NDArray[np.float64]
) -> float:
    return float(np.mean((x @ coef + intercept - y) ** 2))


def fit_sparse(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int = 0
) -> PolynomialModel:
    """Fit NNLS, the reweighted non-negative basis pursuit or the relaxed lasso, as cross-validation says.

    NNLS is kept outright when it predicts held-out samples (5-fold) to rounding error. Otherwise, when some
    non-negative model fits every sample, the pursuit is kept unless the lasso's cross-validated error is under
    :data:`PURSUIT_MARGIN` of the pursuit's; when none does, NNLS or the lasso, whichever cross-validates better.
    """
    candidates = pairwise_terms(len(options))
    intercept, coef, _, _ = _sparse_cv(candidates.matrix(configs), np.asarray(y, dtype=np.float64), len(options), seed)
    return to_polynomial(options, candidates, intercept, coef)


def fit_shrunk_or_sparse(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int = 0
) -> PolynomialModel:
    """Fit the shrunk polynomial (non-negative or signed) or ``sparse``'s, whichever cross-validates best.

    All three are scored by mean squared error over the same 5 folds (``sparse`` by the error that chose its own
    fit); ties go to the shrunk fit, non-negative first. ``sparse`` here tries the lasso only when no non-negative
    model fits the samples (the signed shrunk fit stands in for it otherwise, at a fraction of the cost). From
    ``mains + 1 + SPARE_EQUATIONS`` samples on, where the basis pursuit can recover a model (it leaves main
    effects unpenalised), a pursuit fit that interpolates the samples with :data:`SPARE_EQUATIONS` fewer terms
    than samples is kept outright (see :func:`_overdetermined`), and otherwise its error is halved
    (:data:`PURSUIT_MARGIN`: cross-validation undersells it near its recovery threshold). Below 4 samples the
    non-negative shrunk fit (or the signed one if no non-negative model fits) is kept: nothing to cross-validate.
    """
    from arcus.runtime.learning.shrunk import shrunk_coefficients

    candidates = pairwise_terms(len(options))
    x = candidates.matrix(configs)
    y = np.asarray(y, dtype=np.float64)
    mains = len(options)
    shrunk_pos = partial(_shrunk, mains=mains, nonneg=True)
    shrunk_signed = partial(_shrunk, mains=mains, nonneg=False)
    if len(y) < 4:
        intercept, coef = shrunk_coefficients(x, y, mains, nonneg=True)
        if not np.allclose(x @ coef + intercept, y, rtol=1e-6, atol=1e-9):
            intercept, coef = shrunk_coefficients(x, y, mains, nonneg=False)
        return to_polynomial(options, candidates, intercept, coef)
    sparse_intercept, sparse_coef, sparse_cv, pursuit = _sparse_cv(x, y, mains, seed, lasso_if_nonneg=False)
    # The pursuit leaves main effects unpenalised, so it can recover a model only from more samples than mains.
    identifiable = pursuit and len(y) >= mains + 1 + SPARE_EQUATIONS
    if identifiable and _overdetermined(x, sparse_intercept, sparse_coef, len(y)):
        return to_polynomial(options, candidates, sparse_intercept, sparse_coef)
    scored: list[tuple[float, int]] = [
        (_cv_error(shrunk_pos, x, y, seed), 0),
        (_cv_error(shrunk_signed, x, y, seed), 1),
    ]
    # Past that, cross-validation undersells the pursuit near its recovery threshold (see fit_sparse): the shrunk
    # fit must then cross-validate under PURSUIT_MARGIN of its error, as the lasso must.
    scored.append((PURSUIT_MARGIN * sparse_cv if identifiable else sparse_cv, 2))
    _, winner = min(scored)
    if winner == 2:
        return to_polynomial(options, candidates, sparse_intercept, sparse_coef)
    intercept, coef = (shrunk_pos if winner == 0 else shrunk_signed)(x, y, seed)
    return to_polynomial(options, candidates, intercept, coef)


def _overdetermined(x: npt.NDArray[np.float64], intercept: float, coef: npt.NDArray[np.float64], samples: int) -> bool:
    """Whether an exact fit uses at least :data:`SPARE_EQUATIONS` fewer terms than there are samples, and every
    sample is checked by the others.

    A linear program's solution (a vertex) fitting ``n`` samples exactly has ``n`` non-zero terms unless the samples
    are consistent with a sparser model; with samples from a design that knows nothing of the truth, an exact fit
    with a few equations to spare is the data's evidence that the model is that sparse. A structured design breaks
    that: from all-off and each option alone, every model fits the one-option samples with its main effects alone,
    whatever its pairs. So each sample must also have leverage below 1 in the least-squares fit on the terms used
    (leaving it out, the others still determine the model); a sample with leverage 1 is fitted by construction.
    """
    scale = max(float(np.abs(coef).max(initial=0.0)), abs(intercept), 1e-300)
    support = np.flatnonzero(np.abs(coef) > TINY * scale)
    if support.size + 1 > samples - SPARE_EQUATIONS:
        return False
    design = np.column_stack([np.ones(samples), x[:, support]])
    q, _ = np.linalg.qr(design)
    leverage = (q * q).sum(axis=1)
    return bool(leverage.max(initial=0.0) < 1.0 - 1e-6)


def _shrunk(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], seed: int, *, mains: int, nonneg: bool
) -> tuple[float, npt.NDArray[np.float64]]:
    from arcus.runtime.learning.shrunk import shrunk_coefficients

    del seed
    return shrunk_coefficients(x, y, mains, nonneg=nonneg)


def fit_cart(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int = 0
) -> CartModel:
    """Fit scikit-learn's ``DecisionTreeRegressor`` with its defaults (``random_state=seed``)."""
    from sklearn.tree import DecisionTreeRegressor

    tree = DecisionTreeRegressor(random_state=seed).fit(bits(configs, len(options)), y).tree_
    return CartModel.from_sklearn(tree, options)


def _fit_stepwise(
    configs: npt.NDArray[np.int64],
    y: npt.NDArray[np.float64],
    options: tuple[str, ...],
    seed: int = 0,
    *,
    hierarchical: bool = True,
) -> PolynomialModel:
    # Imported here: statsmodels takes a second or two to import, and only stepwise needs it.
    from arcus.runtime.learning.stepwise import fit_stepwise

    return fit_stepwise(configs, y, options, seed, hierarchical=hierarchical)


def _fit_ensemble(
    configs: npt.NDArray[np.int64], y: npt.NDArray[np.float64], options: tuple[str, ...], seed: int = 0
) -> Predictor:
    from arcus.runtime.learning.ensemble import fit_ensemble

    return fit_ensemble(configs, y, options, seed)


LEARNERS: dict[str, Learner] = {
    "shrunk": Learner(
        "shrunk",
        fit_shrunk_or_sparse,
        "pairwise",
        "the shrunk polynomial (options alike, pairs alike, fitting every sample) or sparse's, by 5-fold CV",
        FRONT_SHARE,
    ),
    "sparse": Learner(
        "sparse",
        fit_sparse,
        "pairwise",
        "NNLS, non-negative basis pursuit or relaxed lasso by 5-fold CV; part of the budget on the learned front",
        FRONT_SHARE,
    ),
    "lasso": Learner("lasso", fit_lasso, "pairwise", "lasso (CV alpha) refitted by least squares"),
    "stepwise": Learner(
        "stepwise", _fit_stepwise, "random", "the paper's stepwise: F-tests at 0.05, a pair only after its options"
    ),
    "stepwise-flat": Learner(
        "stepwise-flat",
        partial(_fit_stepwise, hierarchical=False),
        "uniform",
        "stepwise with every pair a candidate from the first step (Arcus's earlier baseline)",
    ),
    "cart": Learner("cart", fit_cart, "random", "DecisionTreeRegressor with defaults"),
    "ensemble": Learner(
        "ensemble",
        _fit_ensemble,
        "uniform",
        "5-fold CV blend of the best 7 of polynomial, boosted trees, forests, Gaussian processes, networks (log)",
    ),
}


def default_learner(table: bool) -> str:
    """Return the default learner's name: ``ensemble`` for a measured table, ``shrunk`` for power and speed models."""
    return DEFAULT_TABLE_LEARNER if table else DEFAULT_LEARNER


def learner(name: str) -> Learner:
    """Return the learner called ``name``.

    Raises:
        InputError: when there is none.
    """
    if name not in LEARNERS:
        raise InputError("learn", "learner", f"unknown learner {name!r}; choose from {sorted(LEARNERS)}")
    return LEARNERS[name]
