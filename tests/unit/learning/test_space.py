"""A model's values over the whole space equal its predictions, whether it uses every option or a few."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.learning.generate import shipped_speed_model
from arcus.runtime.learning.space import space_values

OPTIONS = tuple(f"o{i}" for i in range(9))


@pytest.mark.parametrize(
    "model",
    [
        PolynomialModel(OPTIONS, 0.5, (Term((8,), 1.0), Term((1, 4), -2.0), Term((0,), 0.25))),  # 4 of 9 used
        PolynomialModel(OPTIONS, 1.0, tuple(Term((i,), float(i)) for i in range(9))),  # every option
        PolynomialModel(OPTIONS, 3.0, ()),  # none: a constant
        PolynomialModel(OPTIONS, 0.0, (Term((2, 7), 1.5),)),  # only a pair
    ],
    ids=["four-of-nine", "all", "constant", "one-pair"],
)
def test_values_are_the_predictions(model: PolynomialModel) -> None:
    """Every configuration's value is what predict gives for it, and the array can be written to."""
    values = space_values(model)
    assert values.shape == (2**9,)
    assert np.allclose(values, model.predict(np.arange(2**9, dtype=np.int64)), rtol=0.0, atol=1e-12)
    values[0] = -1.0  # callers may work in place


def test_cp1_speed_and_power_models() -> None:
    """On CP1's models (a speed model uses a few of the 20 options, a power model all) every 97th configuration."""
    ids = np.arange(0, 2**20, 97, dtype=np.int64)
    for model in (shipped_speed_model(57), power_model(57)):
        assert np.allclose(space_values(model)[ids], model.predict(ids), rtol=0.0, atol=1e-9)
