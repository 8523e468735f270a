"""The two dense model forms, over the whole 0/1 option vector: a kernel model and a network.

:class:`KernelModel` is a Gaussian process's posterior mean over its training configurations (``{"kind":
"kernel", ...}``); :class:`NetworkModel` is a feed-forward neural network (``{"kind": "network", ...}``). Unlike
the polynomial and the tree, neither can tell which options it ignores. Both offer ``predict``, ``to_json`` and
``from_json`` like every form in :mod:`arcus.runtime.learning.predictor`, which reads and writes them by kind.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from arcus.runtime.errors import InputError
from arcus.runtime.learning.fields import read_finite, read_options

__all__ = ["KernelModel", "NetworkModel"]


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
        options = read_options(data, source)
        lists: dict[str, list[float]] = {}
        for key in ("points", "alpha", "length"):
            raw = data.get(key)
            if not isinstance(raw, list) or not raw:
                raise InputError(source, key, "expected a non-empty list")
            lists[key] = [read_finite(v, source, key) for v in raw]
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
            read_finite(data.get("amplitude"), source, "amplitude"),
            read_finite(data.get("bias", 0.0), source, "bias"),
            read_finite(data.get("slope", 0.0), source, "slope"),
            read_finite(data.get("offset", 0.0), source, "offset"),
            read_finite(data.get("scale", 1.0), source, "scale"),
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
        options = read_options(data, source)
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
            weights = tuple(tuple(read_finite(v, source, f"{field}.weights") for v in r) for r in rows)
            layers.append((weights, tuple(read_finite(v, source, f"{field}.bias") for v in bias)))
            inputs = units
        if inputs != 1:
            raise InputError(source, f"layers[{len(raw) - 1}]", f"the last layer needs 1 unit, has {inputs}")
        return cls(
            options,
            tuple(layers),
            str(activation),
            read_finite(data.get("offset", 0.0), source, "offset"),
            read_finite(data.get("scale", 1.0), source, "scale"),
        )
