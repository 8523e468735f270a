"""The one interface every learned model offers, its JSON forms, and the learned-model bundle file.

The Pareto step, the evaluator and the planner use models only through :class:`Predictor`:
``predict(config_ids) -> np.ndarray``. Two forms implement it:

- :class:`~arcus.runtime.domain.power.PolynomialModel`, Arcus's JSON model form (truths and polynomial learners), and
- :class:`CartModel`, a regression tree (``{"kind": "cart", "options": [...], "tree": {...}}``),

and two that combine models, so ensembles and fits on a log scale have a file form too:

- :class:`SumModel`, ``offset + sum(weight * part)`` (``{"kind": "sum", "options", "offset", "parts":
  [{"weight", "model"}, ...]}``): a boosted or bagged ensemble of trees, or a blend of learners, and
- :class:`ExpModel`, ``exp(inner)`` (``{"kind": "exp", "model": M}``): a model fitted to the logarithm of the
  measurements,

and :class:`KernelModel`, a Gaussian-process posterior mean over its training configurations (``{"kind":
"kernel", ...}``), and :class:`NetworkModel`, a feed-forward neural network (``{"kind": "network", ...}``).

``arcus learn`` writes a *bundle*: ``{"kind": "arcus-learned", "learner": ..., "models": {"power": M, "speed": M}}``
where each ``M`` is one of the two forms, so ``PolynomialModel.from_json(bundle["models"]["power"])`` reads a
polynomial learner's output with the same reader as a truth.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.power import PolynomialModel, load_model
from arcus.runtime.errors import InputError

__all__ = [
    "BUNDLE_KIND",
    "CartModel",
    "ExpModel",
    "KernelModel",
    "NetworkModel",
    "Predictor",
    "SumModel",
    "load_bundle",
    "load_predictor",
    "predictor_from_json",
    "predictor_options",
    "predictor_to_json",
    "used_options",
    "write_bundle",
]

BUNDLE_KIND = "arcus-learned"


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
        options = _options(data, source)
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
        options = _options(data, source)
        offset = _finite(data.get("offset", 0.0), source, "offset")
        raw = data.get("parts")
        if not isinstance(raw, list) or not raw:
            raise InputError(source, "parts", "expected a non-empty list of {weight, model}")
        weights: list[float] = []
        parts: list[Model] = []
        for k, item in enumerate(raw):
            if not isinstance(item, dict) or "model" not in item:
                raise InputError(source, f"parts[{k}]", "expected an object with weight and model")
            weights.append(_finite(item.get("weight", 1.0), source, f"parts[{k}].weight"))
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


@dataclass(frozen=True, slots=True)
class KernelModel:
    """A Gaussian process's posterior mean: ``offset + scale * sum_i alpha_i * k(x, x_i)`` over training points.

    ``k(x, x') = amplitude * exp(-0.5 * sum_j ((x_j - x'_j) / length_j) ** 2) + bias + slope * x . x'``, an
    automatic-relevance RBF plus an optional dot-product part (``bias = slope = 0`` leaves it out); ``x`` is the
    0/1 vector of a configuration's options.
    """

    options: tuple[str, ...]
    points: tuple[int, ...]
    alpha: tuple[float, ...]
    length: tuple[float, ...]
    amplitude: float
    bias: float
    slope: float
    offset: float
    scale: float

    #: Configurations evaluated per block (bounds the kernel matrix held at once).
    BLOCK = 8192

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the posterior mean for each configuration id, in blocks."""
        from arcus.runtime.learning.features import bits

        ids = np.asarray(configs, dtype=np.int64)
        flat = ids.reshape(-1)
        n = len(self.options)
        inv = 1.0 / np.asarray(self.length, dtype=np.float64)
        train = bits(self.points, n)
        train_scaled = train * inv
        alpha = np.asarray(self.alpha, dtype=np.float64)
        out = np.empty(flat.shape, dtype=np.float64)
        for start in range(0, flat.size, self.BLOCK):
            x = bits(flat[start : start + self.BLOCK], n)
            xs = x * inv
            sq = (xs**2).sum(axis=1)[:, None] + (train_scaled**2).sum(axis=1)[None, :] - 2.0 * xs @ train_scaled.T
            k = self.amplitude * np.exp(-0.5 * np.maximum(sq, 0.0))
            if self.bias or self.slope:
                k += self.bias + self.slope * (x @ train.T)
            out[start : start + self.BLOCK] = k @ alpha
        return (self.offset + self.scale * out).reshape(ids.shape)

    def used(self) -> tuple[int, ...]:
        """Every option: a kernel gives each one a finite length, so none is provably unused."""
        return tuple(range(len(self.options)))

    def to_json(self) -> dict[str, object]:
        """Return the kernel form."""
        return {
            "kind": "kernel",
            "options": list(self.options),
            "points": list(self.points),
            "alpha": list(self.alpha),
            "length": list(self.length),
            "amplitude": self.amplitude,
            "bias": self.bias,
            "slope": self.slope,
            "offset": self.offset,
            "scale": self.scale,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, object], source: str = "model") -> KernelModel:
        """Read the kernel form.

        Raises:
            InputError: naming the field that is missing or wrong.
        """
        options = _options(data, source)
        lists: dict[str, list[float]] = {}
        for key in ("points", "alpha", "length"):
            raw = data.get(key)
            if not isinstance(raw, list) or not raw:
                raise InputError(source, key, "expected a non-empty list")
            lists[key] = [_finite(v, source, key) for v in raw]
        if len(lists["points"]) != len(lists["alpha"]):
            raise InputError(source, "alpha", "needs one coefficient per point")
        if len(lists["length"]) != len(options) or min(lists["length"]) <= 0.0:
            raise InputError(source, "length", f"expected {len(options)} positive length scales, one per option")
        points = tuple(int(v) for v in lists["points"])
        if any(p != v or not 0 <= p < 2 ** len(options) for p, v in zip(points, lists["points"], strict=True)):
            raise InputError(source, "points", f"expected configuration ids from 0 to {2 ** len(options) - 1}")
        return cls(
            options,
            points,
            tuple(lists["alpha"]),
            tuple(lists["length"]),
            _finite(data.get("amplitude"), source, "amplitude"),
            _finite(data.get("bias", 0.0), source, "bias"),
            _finite(data.get("slope", 0.0), source, "slope"),
            _finite(data.get("offset", 0.0), source, "offset"),
            _finite(data.get("scale", 1.0), source, "scale"),
        )


@dataclass(frozen=True, slots=True)
class NetworkModel:
    """A feed-forward network on the 0/1 option vector: ``offset + scale * f(x)``.

    ``layers`` are ``(weights, bias)`` with ``weights[i][j]`` from input ``i`` to unit ``j``; every layer but the
    last applies ``activation`` (``relu`` or ``tanh``), the last has one unit and none.
    """

    options: tuple[str, ...]
    layers: tuple[tuple[tuple[tuple[float, ...], ...], tuple[float, ...]], ...]
    activation: str
    offset: float
    scale: float

    ACTIVATIONS = ("relu", "tanh")
    #: Configurations evaluated per block (bounds the hidden activations held at once).
    BLOCK = 65536

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the network's output for each configuration id, in blocks."""
        from arcus.runtime.learning.features import bits

        ids = np.asarray(configs, dtype=np.int64)
        flat = ids.reshape(-1)
        weights = [(np.asarray(w, dtype=np.float64), np.asarray(b, dtype=np.float64)) for w, b in self.layers]
        out = np.empty(flat.shape, dtype=np.float64)
        for start in range(0, flat.size, self.BLOCK):
            h = bits(flat[start : start + self.BLOCK], len(self.options))
            for k, (w, b) in enumerate(weights):
                h = h @ w + b
                if k < len(weights) - 1:
                    h = np.maximum(h, 0.0) if self.activation == "relu" else np.tanh(h)
            out[start : start + self.BLOCK] = h[:, 0]
        return (self.offset + self.scale * out).reshape(ids.shape)

    def to_json(self) -> dict[str, object]:
        """Return the network form."""
        return {
            "kind": "network",
            "options": list(self.options),
            "activation": self.activation,
            "layers": [{"weights": [list(row) for row in w], "bias": list(b)} for w, b in self.layers],
            "offset": self.offset,
            "scale": self.scale,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, object], source: str = "model") -> NetworkModel:
        """Read the network form.

        Raises:
            InputError: naming the field that is missing or wrong (a layer whose shape does not follow).
        """
        options = _options(data, source)
        activation = data.get("activation")
        if activation not in cls.ACTIVATIONS:
            raise InputError(source, "activation", f"expected one of {list(cls.ACTIVATIONS)}, got {activation!r}")
        raw = data.get("layers")
        if not isinstance(raw, list) or not raw:
            raise InputError(source, "layers", "expected a non-empty list")
        layers = []
        inputs = len(options)
        for k, layer in enumerate(raw):
            field = f"layers[{k}]"
            if not isinstance(layer, dict):
                raise InputError(source, field, "expected an object with weights and bias")
            rows = layer.get("weights")
            if not isinstance(rows, list) or len(rows) != inputs or not all(isinstance(r, list) for r in rows):
                raise InputError(source, f"{field}.weights", f"expected {inputs} rows, one per input")
            units = len(rows[0])
            if not units or any(len(r) != units for r in rows):
                raise InputError(source, f"{field}.weights", "expected rows of one non-zero length")
            bias = layer.get("bias")
            if not isinstance(bias, list) or len(bias) != units:
                raise InputError(source, f"{field}.bias", f"expected {units} numbers, one per unit")
            weights = tuple(tuple(_finite(v, source, f"{field}.weights") for v in r) for r in rows)
            layers.append((weights, tuple(_finite(v, source, f"{field}.bias") for v in bias)))
            inputs = units
        if inputs != 1:
            raise InputError(source, f"layers[{len(raw) - 1}]", f"the last layer needs 1 unit, has {inputs}")
        return cls(
            options,
            tuple(layers),
            str(activation),
            _finite(data.get("offset", 0.0), source, "offset"),
            _finite(data.get("scale", 1.0), source, "scale"),
        )


#: Every model form Arcus reads and writes.
Model = PolynomialModel | CartModel | SumModel | ExpModel | KernelModel | NetworkModel


def _options(data: Mapping[str, object], source: str) -> tuple[str, ...]:
    options = data.get("options")
    if not isinstance(options, list) or not options or not all(isinstance(o, str) for o in options):
        raise InputError(source, "options", "expected a non-empty list of option names")
    return tuple(options)


def _finite(value: object, source: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise InputError(source, field, f"expected a finite number, got {value!r}")
    return float(value)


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


def _read_json(path: Path) -> object:
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"line {exc.lineno} column {exc.colno}", exc.msg) from exc


def load_bundle(path: str | Path) -> dict[str, Model]:
    """Load every model of a learned bundle, by target name (``power``, ``speed`` or ``perf``).

    Raises:
        InputError: when the file is not a bundle or a model in it does not parse.
    """
    path = Path(path)
    data = _read_json(path)
    if not isinstance(data, dict) or data.get("kind") != BUNDLE_KIND:
        raise InputError(str(path), "kind", f"expected a learned-model bundle ({BUNDLE_KIND!r})")
    models = data.get("models")
    if not isinstance(models, dict) or not models:
        raise InputError(str(path), "models", "expected an object of target name to model")
    return {str(k): predictor_from_json(v, f"{path}: models.{k}") for k, v in models.items()}


def load_predictor(path: str | Path, target: str | None = None) -> Model:
    """Load one model from a bundle (choosing ``target``), a model JSON file, or a CP1 text model.

    Raises:
        InputError: when the file does not parse or the bundle lacks ``target``.
    """
    path = Path(path)
    try:
        head = path.read_text().lstrip()[:1]
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc
    if head != "{":
        return load_model(path)
    data = _read_json(path)
    if isinstance(data, dict) and data.get("kind") == BUNDLE_KIND:
        models = load_bundle(path)
        if target is None:
            if len(models) != 1:
                raise InputError(str(path), "models", f"holds {sorted(models)}; choose one with --target")
            return next(iter(models.values()))
        if target not in models:
            raise InputError(str(path), "models", f"has no {target!r} model (it has {sorted(models)})")
        return models[target]
    return predictor_from_json(data, str(path))


def write_bundle(path: str | Path, models: Mapping[str, Predictor], meta: Mapping[str, object] | None = None) -> None:
    """Write a learned bundle: ``meta`` fields, then every model in its JSON form."""
    body: dict[str, object] = {"kind": BUNDLE_KIND, **(meta or {})}
    body["models"] = {name: predictor_to_json(m) for name, m in models.items()}
    Path(path).write_text(json.dumps(body, indent=1) + "\n")
