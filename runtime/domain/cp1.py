"""The CP1 scenario shipped with Arcus: its map, its 100 power models and its sample mission spec.

The files live in ``runtime/data/cp1/`` (``SOURCES.md`` there says where each came from).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from arcus.runtime.domain.envmap import EnvMap, load_map
from arcus.runtime.domain.power import PolynomialModel, load_model
from arcus.runtime.domain.spec import MissionSpec, load_spec
from arcus.runtime.errors import InputError

__all__ = [
    "N_POWER_MODELS",
    "data_dir",
    "default_map",
    "default_spec",
    "power_model",
    "power_model_difficulty",
    "power_model_path",
]

N_POWER_MODELS = 100


def data_dir() -> Path:
    """Return the folder holding the shipped CP1 data."""
    return Path(str(resources.files("arcus.runtime") / "data" / "cp1"))


def default_map() -> EnvMap:
    """Return CP1's map."""
    return load_map(data_dir() / "cp1_map.json")


def default_spec() -> MissionSpec:
    """Return CP1's sample mission (start l1, targets l2 l4 l2 l5 l8, power model 0)."""
    return load_spec(data_dir() / "default-spec.json")


def power_model_path(ref: int | str, source: str = "spec") -> Path:
    """Return the file of a power model: a CP1 model number (0-99) or a path; ``source`` names the spec.

    Raises:
        InputError: when the number is out of range.
    """
    if isinstance(ref, int) or ref.isdigit():
        number = int(ref)
        if not 0 <= number < N_POWER_MODELS:
            raise InputError(source, "power-model", f"CP1 has models 0-{N_POWER_MODELS - 1}, not {number}")
        return data_dir() / "power_models" / f"model{number}"
    return Path(ref)


def power_model(ref: int | str, source: str = "spec") -> PolynomialModel:
    """Load a power model by CP1 number or path."""
    return load_model(power_model_path(ref, source))


def power_model_difficulty() -> dict[str, list[int]]:
    """RoboTest's classes of CP1's power models: ``{"easy": [...], "medium": [...], "hard": [...]}``."""
    data = json.loads((data_dir() / "power_model_difficulty.json").read_text(encoding="utf-8"))
    return {name: [int(i) for i in data[name]] for name in ("easy", "medium", "hard")}
