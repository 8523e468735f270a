"""Model files: CART JSON, the learned bundle, and one reader for truths and learned polynomials."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from arcus.runtime.domain.power import PolynomialModel, Term, load_model
from arcus.runtime.errors import InputError
from arcus.runtime.learning.bundle import load_bundle, load_predictor, write_bundle
from arcus.runtime.learning.dense import KernelModel, NetworkModel
from arcus.runtime.learning.learners import fit_cart
from arcus.runtime.learning.predictor import CartModel, ExpModel, Predictor, SumModel, predictor_from_json, used_options
from arcus.runtime.learning.space import space_values

OPTIONS = ("a", "b", "c", "d")


def _poly() -> PolynomialModel:
    return PolynomialModel(OPTIONS, 1.0, (Term((0,), 2.0), Term((1, 3), -0.5)))


class TestCart:
    """The tree's own JSON form."""

    def test_matches_sklearn_and_round_trips(self) -> None:
        """The stored tree predicts what scikit-learn's tree predicts, before and after JSON."""
        from sklearn.tree import DecisionTreeRegressor

        configs = np.arange(16, dtype=np.int64)
        y = _poly().predict(configs) + (configs % 3)
        tree = fit_cart(configs, y, OPTIONS, seed=0)
        x = ((configs[:, None] >> np.arange(4)) & 1).astype(float)
        expected = DecisionTreeRegressor(random_state=0).fit(x, y).predict(x)
        assert tree.predict(configs) == pytest.approx(expected)
        again = predictor_from_json(json.loads(json.dumps(tree.to_json())))
        assert isinstance(again, CartModel)
        assert again.predict(configs) == pytest.approx(expected)
        assert isinstance(again, Predictor)

    def test_bad_child_named(self) -> None:
        """A node pointing outside the tree is refused, naming it."""
        data = {"kind": "cart", "options": ["a"], "tree": {"feature": [0], "left": [5], "right": [6], "value": [1.0]}}
        with pytest.raises(InputError, match=r"tree.left\[0\]"):
            CartModel.from_json(data)


class TestBundle:
    """``arcus learn`` output, read by the same reader as a truth."""

    def test_round_trip(self, tmp_path: Path) -> None:
        """A bundle of a polynomial and a tree loads back with the same predictions."""
        path = tmp_path / "learned.json"
        tree = fit_cart(np.arange(16), np.arange(16.0), OPTIONS)
        write_bundle(path, {"power": _poly(), "speed": tree}, {"learner": "test"})
        models = load_bundle(path)
        assert models["power"] == _poly()
        assert models["speed"].predict(np.arange(16)) == pytest.approx(np.arange(16.0))
        raw = json.loads(path.read_text())
        assert PolynomialModel.from_json(raw["models"]["power"]) == _poly()
        assert load_predictor(path, "power") == _poly()

    def test_missing_target(self, tmp_path: Path) -> None:
        """Asking a bundle for a target it lacks names what it has."""
        path = tmp_path / "learned.json"
        write_bundle(path, {"power": _poly()})
        with pytest.raises(InputError, match="has no 'speed' model"):
            load_predictor(path, "speed")

    def test_plain_model_files(self, tmp_path: Path) -> None:
        """A polynomial JSON file and a CP1 text file load as themselves."""
        js = tmp_path / "m.json"
        js.write_text(json.dumps(_poly().to_json()))
        assert load_predictor(js) == load_model(js) == _poly()
        txt = tmp_path / "m.txt"
        txt.write_text("1.5 * o0 + 2.0 * o1 * o2")
        assert load_predictor(txt).predict([7]).tolist() == [3.5]


class TestSpace:
    """Whole-space evaluation."""

    def test_zeta_transform_equals_predict(self) -> None:
        """The subset-sum transform gives the same values as evaluating every configuration."""
        model = PolynomialModel(OPTIONS, 0.5, (Term((0,), 2.0), Term((1, 3), -0.5), Term((0, 1, 2), 4.0)))
        assert space_values(model) == pytest.approx(model.predict(np.arange(16)))


class TestCombinedForms:
    """Sums, exp and kernel models: what ensembles and log-scale fits are written as."""

    def _kernel(self) -> KernelModel:
        return KernelModel(OPTIONS, (0, 5, 15), (0.5, -1.0, 2.0), (1.0, 2.0, 0.5, 3.0), 1.5, 0.1, 0.2, 3.0, 2.0)

    def test_kernel_matches_its_formula(self) -> None:
        """The posterior mean is offset + scale * sum alpha_i k(x, x_i), with the RBF and dot-product parts."""
        model = self._kernel()
        configs = np.arange(16, dtype=np.int64)
        x = ((configs[:, None] >> np.arange(4)) & 1).astype(float)
        train = ((np.asarray(model.points)[:, None] >> np.arange(4)) & 1).astype(float)
        expected = []
        for row in x:
            k = [
                1.5 * np.exp(-0.5 * np.sum(((row - t) / np.asarray(model.length)) ** 2)) + 0.1 + 0.2 * row @ t
                for t in train
            ]
            expected.append(3.0 + 2.0 * np.dot(k, model.alpha))
        assert model.predict(configs) == pytest.approx(expected)

    def test_round_trips_and_whole_space(self) -> None:
        """exp(sum of a polynomial, a tree and a kernel) reads back and evaluates over the space as it predicts."""
        configs = np.arange(16, dtype=np.int64)
        tree = fit_cart(configs, configs % 5, OPTIONS, seed=0)
        model = ExpModel(SumModel(OPTIONS, 0.25, (0.5, 0.3, 0.2), (_poly(), tree, self._kernel())))
        again = predictor_from_json(json.loads(json.dumps(model.to_json())))
        assert again == model
        expected = np.exp(0.25 + 0.5 * _poly().predict(configs) + 0.3 * tree.predict(configs))
        expected = expected * np.exp(0.2 * self._kernel().predict(configs))
        assert model.predict(configs) == pytest.approx(expected)
        assert space_values(model) == pytest.approx(expected)
        assert used_options(model) == (0, 1, 2, 3)

    def _network(self) -> NetworkModel:
        hidden = (((0.5, -1.0), (1.0, 0.25), (-0.5, 2.0), (0.0, 1.0)), (0.1, -0.3))
        out = (((1.5,), (-2.0,)), (0.2,))
        return NetworkModel(OPTIONS, (hidden, out), "relu", 3.0, 2.0)

    def test_network_matches_its_formula_and_round_trips(self) -> None:
        """offset + scale * (relu(x W1 + b1) W2 + b2), the same after JSON and over the whole space."""
        model = self._network()
        configs = np.arange(16, dtype=np.int64)
        x = ((configs[:, None] >> np.arange(4)) & 1).astype(float)
        (w1, b1), (w2, b2) = ((np.asarray(w), np.asarray(b)) for w, b in model.layers)
        expected = 3.0 + 2.0 * (np.maximum(x @ w1 + b1, 0.0) @ w2 + b2)[:, 0]
        assert model.predict(configs) == pytest.approx(expected)
        again = predictor_from_json(json.loads(json.dumps(model.to_json())))
        assert again == model
        assert space_values(again) == pytest.approx(expected)

    @pytest.mark.parametrize(
        ("change", "field"),
        [
            ({"activation": "sigmoid"}, "activation"),
            ({"layers": []}, "layers"),
            ({"layers": [[1.0]]}, r"layers\[0\]: expected an object"),
            ({"layers": [{"weights": [[1.0]] * 3, "bias": [0.0]}]}, r"layers\[0\].weights"),
            ({"layers": [{"weights": [[1.0, 2.0]] * 4, "bias": [0.0]}]}, r"layers\[0\].bias"),
            ({"layers": [{"weights": [[1.0, 2.0]] * 4, "bias": [0.0, 0.0]}]}, "needs 1 unit"),
            ({"layers": [{"weights": [[float("inf")]] * 4, "bias": [0.0]}]}, "finite"),
        ],
    )
    def test_bad_network_named(self, change: dict[str, object], field: str) -> None:
        """A network whose activation or layer shapes are wrong is refused, naming the field."""
        with pytest.raises(InputError, match=field):
            predictor_from_json({**self._network().to_json(), **change})

    @pytest.mark.parametrize(
        ("data", "field"),
        [
            ({"kind": "forest", "options": ["a"]}, "kind"),
            ({"kind": "sum", "options": ["a"], "parts": []}, "parts"),
            ({"kind": "sum", "options": ["a"], "parts": [{"weight": float("nan"), "model": {}}]}, r"parts\[0\].weight"),
            ({"kind": "exp"}, "model"),
            (
                {
                    "kind": "kernel",
                    "options": ["a"],
                    "points": [0],
                    "alpha": [1.0],
                    "length": [1.0, 2.0],
                    "amplitude": 1.0,
                },
                "length",
            ),
            (
                {"kind": "kernel", "options": ["a"], "points": [7], "alpha": [1.0], "length": [1.0], "amplitude": 1.0},
                "points",
            ),
        ],
    )
    def test_bad_input_named(self, data: dict[str, object], field: str) -> None:
        """Each bad field is refused, naming it."""
        with pytest.raises(InputError, match=field):
            predictor_from_json(data)

    def test_parts_over_other_options_refused(self) -> None:
        """Every part of a sum is over the sum's options."""
        other = PolynomialModel(("x", "y", "z", "w"), 0.0, ())
        data = {"kind": "sum", "options": list(OPTIONS), "parts": [{"weight": 1.0, "model": other.to_json()}]}
        with pytest.raises(InputError, match="different options"):
            predictor_from_json(data)
