"""A one-configuration front for the spine's mission tests: planning without the learning's cost."""

from __future__ import annotations

from typing import Any

from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.messages import FrontEntry


def default_config_front(truth: Any) -> list[FrontEntry]:
    """The default configuration alone, at its true power and speed under ``truth`` (a spec's true models)."""
    return [
        FrontEntry(
            config=DEFAULT_CONFIG, power_w=truth.power.value(DEFAULT_CONFIG), speed=truth.speed.value(DEFAULT_CONFIG)
        )
    ]
