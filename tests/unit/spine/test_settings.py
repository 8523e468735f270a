"""Settings: the documented defaults are the real ones, and a settings file overrides them field by field."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from arcus.runtime.errors import InputError
from arcus.runtime.settings import ArcusSettings, load_settings

DOC = Path(__file__).resolve().parents[3] / "docs" / "settings.md"


def test_documented_defaults_are_the_defaults() -> None:
    """docs/settings.md names every setting, and its TOML parses to exactly the defaults."""
    text = DOC.read_text()
    block = tomllib.loads(text.split("```toml\n", 1)[1].split("```", 1)[0])
    assert ArcusSettings.model_validate(block) == ArcusSettings()
    assert block == ArcusSettings().model_dump()


def test_a_file_overrides_one_field(tmp_path: Path) -> None:
    """A settings file changes what it names and keeps every other default."""
    path = tmp_path / "arcus.toml"
    path.write_text("[sim]\ncapacity_mwh = 1000.0\n")
    settings = load_settings(path)
    assert settings.sim.capacity_mwh == 1000.0
    assert settings.sim.time_step_s == ArcusSettings().sim.time_step_s


def test_bad_value_names_the_field(tmp_path: Path) -> None:
    """A negative capacity is refused naming sim.capacity_mwh."""
    path = tmp_path / "arcus.toml"
    path.write_text("[sim]\ncapacity_mwh = -1\n")
    with pytest.raises(InputError, match=r"arcus\.toml: sim\.capacity_mwh"):
        load_settings(path)
