"""The one interface every learned model offers, and its JSON forms.

The Pareto step, the evaluator and the planner use models only through :class:`Predictor`:
``predict(config_ids) -> np.ndarray``. Two forms implement it:

- :class:`~arcus.runtime.domain.power.PolynomialModel`, Arcus's JSON model form (truths and polynomial learners), and
- :class:`CartModel`, a regression tree (``{"kind": "cart", "options": [...], "tree": {...}}``),

and two that combine models, so ensembles and fits on a log scale have a file form too:

- :class:`SumModel`, ``offset + sum(weight * part)`` (``{"kind": "sum", "options", "offset", "parts":
  [{"weight", "model"}, ...]}``): a boosted or bagged ensemble of trees, or a blend of learners, and
- :class:`ExpModel`, ``exp(inner)`` (``{"kind": "exp", "model": M}``): a model fitted to the logarithm of the
  measurements,

and, in :mod:`arcus.runtime.learning.dense`, :class:`~arcus.runtime.learning.dense.KernelModel`, a Gaussian-process
posterior mean over its training configurations (``{"kind": "kernel", ...}``), and
:class:`~arcus.runtime.learning.dense.NetworkModel`, a feed-forward neural network (``{"kind": "network", ...}``).

``arcus learn`` writes a *bundle* (:mod:`arcus.runtime.learning.bundle`): ``{"kind": "arcus-learned", "learner":
..., "models": {"power": M, "speed": M}}`` where each ``M`` is one of these forms, so
``PolynomialModel.from_json(bundle["models"]["power"])`` reads a polynomial learner's output with the same reader as
a truth.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.errors import InputError
from arcus.runtime.learning.dense import KernelModel, NetworkModel
from arcus.runtime.learning.fields import read_finite, read_options

__all__ = [
    "CartModel",
    "ExpModel",
    "Model",
    "Predictor",
    "SumModel",
    "predictor_from_json",
    "predictor_options",
    "predictor_to_json",
    "used_options",
]


@runtime_checkable
class Predictor(Protocol):
    """Anything that gives a value for each configuration id (a bitmask over its options)."""

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return one value per configuration id."""
        ...


@dataclass(frozen=True, slots=True)
class CartModel:
    """A regression tree over binary options, stored as scikit-learn's flat node arrays.

    Node ``k`` is a leaf when ``left[k] == -1``; otherwise configurations with option ``feature[k]`` off go to
    ``left[k]`` and those with it on to ``right[k]``.
    """

    options: tuple[str, ...]
    feature: tuple[int, ...]
    left: tuple[int, ...]
    right: tuple[int, ...]
    value: tuple[float, ...]

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the tree's value for each configuration id (vectorised walk, one level per pass)."""
        ids = np.asarray(configs, dtype=np.int64)
        flat = ids.reshape(-1)
        feature = np.asarray(self.feature, dtype=np.int64)
        left = np.asarray(self.left, dtype=np.int64)
        right = np.asarray(self.right, dtype=np.int64)
        node = np.zeros(flat.shape, dtype=np.int64)
        active = left[node] != -1
        while active.any():
            here = node[active]
            on = (flat[active] >> feature[here]) & 1
            node[active] = np.where(on == 1, right[here], left[here])
            active = left[node] != -1
        return np.asarray(self.value, dtype=np.float64)[node].reshape(ids.shape)

    @classmethod
    def from_sklearn(cls, tree: Any, options: tuple[str, ...]) -> CartModel:
        """Take a fitted scikit-learn tree's node arrays (``estimator.tree_``), over 0/1 columns in option order."""
        left = [int(v) for v in tree.children_left]
        return cls(
            options,
            tuple(int(f) if lt != -1 else -1 for f, lt in zip(tree.feature, left, strict=True)),
            tuple(left),
            tuple(int(v) for v in tree.children_right),
            tuple(float(v) for v in tree.value[:, 0, 0]),
        )

    def used(self) -> tuple[int, ...]:
        """Return the option indices the tree splits on."""
        return tuple(sorted({f for f, lt in zip(self.feature, self.left, strict=True) if lt != -1}))

    def to_json(self) -> dict[str, object]:
        """Return the tree in Arcus's CART JSON form."""
        return {
            "kind": "cart",
            "options": list(self.options),
            "tree": {
                "feature": list(self.feature),
                "left": list(self.left),
                "right": list(self.right),
                "value": list(self.value),
            },
        }

    @classmethod
    def from_json(cls, data: Mapping[str, object], source: str = "model") -> CartModel:
        """Read the CART JSON form.

        Raises:
            InputError: when a field is missing, the arrays disagree in length or a node points outside the tree.
        """
        options = read_options(data, source)
        tree = data.get("tree")
        if not isinstance(tree, dict):
            raise InputError(source, "tree", "expected an object with feature, left, right and value")
        arrays: dict[str, list[float]] = {}
        for key in ("feature", "left", "right", "value"):
            raw = tree.get(key)
            if not isinstance(raw, list) or not raw:
                raise InputError(source, f"tree.{key}", "expected a non-empty list")
            for v in raw:
                if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                    raise InputError(source, f"tree.{key}", f"expected finite numbers, got {v!r}")
            arrays[key] = raw
        n = len(arrays["value"])
        if any(len(a) != n for a in arrays.values()):
            raise InputError(source, "tree", "feature, left, right and value differ in length")
        feature = tuple(int(v) for v in arrays["feature"])
        left = tuple(int(v) for v in arrays["left"])
        right = tuple(int(v) for v in arrays["right"])
        for k in range(n):
            if left[k] == -1:
                continue
            if not (0 < left[k] < n and 0 < right[k] < n):
                raise InputError(source, f"tree.left[{k}]", "child index outside the tree")
            if not 0 <= feature[k] < len(options):
                raise InputError(source, f"tree.feature[{k}]", f"no option {feature[k]}")
        return cls(options, feature, left, right, tuple(float(v) for v in arrays["value"]))


@dataclass(frozen=True, slots=True)
class SumModel:
    """``offset + sum(weight * part)``: a boosted or bagged tree ensemble, or a weighted blend of models."""

    options: tuple[str, ...]
    offset: float
    weights: tuple[float, ...]
    parts: tuple[Model, ...]

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the weighted sum of the parts' predictions plus the offset."""
        ids = np.asarray(configs, dtype=np.int64)
        out = np.full(ids.shape, self.offset, dtype=np.float64)
        for w, part in zip(self.weights, self.parts, strict=True):
            out += w * part.predict(ids)
        return out

    def to_json(self) -> dict[str, object]:
        """Return the sum in Arcus's JSON form."""
        return {
            "kind": "sum",
            "options": list(self.options),
            "offset": self.offset,
            "parts": [{"weight": w, "model": p.to_json()} for w, p in zip(self.weights, self.parts, strict=True)],
        }

    @classmethod
    def from_json(cls, data: Mapping[str, object], source: str = "model") -> SumModel:
        """Read the sum form; every part must be over the same options.

        Raises:
            InputError: naming the field that is missing or wrong.
        """
        options = read_options(data, source)
        offset = read_finite(data.get("offset", 0.0), source, "offset")
        raw = data.get("parts")
        if not isinstance(raw, list) or not raw:
            raise InputError(source, "parts", "expected a non-empty list of {weight, model}")
        weights: list[float] = []
        parts: list[Model] = []
        for k, item in enumerate(raw):
            if not isinstance(item, dict) or "model" not in item:
                raise InputError(source, f"parts[{k}]", "expected an object with weight and model")
            weights.append(read_finite(item.get("weight", 1.0), source, f"parts[{k}].weight"))
            part = predictor_from_json(item["model"], f"{source}: parts[{k}].model")
            if part.options != options:
                raise InputError(source, f"parts[{k}].model", "is over different options than the sum")
            parts.append(part)
        return cls(options, offset, tuple(weights), tuple(parts))


@dataclass(frozen=True, slots=True)
class ExpModel:
    """``exp(inner)``: a model of the measurements' logarithm, predicting on their own scale."""

    inner: Model

    @property
    def options(self) -> tuple[str, ...]:
        """The inner model's options."""
        return self.inner.options

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return ``exp`` of the inner model's prediction."""
        return np.exp(self.inner.predict(configs))

    def to_json(self) -> dict[str, object]:
        """Return the form ``{"kind": "exp", "model": ...}``."""
        return {"kind": "exp", "model": self.inner.to_json()}

    @classmethod
    def from_json(cls, data: Mapping[str, object], source: str = "model") -> ExpModel:
        """Read the exp form.

        Raises:
            InputError: when the inner model is missing or does not parse.
        """
        if "model" not in data:
            raise InputError(source, "model", "expected the inner model (fitted on the log scale)")
        return cls(predictor_from_json(data["model"], f"{source}: model"))


#: Every model form Arcus reads and writes.
Model = PolynomialModel | CartModel | SumModel | ExpModel | KernelModel | NetworkModel


def predictor_to_json(model: Predictor) -> dict[str, object]:
    """Return a learned model's JSON form (polynomial, CART, sum, exp, kernel or network)."""
    if isinstance(model, PolynomialModel | CartModel | SumModel | ExpModel | KernelModel | NetworkModel):
        return model.to_json()
    raise TypeError(f"no JSON form for {type(model).__name__}")


def predictor_from_json(data: object, source: str = "model") -> Model:
    """Read any JSON form: ``"kind"`` is ``cart``, ``sum``, ``exp``, ``kernel`` or ``network``; none: a polynomial.

    Raises:
        InputError: when the data is no form.
    """
    kind = data.get("kind") if isinstance(data, dict) else None
    if isinstance(data, dict) and kind == "cart":
        return CartModel.from_json(data, source)
    if isinstance(data, dict) and kind == "sum":
        return SumModel.from_json(data, source)
    if isinstance(data, dict) and kind == "exp":
        return ExpModel.from_json(data, source)
    if isinstance(data, dict) and kind == "kernel":
        return KernelModel.from_json(data, source)
    if isinstance(data, dict) and kind == "network":
        return NetworkModel.from_json(data, source)
    if kind is not None:
        expected = "cart, sum, exp, kernel, network or none"
        raise InputError(source, "kind", f"unknown model kind {kind!r}; expected {expected}")
    return PolynomialModel.from_json(data, source)


def predictor_options(model: Predictor) -> tuple[str, ...]:
    """Return the option names a model is over, in bit order."""
    options = getattr(model, "options", None)
    if not isinstance(options, tuple):
        raise TypeError(f"{type(model).__name__} does not name its options")
    return options


def used_options(model: Predictor) -> tuple[int, ...]:
    """Return the option indices a model's value depends on (all of them when it cannot tell)."""
    if isinstance(model, PolynomialModel):
        return tuple(sorted({i for t in model.terms if t.coef != 0.0 for i in t.indices}))
    if isinstance(model, CartModel):
        return model.used()
    if isinstance(model, ExpModel):
        return used_options(model.inner)
    if isinstance(model, SumModel):
        return tuple(sorted({i for p in model.parts for i in used_options(p)}))
    return tuple(range(len(predictor_options(model))))
