"""A model's value on every configuration at once: the subset-sum (zeta) transform for polynomials.

A polynomial over binary options is a sum over the subsets ``T`` of the options that are on of a coefficient
``c[T]``, so its values over all ``2 ** n`` configurations are the subset-sum transform of the coefficient
vector: ``n`` vectorised passes, about 20 ms for 2^20 configurations, whatever the number of terms. Sums and exp
forms are evaluated part by part, so a log-scale polynomial costs the same.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from runtime.domain.power import PolynomialModel
from runtime.learning.predictor import ExpModel, Predictor, SumModel, predictor_options

__all__ = ["FAST_LIMIT", "space_values"]

#: Largest option count evaluated over the whole space.
FAST_LIMIT = 24


def space_values(model: Predictor) -> npt.NDArray[np.float64]:
    """Return the model's value for every configuration id ``0 .. 2 ** n - 1`` (n at most 24)."""
    n = len(predictor_options(model))
    if n > FAST_LIMIT:
        raise ValueError(f"{n} options are too many to enumerate")
    if isinstance(model, ExpModel):
        return np.exp(space_values(model.inner))
    if isinstance(model, SumModel):
        out = np.full(2**n, model.offset, dtype=np.float64)
        for w, part in zip(model.weights, model.parts, strict=True):
            out += w * space_values(part)
        return out
    if not isinstance(model, PolynomialModel):
        return model.predict(np.arange(2**n, dtype=np.int64))
    coef = np.zeros(2**n, dtype=np.float64)
    coef[0] = model.intercept
    for term in model.terms:
        mask = 0
        for i in term.indices:
            mask |= 1 << i
        coef[mask] += term.coef
    for i in range(n):
        view = coef.reshape(-1, 2, 2**i)
        view[:, 1, :] += view[:, 0, :]
    return coef
