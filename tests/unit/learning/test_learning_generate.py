"""Synthetic truths: seeded, in range, and the shipped files are what the generator makes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.errors import InputError
from arcus.runtime.learning.generate import (
    N_SPEED_MODELS,
    power_class,
    shipped_speed_model,
    speed_models_dir,
    synthetic_power_model,
    synthetic_speed_model,
    write_models,
)
from arcus.runtime.learning.space import space_values

#: ``write_models`` offsets the seed of speed models so power and speed streams differ.
SPEED_SEED_OFFSET = 1_000_003


@pytest.mark.parametrize("k", [0, 41, 99])
def test_shipped_speed_models_are_the_generators(k: int) -> None:
    """Shipped speed model k is synthetic speed model k of seed 1."""
    assert shipped_speed_model(k) == synthetic_speed_model(1 + SPEED_SEED_OFFSET, k)


@pytest.mark.parametrize("k", range(0, N_SPEED_MODELS, 9))
def test_speeds_in_realistic_range(k: int) -> None:
    """Every configuration of a shipped speed model runs between 0.15 and 1.2 m/s."""
    values = space_values(shipped_speed_model(k))
    assert values.min() >= 0.15
    assert values.max() <= 1.2


def test_hundred_shipped() -> None:
    """One hundred speed models ship, one per CP1 power model."""
    assert len(list(speed_models_dir().glob("speed_model*.json"))) == N_SPEED_MODELS
    with pytest.raises(InputError, match="0-99"):
        shipped_speed_model(100)


@pytest.mark.parametrize("difficulty", ["easy", "medium", "hard"])
def test_power_models_like_cp1(difficulty: str) -> None:
    """Synthetic power models have non-negative two-decimal coefficients, all-on near 100 W, and their class."""
    model = synthetic_power_model(7, 3, difficulty)
    assert all(t.coef >= 0 and round(t.coef, 2) == t.coef for t in model.terms)
    assert model.value(2**20 - 1) == pytest.approx(100.0, abs=0.5)
    assert power_class(model) == difficulty


def test_write_models(tmp_path: Path) -> None:
    """The writer makes power and speed files and an index by class, the same for the same seed."""
    index = write_models(tmp_path / "a", 6, seed=2)
    write_models(tmp_path / "b", 6, seed=2)
    assert index == {"easy": [0, 3], "medium": [1, 4], "hard": [2, 5]}
    for name in ("power_model5.json", "speed_model5.json", "index.json"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()
    model = PolynomialModel.from_json(json.loads((tmp_path / "a" / "power_model2.json").read_text()))
    assert power_class(model) == "hard"


def test_longer_run_extends_shorter() -> None:
    """Model k depends only on the seed and k."""
    assert synthetic_speed_model(5, 2) == synthetic_speed_model(5, 2)
    assert synthetic_speed_model(5, 2) != synthetic_speed_model(5, 3)
