"""Which configurations to measure within a budget: uniform random, or a design that covers options and pairs.

Every sampler returns distinct configuration ids and, but for ``random``, for a budget of at least 2, starts with
the all-off and all-on configurations (a budget of 2 is exactly those two). ``random`` draws every configuration
uniformly at random (the paper's sample); ``uniform`` fills the rest uniformly at random;
``pairwise`` fills it greedily so that every option, and every pair of options, sees each of its value
combinations (00, 01, 10, 11) as evenly as possible — a covering array that keeps balancing once it covers.
``designed`` measures, after the extremes, each option alone (Siegmund et al.'s option-wise sampling: with the
all-off configuration these pin every main effect, since a pair needs two options on), then each option alone off
(all-on against all-but-one measures the sum of the option's interactions), then goes on as ``pairwise``.
``ioptimal`` starts with the extremes and then greedily adds the candidate that most lowers the average prediction
variance over the space of a pairwise model under a Gaussian prior on its coefficients (an I-optimal sequential
design; :func:`ioptimal_sample`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from arcus.runtime.errors import InputError
from arcus.runtime.learning.features import bits

__all__ = [
    "SAMPLERS",
    "Sampler",
    "designed_sample",
    "ioptimal_sample",
    "pairwise_sample",
    "random_sample",
    "sample",
    "structured_configs",
    "uniform_sample",
]

#: ``(population or None for the full space, n_options, budget, rng) -> ids``
Sampler = Callable[[npt.NDArray[np.int64] | None, int, int, np.random.Generator], npt.NDArray[np.int64]]


def _extremes(population: npt.NDArray[np.int64] | None, n_options: int) -> list[int]:
    """All-off then all-on, or for a table the rows with the fewest and most options on."""
    if population is None:
        return [0, 2**n_options - 1]
    counts = bits(population, n_options).sum(axis=1)
    lo = int(population[int(np.argmin(counts))])
    hi = int(population[int(np.argmax(counts))])
    return [lo] if lo == hi else [lo, hi]


def _draw_distinct(
    population: npt.NDArray[np.int64] | None,
    n_options: int,
    k: int,
    taken: set[int],
    rng: np.random.Generator,
) -> npt.NDArray[np.int64]:
    """Draw up to ``k`` distinct ids not in ``taken`` (fewer only when the space runs out)."""
    if population is not None:
        pool = np.asarray([c for c in population.tolist() if c not in taken], dtype=np.int64)
        return rng.permutation(pool)[:k]
    space = 2**n_options
    free = space - len(taken)
    k = min(k, free)
    if k > space // 4:
        pool = np.setdiff1d(np.arange(space, dtype=np.int64), np.fromiter(taken, dtype=np.int64))
        return rng.permutation(pool)[:k]
    out: list[int] = []
    seen = set(taken)
    while len(out) < k:
        for c in rng.integers(0, space, size=2 * (k - len(out)) + 8, dtype=np.int64).tolist():
            if c not in seen:
                seen.add(c)
                out.append(c)
                if len(out) == k:
                    break
    return np.asarray(out, dtype=np.int64)


def uniform_sample(
    population: npt.NDArray[np.int64] | None, n_options: int, budget: int, rng: np.random.Generator
) -> npt.NDArray[np.int64]:
    """All-off, all-on, then distinct configurations drawn uniformly at random."""
    first = _extremes(population, n_options)[:budget]
    rest = _draw_distinct(population, n_options, budget - len(first), set(first), rng)
    return np.concatenate([np.asarray(first, dtype=np.int64), rest])


def random_sample(
    population: npt.NDArray[np.int64] | None, n_options: int, budget: int, rng: np.random.Generator
) -> npt.NDArray[np.int64]:
    """Distinct configurations drawn uniformly at random, the extremes not forced in: the paper's sample.

    The paper's stepwise baseline sampled at random. Forcing in all-on (every one of the 190 pairs on, a point of
    high leverage) costs that stepwise about 0.02 of median Spearman on CP1's hard models at 100 samples
    (``docs/learning.md``).
    """
    return _draw_distinct(population, n_options, budget, set(), rng)


def pairwise_sample(
    population: npt.NDArray[np.int64] | None,
    n_options: int,
    budget: int,
    rng: np.random.Generator,
    candidates: int = 64,
    *,
    first: list[int] | None = None,
) -> npt.NDArray[np.int64]:
    """All-off, all-on (or ``first``), then greedily the candidate that best evens out option-pair combinations.

    Each step draws ``candidates`` random unmeasured configurations and keeps the one whose pair combinations
    (for every pair i < j, the value of ``2 * x_i + x_j``) have been seen least so far, scoring a combination seen
    ``c`` times as ``1 / (1 + c)``; single options are scored the same way. Ties go to the first candidate drawn.
    """
    chosen = (first if first is not None else _extremes(population, n_options))[:budget]
    iu, ju = np.triu_indices(n_options, k=1)
    pair_counts = np.zeros((len(iu), 4), dtype=np.float64)
    main_counts = np.zeros((n_options, 2), dtype=np.float64)
    cols_p = np.arange(len(iu))
    cols_m = np.arange(n_options)

    def add(config: int) -> None:
        b = bits([config], n_options)[0].astype(np.int64)
        pair_counts[cols_p, 2 * b[iu] + b[ju]] += 1
        main_counts[cols_m, b] += 1

    def score(cand: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        b = bits(cand, n_options).astype(np.int64)
        combo = 2 * b[:, iu] + b[:, ju]
        out = (1.0 / (1.0 + pair_counts[cols_p[None, :], combo])).sum(axis=1)
        return np.asarray(out + (1.0 / (1.0 + main_counts[cols_m[None, :], b])).sum(axis=1), dtype=np.float64)

    return _greedy(population, n_options, budget, rng, candidates, chosen=chosen, score=score, add=add)


def _greedy(
    population: npt.NDArray[np.int64] | None,
    n_options: int,
    budget: int,
    rng: np.random.Generator,
    candidates: int,
    *,
    chosen: list[int],
    score: Callable[[npt.NDArray[np.int64]], npt.NDArray[np.float64]],
    add: Callable[[int], None],
) -> npt.NDArray[np.int64]:
    """The greedy designs' loop: ``add`` each of ``chosen``, then until the budget is spent draw ``candidates``
    unmeasured configurations, keep the best by ``score`` (ties to the first drawn) and ``add`` it."""
    taken = set(chosen)
    for c in chosen:
        add(c)
    while len(chosen) < budget:
        cand = _draw_distinct(population, n_options, candidates, taken, rng)
        if cand.size == 0:
            break
        best = int(cand[int(np.argmax(score(cand)))])
        chosen.append(best)
        taken.add(best)
        add(best)
    return np.asarray(chosen, dtype=np.int64)


def structured_configs(n_options: int) -> list[int]:
    """All-off, all-on, each option alone on, each option alone off: the fixed start of the ``designed`` sample."""
    full = 2**n_options - 1
    alone = [1 << i for i in range(n_options)]
    others = [full ^ (1 << i) for i in range(n_options)]
    out: list[int] = []
    for c in [0, full, *alone, *others]:
        if c not in out:
            out.append(c)
    return out


def designed_sample(
    population: npt.NDArray[np.int64] | None, n_options: int, budget: int, rng: np.random.Generator
) -> npt.NDArray[np.int64]:
    """The extremes, each option alone on, each alone off (as the budget allows), then the pairwise design.

    A measured table may lack those configurations, so there the sample is the pairwise one.
    """
    if population is not None:
        return pairwise_sample(population, n_options, budget, rng)
    return pairwise_sample(None, n_options, budget, rng, first=structured_configs(n_options))


#: Candidates scored per step by :func:`ioptimal_sample`.
IOPTIMAL_CANDIDATES = 64
#: The prior's variance along the intercept, the options' common mean and the pairs' common mean, relative to one
#: coefficient's deviation (the shrunk fit estimates those three directions from the data: nearly unknown a priori).
COMMON_VARIANCE = 100.0
#: The share of the average prediction variance :func:`ioptimal_sample` takes over configurations with few
#: options on (each on with probability :data:`SPARSE_ON`), where energy/time fronts lie: a power draw only adds,
#: so a front configuration has only options that change the speed on.
SPARSE_WEIGHT = 0.5
SPARSE_ON = 0.25


def _pair_features(b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rows ``[1, x_1..x_n, x_i * x_j for i < j]`` of 0/1 option rows ``b``."""
    iu, ju = np.triu_indices(b.shape[1], k=1)
    return np.column_stack([np.ones(len(b)), b, b[:, iu] * b[:, ju]])


def _moments(n_options: int, on: float = 0.5) -> npt.NDArray[np.float64]:
    """``E[f(x) f(x)^T]`` of the pairwise features over random configurations with each option on w.p. ``on``.

    A product of features is the product of the distinct options in their union, so each entry is
    ``on ** |union|`` (``2 ** -|union|`` for uniform configurations).
    """
    iu, ju = np.triu_indices(n_options, k=1)
    members = np.zeros((1 + n_options + len(iu), n_options))
    members[1 + np.arange(n_options), np.arange(n_options)] = 1.0
    rows = 1 + n_options + np.arange(len(iu))
    members[rows, iu] = 1.0
    members[rows, ju] = 1.0
    sizes = members.sum(axis=1)
    return np.asarray(on ** (sizes[:, None] + sizes[None, :] - members @ members.T), dtype=np.float64)


def ioptimal_sample(
    population: npt.NDArray[np.int64] | None,
    n_options: int,
    budget: int,
    rng: np.random.Generator,
    candidates: int = IOPTIMAL_CANDIDATES,
) -> npt.NDArray[np.int64]:
    """All-off, all-on, then greedily the candidate that most lowers the average prediction variance.

    The model is the pairwise polynomial (intercept, options, pairs) under the prior the shrunk fit assumes: each
    option's and each pair's coefficient deviates from a common mean independently with the same variance, and the
    two means and the intercept are nearly unknown (:data:`COMMON_VARIANCE`). Measurements are exact, so measuring
    ``x`` removes the prior's variance along ``Sigma x``; the candidate kept is the one whose removal lowers the
    prediction variance averaged over the space the most, ``(x' Sigma M Sigma x) / (x' Sigma x)`` with ``M`` the
    features' second moments over uniform configurations (over the population for a table). Each step scores
    ``candidates`` random unmeasured configurations; ties go to the first drawn. Runs on one BLAS thread: the
    matrices are small, and on a busy machine threads made it 15 times slower (the same sample either way).
    """
    from arcus.runtime.learning.threads import single_threaded

    with single_threaded():
        return _ioptimal(population, n_options, budget, rng, candidates)


def _ioptimal(
    population: npt.NDArray[np.int64] | None,
    n_options: int,
    budget: int,
    rng: np.random.Generator,
    candidates: int,
) -> npt.NDArray[np.int64]:
    chosen = _extremes(population, n_options)[:budget]
    pairs = n_options * (n_options - 1) // 2
    size = 1 + n_options + pairs
    if population is None:
        moments = (1.0 - SPARSE_WEIGHT) * _moments(n_options) + SPARSE_WEIGHT * _moments(n_options, SPARSE_ON)
    else:
        rows = population if len(population) <= 4096 else rng.choice(population, 4096, replace=False)
        feats = _pair_features(bits(rows, n_options).astype(np.float64))
        moments = feats.T @ feats / len(feats)
    sigma = np.eye(size)
    sigma[0, 0] = 0.0
    common = np.zeros((3, size))
    common[0, 0] = 1.0
    common[1, 1 : 1 + n_options] = 1.0 / np.sqrt(n_options)
    if pairs:
        common[2, 1 + n_options :] = 1.0 / np.sqrt(pairs)
    sigma += COMMON_VARIANCE * common.T @ common

    def measure(config: int) -> None:
        nonlocal sigma
        x = _pair_features(bits([config], n_options).astype(np.float64))[0]
        sx = sigma @ x
        variance = float(x @ sx)
        if variance > 1e-12:
            sigma = sigma - np.outer(sx, sx) / variance

    def gain(cand: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        feats = _pair_features(bits(cand, n_options).astype(np.float64))
        spread = feats @ sigma
        out = np.sum((spread @ moments) * spread, axis=1) / np.maximum(np.sum(spread * feats, axis=1), 1e-12)
        return np.asarray(out, dtype=np.float64)

    return _greedy(population, n_options, budget, rng, candidates, chosen=chosen, score=gain, add=measure)


SAMPLERS: dict[str, Sampler] = {
    "uniform": uniform_sample,
    "random": random_sample,
    "pairwise": pairwise_sample,
    "designed": designed_sample,
    "ioptimal": ioptimal_sample,
}


def sample(
    name: str,
    n_options: int,
    budget: int,
    seed: int,
    population: npt.NDArray[np.int64] | None = None,
) -> npt.NDArray[np.int64]:
    """Return ``budget`` distinct configuration ids chosen by sampler ``name``, deterministic for ``seed``.

    Args:
        name: ``uniform``, ``random``, ``pairwise``, ``designed`` or ``ioptimal``.
        n_options: the number of options.
        budget: how many configurations to choose.
        seed: seeds the choice.
        population: the ids to choose among (a measured table); None for the whole space.

    Raises:
        InputError: on an unknown sampler or a budget larger than the population.
    """
    if name not in SAMPLERS:
        raise InputError("learn", "sampler", f"unknown sampler {name!r}; choose from {sorted(SAMPLERS)}")
    size = 2**n_options if population is None else len(population)
    if not 1 <= budget <= size:
        raise InputError("learn", "budget", f"must be from 1 to {size:,}, got {budget:,}")
    return SAMPLERS[name](population, n_options, budget, np.random.default_rng(seed))
