"""Design matrices over binary options: configuration ids to 0/1 main effects and pairwise products."""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel, Term

__all__ = ["TermSet", "bits", "config_ids", "pairwise_terms", "to_polynomial"]

#: Coefficients smaller than this (relative to the largest) are rounding error and are dropped.
TINY = 1e-9


def bits(configs: npt.ArrayLike, n_options: int) -> npt.NDArray[np.float64]:
    """Return the ``(len(configs), n_options)`` 0/1 matrix of each configuration's options."""
    ids = np.asarray(configs, dtype=np.int64).reshape(-1)
    shifts = np.arange(n_options, dtype=np.int64)
    return ((ids[:, None] >> shifts[None, :]) & 1).astype(np.float64)


def config_ids(matrix: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Return the configuration id of each 0/1 row (the inverse of :func:`bits`)."""
    rows = np.asarray(matrix).astype(np.int64)
    return np.asarray((rows << np.arange(rows.shape[1], dtype=np.int64)).sum(axis=1), dtype=np.int64)


@dataclass(frozen=True, slots=True)
class TermSet:
    """Candidate terms of a performance-influence model: each a tuple of option indices (a monomial)."""

    n_options: int
    terms: tuple[tuple[int, ...], ...]

    def matrix(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the 0/1 design matrix, one column per term (no intercept column)."""
        b = bits(configs, self.n_options)
        out = np.ones((b.shape[0], len(self.terms)), dtype=np.float64)
        for k, term in enumerate(self.terms):
            for i in term:
                out[:, k] *= b[:, i]
        return out


def pairwise_terms(n_options: int, interactions: bool = True) -> TermSet:
    """Return every main effect and, when ``interactions``, every pair (mains first, then pairs in order)."""
    terms: list[tuple[int, ...]] = [(i,) for i in range(n_options)]
    if interactions:
        terms.extend(combinations(range(n_options), 2))
    return TermSet(n_options, tuple(terms))


def to_polynomial(
    options: tuple[str, ...], candidates: TermSet, intercept: float, coefs: npt.NDArray[np.float64]
) -> PolynomialModel:
    """Return a polynomial with one coefficient per candidate term, dropping those that are rounding error."""
    scale = max(float(np.abs(coefs).max(initial=0.0)), abs(intercept), 1.0)
    keep = np.flatnonzero(np.abs(coefs) > TINY * scale)
    terms = tuple(Term(candidates.terms[k], _snap(float(coefs[k]))) for k in keep)
    return PolynomialModel(options, _snap(intercept) if abs(intercept) > TINY * scale else 0.0, terms)


def _snap(value: float) -> float:
    """Round to 12 significant digits, so a coefficient recovered exactly reads as the truth's (0.5, not 0.5000…1)."""
    return float(f"{value:.12g}")
