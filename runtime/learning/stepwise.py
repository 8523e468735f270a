"""Stepwise regression as the paper states it: forward selection and backward elimination by F-test p-value.

Candidates are every option and (by default) every pair of options. Starting from the intercept alone:

1. while some candidate outside the model would enter with an F-test p-value below ``p_enter``, add the one with
   the smallest p-value; with ``hierarchical`` (the paper's recipe, the default of :func:`fit_stepwise`) a pair is
   a candidate only once both of its options are in the model;
2. if some term in the model has a p-value above ``p_remove``, remove the one with the largest and go back to 1;
3. otherwise stop: neither step changes the model.

The p-values are statsmodels': ``OLSResults.compare_f_test`` for a term entering and ``OLSResults.pvalues`` (the
partial F-test of one term, equal to its t-test) for a term leaving. Choosing *which* candidate to try uses the
same partial F statistic computed for all candidates at once with one projection, so each step costs one OLS fit
rather than one per candidate. Ties go to the lower candidate index (mains first, then pairs in order), so the
result is a pure function of the samples.

With fewer samples than candidates the model stops growing when one more term would leave no residual degree of
freedom, candidates that the samples cannot tell apart from the current model are skipped, and selection stops
once the model fits the samples to rounding error (noise-free measurements).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import statsmodels.api as sm

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.errors import InputError
from arcus.runtime.learning.features import TermSet, pairwise_terms, to_polynomial

__all__ = ["Step", "StepwiseResult", "fit_stepwise", "stepwise_select", "term_parents"]

#: Relative residual below which the samples count as fitted exactly (noise-free data).
EXACT_FIT = 1e-12
#: Relative squared norm below which a candidate is indistinguishable from the current model on these samples.
COLLINEAR = 1e-9


@dataclass(frozen=True, slots=True)
class Step:
    """One change to the model: ``action`` is ``"add"`` or ``"remove"``, ``term`` an index into the candidates."""

    action: str
    term: int
    p_value: float


@dataclass(frozen=True, slots=True)
class StepwiseResult:
    """The selected candidate indices (in the order they stand), their coefficients, and every step taken."""

    selected: tuple[int, ...]
    intercept: float
    coefs: tuple[float, ...]
    steps: tuple[Step, ...]


def term_parents(candidates: TermSet) -> tuple[tuple[int, ...], ...]:
    """For each candidate term, the indices of its one-option terms (none for a main effect): the hierarchy."""
    mains = {term[0]: k for k, term in enumerate(candidates.terms) if len(term) == 1}
    return tuple(tuple(mains[i] for i in term if i in mains) if len(term) > 1 else () for term in candidates.terms)


def _ols(y: npt.NDArray[np.float64], x: npt.NDArray[np.float64]) -> sm.regression.linear_model.RegressionResults:
    with np.errstate(all="ignore"):
        # QR is exact for the full-rank designs stepwise builds (collinear candidates never enter).
        return sm.OLS(y, x).fit(method="qr")


class _Fits:
    """The statsmodels fits of the last few models, so a step never refits the model it starts from."""

    def __init__(self, x_all: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> None:
        self._x, self._y = x_all, y
        self._cache: OrderedDict[tuple[int, ...], sm.regression.linear_model.RegressionResults] = OrderedDict()

    def __call__(self, selected: list[int]) -> sm.regression.linear_model.RegressionResults:
        key = tuple(selected)
        if key not in self._cache:
            self._cache[key] = _ols(self._y, _design(self._x, selected))
            while len(self._cache) > 4:
                self._cache.popitem(last=False)
        return self._cache[key]


def _design(x_all: npt.NDArray[np.float64], selected: list[int]) -> npt.NDArray[np.float64]:
    return np.column_stack([np.ones(x_all.shape[0]), x_all[:, selected]])


def _eligible(n_candidates: int, selected: list[int], parents: tuple[tuple[int, ...], ...] | None) -> list[int]:
    """The candidates outside the model that may enter: every one, or (with ``parents``) those whose parents are in."""
    inside = set(selected)
    return [
        k
        for k in range(n_candidates)
        if k not in inside and (parents is None or all(parent in inside for parent in parents[k]))
    ]


def _best_entry(
    x_all: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    selected: list[int],
    tss: float,
    fits: _Fits,
    *,
    parents: tuple[tuple[int, ...], ...] | None = None,
) -> tuple[int, float] | None:
    """Return the candidate with the largest partial F and its statsmodels p-value, or None if none can enter."""
    n = len(y)
    df_new = n - len(selected) - 2
    if df_new < 1:
        return None
    base = _design(x_all, selected)
    q, _ = np.linalg.qr(base)
    resid = y - q @ (q.T @ y)
    ssr = float(resid @ resid)
    if ssr <= EXACT_FIT * tss:
        return None
    outside = np.asarray(_eligible(x_all.shape[1], selected, parents), dtype=np.int64)
    if outside.size == 0:
        return None
    cand = x_all[:, outside]
    perp = cand - q @ (q.T @ cand)
    norms = (perp * perp).sum(axis=0)
    usable = norms > COLLINEAR * np.maximum((cand * cand).sum(axis=0), 1.0)
    if not usable.any():
        return None
    with np.errstate(all="ignore"):
        gain = np.where(usable, (resid @ perp) ** 2 / np.where(usable, norms, 1.0), -1.0)
    best = int(outside[int(np.argmax(gain))])
    if ssr - float(gain.max()) <= EXACT_FIT * tss:
        return best, 0.0
    with np.errstate(all="ignore"):
        _, p_value, _ = fits([*selected, best]).compare_f_test(fits(selected))
    return best, float(p_value) if np.isfinite(p_value) else 1.0


def stepwise_select(
    x_all: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    p_enter: float = 0.05,
    p_remove: float = 0.05,
    max_steps: int | None = None,
    *,
    parents: tuple[tuple[int, ...], ...] | None = None,
    keep_parents: bool = False,
) -> StepwiseResult:
    """Run stepwise selection over the columns of ``x_all`` (an intercept is always in the model).

    Args:
        x_all: one column per candidate term.
        y: the measurements.
        p_enter: a candidate enters when its F-test p-value is below this.
        p_remove: a term leaves when its p-value is above this (at least ``p_enter``, or the steps could cycle).
        max_steps: a bound on changes (default: ten per candidate); a model seen before also ends the search.
        parents: for each candidate, the candidates that must be in the model before it may enter (the paper's
            hierarchy: a pair's two options); None lets every candidate enter at any time. A term may leave
            whatever stays in the model (exit is by p-value alone, as the recipe states) unless ``keep_parents``.
        keep_parents: with ``parents``, a term stays while a term it is a parent of is in the model (the hierarchy
            kept on exit too, as hierarchical stepwise tools such as MATLAB's ``stepwiselm`` do).

    Raises:
        InputError: when the thresholds are outside (0, 1) or ``p_remove < p_enter``.
    """
    if not (0.0 < p_enter < 1.0 and 0.0 < p_remove < 1.0):
        raise InputError("stepwise", "p_enter", "entry and exit thresholds must be in (0, 1)")
    if p_remove < p_enter:
        raise InputError("stepwise", "p_remove", f"exit threshold {p_remove} is below entry {p_enter}")
    if parents is not None and len(parents) != x_all.shape[1]:
        raise InputError("stepwise", "parents", f"{len(parents)} parent lists for {x_all.shape[1]} candidates")
    y = np.asarray(y, dtype=np.float64)
    tss = float(((y - y.mean()) ** 2).sum()) or 1.0
    limit = max_steps if max_steps is not None else 10 * max(x_all.shape[1], 1)
    selected: list[int] = []
    steps: list[Step] = []
    seen: set[frozenset[int]] = {frozenset()}
    fits = _Fits(x_all, y)
    while len(steps) < limit:
        entry = _best_entry(x_all, y, selected, tss, fits, parents=parents)
        if entry is not None and entry[1] < p_enter:
            selected.append(entry[0])
            steps.append(Step("add", entry[0], entry[1]))
            state = frozenset(selected)
            if state in seen:
                break
            seen.add(state)
            continue
        if not selected:
            break
        fit = fits(selected)
        pvalues = np.nan_to_num(np.asarray(fit.pvalues[1:], dtype=np.float64), nan=1.0)
        if keep_parents and parents is not None:
            # A term that is an option of a pair in the model stays while the pair does.
            held = {parent for k in selected for parent in parents[k]}
            pvalues = np.where([k in held for k in selected], -1.0, pvalues)
        worst = int(np.argmax(pvalues))
        if pvalues[worst] <= p_remove:
            break
        steps.append(Step("remove", selected[worst], float(pvalues[worst])))
        del selected[worst]
        state = frozenset(selected)
        if state in seen:
            break
        seen.add(state)
    fit = fits(selected)
    params = np.asarray(fit.params, dtype=np.float64)
    return StepwiseResult(tuple(selected), float(params[0]), tuple(float(c) for c in params[1:]), tuple(steps))


def fit_stepwise(
    configs: npt.NDArray[np.int64],
    y: npt.NDArray[np.float64],
    options: tuple[str, ...],
    seed: int = 0,
    *,
    p_enter: float = 0.05,
    p_remove: float = 0.05,
    interactions: bool = True,
    hierarchical: bool = True,
) -> PolynomialModel:
    """Learn a polynomial by stepwise regression over options and pairs (``seed`` is unused: it is exact).

    ``hierarchical`` (the paper's recipe) lets a pair enter only once both its options are in the model; without
    it every pair competes with the options from the first step (Arcus's earlier, weaker baseline).
    """
    del seed
    candidates = pairwise_terms(len(options), interactions)
    parents = term_parents(candidates) if hierarchical else None
    result = stepwise_select(candidates.matrix(configs), y, p_enter, p_remove, parents=parents)
    coefs = np.zeros(len(candidates.terms))
    coefs[list(result.selected)] = result.coefs
    return to_polynomial(options, candidates, result.intercept, coefs)
