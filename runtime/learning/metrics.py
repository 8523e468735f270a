"""How close a learned model is to the truth: rank correlation, relative error, and front quality.

Spearman and MAPE are over every configuration (or a seeded sample of 100,000 for spaces past 2^20). Values are
rounded to 9 decimals before ranking, so exact ties in the truth (options with a zero coefficient) are not
broken by rounding error in a prediction. MAPE skips configurations whose true value is zero (CP1's all-off
configuration draws 0 W). Front recall is the share of the true front's objective points (distinct
(energy, time) pairs) that some configuration on the learned front reaches, judged by the truth; the hypervolume
ratio is the area the learned front's configurations dominate (by their true objectives) over the area the true
front dominates, both up to a reference point 10 % of the true front's range past its worst energy and time;
and whether the learned front holds a configuration as cheap (energy per metre) and one as fast as the true
front's two ends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from arcus.runtime.learning.pareto import Front, nondominated, pareto_front
from arcus.runtime.learning.predictor import Predictor

__all__ = [
    "Accuracy",
    "FrontQuality",
    "RankedTruth",
    "evaluation_configs",
    "front_quality",
    "hypervolume",
    "mape",
    "mre",
    "ranks",
    "spearman",
]

SAMPLED = 100_000


def evaluation_configs(n_options: int, seed: int = 0) -> npt.NDArray[np.int64]:
    """Return every configuration id, or 100,000 drawn with ``seed`` for spaces past 2^20."""
    if n_options <= 20:
        return np.arange(2**n_options, dtype=np.int64)
    rng = np.random.default_rng(seed)
    return np.unique(rng.integers(0, 2**n_options, size=SAMPLED, dtype=np.int64))


def ranks(values: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Average ranks (ties share the mean of their positions, from 1), as ``scipy.stats.rankdata`` gives.

    One sort, then each value's tie group found by binary search among the distinct sorted values (about twice
    as fast as ``np.unique``'s inverse on 2^20 values); this module does not import scipy.stats, which takes
    longer to import than the 2^20-configuration ranking takes to run.
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        return np.zeros(0, dtype=np.float64)
    ordered = np.sort(x)
    first, average = _tie_groups(ordered)
    return np.asarray(average[np.searchsorted(ordered[first], x)], dtype=np.float64)


def _tie_groups(ordered: npt.NDArray[np.generic]) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """For sorted values (at least one): which begin a run of equal values, and each run's average rank from 1."""
    first = np.empty(ordered.size, dtype=np.bool_)
    first[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    return first, starts + (np.diff(np.append(starts, ordered.size)) + 1) / 2.0


#: Decimals kept before ranking (see the module's docstring).
DECIMALS = 9


def _rounded_ranks(values: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """:func:`ranks` of ``np.round(values, DECIMALS)``, by one integer sort where the values allow.

    The rounded values are the integers ``rint(values * 10**DECIMALS)`` (what ``np.round`` computes before it
    divides), so each is packed above its index in one int64 and one sort orders the values and carries their
    positions: no binary search of 2^20 scattered values (:func:`ranks`' costliest step, 0.4 s where every value
    differs, as a learned model's predictions do), about 0.1 s in all. :func:`ranks` stays the fallback for values
    too large to pack.
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    n = x.size
    index_bits = max(1, (n - 1).bit_length())
    with np.errstate(over="ignore", invalid="ignore"):
        scaled = np.rint(x * 10.0**DECIMALS)
    if n == 0 or not np.isfinite(scaled).all():
        return ranks(np.round(x, DECIMALS))
    low = float(scaled.min())
    if float(scaled.max()) - low >= 2.0 ** (62 - index_bits):
        return ranks(np.round(x, DECIMALS))
    keys = ((scaled - low).astype(np.int64) << index_bits) | np.arange(n, dtype=np.int64)
    keys.sort()
    first, average = _tie_groups(keys >> index_bits)
    out = np.empty(n, dtype=np.float64)
    out[keys & ((1 << index_bits) - 1)] = average[np.cumsum(first) - 1]
    return out


def _pearson(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> float:
    a = a - a.mean()
    b = b - b.mean()
    return float((a @ b) / np.sqrt((a @ a) * (b @ b)))


def spearman(truth: npt.ArrayLike, pred: npt.ArrayLike) -> float:
    """Spearman's rank correlation, 1.0 when both are constant and equal, 0.0 when only one is constant."""
    t = np.asarray(truth, dtype=np.float64)
    return _rank_correlation(np.asarray(np.round(t, DECIMALS), dtype=np.float64), lambda: _rounded_ranks(t), pred)


def _rank_correlation(
    rounded: npt.NDArray[np.float64], truth_ranks: Callable[[], npt.NDArray[np.float64]], pred: npt.ArrayLike
) -> float:
    """Spearman of a truth (its rounded values; its ranks, asked for only when needed) and ``pred``."""
    raw = np.asarray(pred, dtype=np.float64)
    p = np.round(raw, DECIMALS)
    if np.array_equal(rounded, p):
        return 1.0  # the same rounded values rank the same (a model learned exactly): no sort
    if np.ptp(rounded) == 0 or np.ptp(p) == 0:
        return 0.0
    return _pearson(truth_ranks(), _rounded_ranks(raw))


class RankedTruth:
    """A truth's ranks, computed once, for the Spearman correlation of many predictions with it."""

    def __init__(self, truth: npt.ArrayLike) -> None:
        self.values = np.asarray(np.round(np.asarray(truth, dtype=np.float64), DECIMALS), dtype=np.float64)
        self._ranks = _rounded_ranks(np.asarray(truth, dtype=np.float64))

    def spearman(self, pred: npt.ArrayLike) -> float:
        """Equal to :func:`spearman` of the truth and ``pred``."""
        return _rank_correlation(self.values, lambda: self._ranks, pred)


def mape(truth: npt.ArrayLike, pred: npt.ArrayLike) -> float:
    """Mean absolute percentage error over configurations whose true value is not zero."""
    t = np.asarray(truth, dtype=np.float64)
    p = np.asarray(pred, dtype=np.float64)
    nz = np.abs(t) > 1e-12
    return float(np.mean(np.abs(p[nz] - t[nz]) / np.abs(t[nz])) * 100.0) if nz.any() else 0.0


mre = mape
"""DeepPerf's mean relative error is the same quantity."""


@dataclass(frozen=True, slots=True)
class Accuracy:
    """One model against its truth."""

    spearman: float
    mape: float

    @classmethod
    def of(cls, truth: Predictor, learned: Predictor, configs: npt.NDArray[np.int64]) -> Accuracy:
        """Compare ``learned`` with ``truth`` on ``configs``."""
        t = truth.predict(configs)
        p = learned.predict(configs)
        return cls(spearman(t, p), mape(t, p))


def hypervolume(a: npt.ArrayLike, b: npt.ArrayLike, ref: tuple[float, float]) -> float:
    """Area weakly dominated by the points (both objectives minimised) inside the box up to ``ref``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    inside = (a < ref[0]) & (b < ref[1])
    a, b = a[inside], b[inside]
    if a.size == 0:
        return 0.0
    keep = nondominated(a, b)
    a, b = a[keep], b[keep]
    order = np.lexsort((b, a))
    a, b = a[order], b[order]
    widths = np.diff(np.concatenate([a, [ref[0]]]))
    return float(np.sum(widths * (ref[1] - b)))


def _beyond(values: npt.NDArray[np.float64]) -> float:
    """A reference value 10 % of the front's range past its worst point (10 % of the value for one point)."""
    hi, lo = float(values.max()), float(values.min())
    return hi + 0.1 * ((hi - lo) or abs(hi) or 1.0)


@dataclass(frozen=True, slots=True)
class FrontQuality:
    """The learned front judged by the truth."""

    recall: float
    hypervolume_ratio: float
    true_size: int
    learned_size: int
    #: Some learned-front configuration reaches the true front's lowest energy per metre (the cheapest end).
    cheapest_found: bool = False
    #: Some learned-front configuration reaches the true front's lowest time per metre (the fastest end).
    fastest_found: bool = False


def front_quality(
    true_power: Predictor, true_speed: Predictor, learned: Front, true_front: Front | None = None
) -> FrontQuality:
    """Compare a learned front with the true front (computed unless given)."""
    truth = true_front if true_front is not None else pareto_front(true_power, true_speed)
    te, tt = truth.energy_per_m, truth.time_per_m
    lp = true_power.predict(learned.configs)
    lv = true_speed.predict(learned.configs)
    ok = lv > 0
    le, lt = lp[ok] / lv[ok], 1.0 / lv[ok]
    true_points = {tuple(row) for row in np.round(np.column_stack([te, tt]), 9).tolist()}
    got = {tuple(row) for row in np.round(np.column_stack([le, lt]), 9).tolist()}
    hits = len(true_points & got)
    ref = (_beyond(te), _beyond(tt))
    hv_true = hypervolume(te, tt, ref)
    hv_learned = hypervolume(le, lt, ref)
    cheapest = bool(le.size) and round(float(le.min()), 9) <= round(float(te.min()), 9)
    fastest = bool(lt.size) and round(float(lt.min()), 9) <= round(float(tt.min()), 9)
    return FrontQuality(
        hits / len(true_points),
        hv_learned / hv_true if hv_true > 0 else 1.0,
        int(truth.configs.size),
        int(learned.configs.size),
        cheapest,
        fastest,
    )
