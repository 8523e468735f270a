"""A model's value on every configuration at once: the subset-sum (zeta) transform for polynomials.

A polynomial over binary options is a sum over the subsets ``T`` of the options that are on of a coefficient
``c[T]``, so its values over all ``2 ** n`` configurations are the subset-sum transform of the coefficient
vector: ``n`` vectorised passes, about 20 ms for 2^20 configurations, whatever the number of terms. Sums and exp
forms are evaluated part by part, so a log-scale polynomial costs the same; a tree fills the configurations of each
leaf at once (about 7 ms for 2^20, 40x faster than walking every configuration down it).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.learning.predictor import CartModel, ExpModel, Predictor, SumModel, predictor_options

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
    if isinstance(model, CartModel):
        return _tree_values(model, n)
    if not isinstance(model, PolynomialModel):
        return model.predict(np.arange(2**n, dtype=np.int64))
    used = sorted({i for term in model.terms for i in term.indices})
    position = {option: k for k, option in enumerate(used)}
    m = len(used)
    coef = np.zeros(2**m, dtype=np.float64)
    coef[0] = model.intercept
    for term in model.terms:
        mask = 0
        for i in term.indices:
            mask |= 1 << position[i]
        coef[mask] += term.coef
    for k in range(m):
        view = coef.reshape(-1, 2, 2**k)
        view[:, 1, :] += view[:, 0, :]
    if m == n:
        return coef
    # An option no term uses leaves every value as it is: the transform runs over the used options alone (a speed
    # model uses a handful of CP1's 20) and is spread over the others. Axis ``n - 1 - i`` of the 2 x ... x 2 view
    # of the space is option i's bit, and the used options keep their order.
    shape = tuple(2 if n - 1 - axis in position else 1 for axis in range(n))
    out = np.empty(2**n, dtype=np.float64)
    out.reshape((2,) * n)[...] = coef.reshape(shape)
    return out


def _tree_values(tree: CartModel, n: int) -> npt.NDArray[np.float64]:
    """A tree's value on every configuration: each leaf fills the sub-cube its path fixes (one write per id).

    The ``2 ** n`` values are viewed as an ``n``-dimensional 2 x ... x 2 array whose axis ``n - 1 - i`` is option
    ``i``'s bit, so the configurations reaching a leaf are one strided view.
    """
    out = np.empty(2**n, dtype=np.float64)
    cube = out.reshape((2,) * n) if n else out.reshape(())
    stack: list[tuple[int, dict[int, int]]] = [(0, {})]
    while stack:
        node, fixed = stack.pop()
        if tree.left[node] == -1:
            index = tuple(fixed.get(n - 1 - axis, slice(None)) for axis in range(n))
            cube[index] = tree.value[node]
            continue
        f = tree.feature[node]
        stack.append((tree.left[node], {**fixed, f: 0}))
        stack.append((tree.right[node], {**fixed, f: 1}))
    return out
