"""Mission specs: CP1's ``/ready`` fields, alone or in RoboTest's ``{test_configuration, perturbation}`` form."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.jsonfile import load_json
from arcus.runtime.errors import InputError

__all__ = ["LEVELS", "MAX_BUDGET", "MAX_TARGETS", "MIN_LEARNING_BUDGET", "MissionSpec", "load_spec", "parse_spec"]

LEVELS = ("a", "b", "c", "d")
#: The most targets one mission may have (CP1's missions have a handful; each is a planning leg).
MAX_TARGETS = 100
#: The largest discharge budget: every configuration of CP1's 20 options measured once (CP1: 2 to 1,048,576).
MAX_BUDGET = 2**20
#: The fewest measurements a learner can work with (all-off and all-on): levels c and d need at least this many.
MIN_LEARNING_BUDGET = 2


@dataclass(frozen=True)
class MissionSpec:
    """What a mission is: where it starts, the targets in order, the true power model and the learning budget."""

    start: str
    targets: tuple[str, ...]
    level: str = "a"
    power_model: int | str = 0
    discharge_budget: int = 10
    perturbation: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Return the spec in RoboTest's form, which :func:`parse_spec` reads back."""
        return {
            "test_configuration": {
                "level": self.level,
                "start-loc": self.start,
                "target-locs": list(self.targets),
                "power-model": self.power_model,
                "discharge-budget": self.discharge_budget,
            },
            "perturbation": self.perturbation,
        }

    def check_budget(self, source: str = "spec", prefix: str = "") -> None:
        """Refuse a budget a learning level cannot learn from (checked again after ``--level`` changes the level).

        Raises:
            InputError: at level c or d, a discharge budget below :data:`MIN_LEARNING_BUDGET`.
        """
        if self.level in ("c", "d") and self.discharge_budget < MIN_LEARNING_BUDGET:
            raise InputError(
                source,
                f"{prefix}discharge-budget",
                f"level {self.level} learns from the budget: at least {MIN_LEARNING_BUDGET} measurements, "
                f"got {self.discharge_budget}",
            )

    def check_against(self, env: EnvMap, source: str = "spec") -> None:
        """Apply CP1's own checks against a map, and :meth:`check_budget`.

        Raises:
            InputError: unknown waypoint, empty targets, start equal to the first target, two equal
                neighbouring targets, or a budget the level cannot learn from.
        """
        self.check_budget(source)
        if self.start not in env.waypoints:
            raise InputError(source, "start-loc", f"unknown waypoint {self.start!r}")
        if not self.targets:
            raise InputError(source, "target-locs", "the target list is empty")
        for k, target in enumerate(self.targets):
            if target not in env.waypoints:
                raise InputError(source, f"target-locs[{k}]", f"unknown waypoint {target!r}")
        if self.targets[0] == self.start:
            raise InputError(source, "target-locs[0]", f"equals the start {self.start!r}")
        for k in range(1, len(self.targets)):
            if self.targets[k] == self.targets[k - 1]:
                raise InputError(source, f"target-locs[{k}]", f"repeats the previous target {self.targets[k]!r}")


def parse_spec(data: object, source: str = "spec") -> MissionSpec:
    """Read a spec in either form.

    Raises:
        InputError: naming the field that is missing or of the wrong type.
    """
    if not isinstance(data, dict):
        raise InputError(source, "", "expected a JSON object")
    perturbation: dict[str, Any] = {}
    body = data
    prefix = ""
    if "test_configuration" in data:
        body = data["test_configuration"]
        prefix = "test_configuration."
        perturbation = data.get("perturbation") or {}
        if not isinstance(body, dict):
            raise InputError(source, "test_configuration", "expected an object")
        if not isinstance(perturbation, dict):
            raise InputError(source, "perturbation", "expected an object")
    known = {"level", "start-loc", "target-locs", "power-model", "discharge-budget"}
    for key in body:
        if key not in known:
            raise InputError(source, f"{prefix}{key}", "unknown field")
    start = body.get("start-loc")
    if not isinstance(start, str):
        raise InputError(source, f"{prefix}start-loc", "expected a waypoint name")
    targets = body.get("target-locs")
    if not isinstance(targets, list) or not all(isinstance(t, str) for t in targets):
        raise InputError(source, f"{prefix}target-locs", "expected a list of waypoint names")
    if len(targets) > MAX_TARGETS:
        raise InputError(source, f"{prefix}target-locs", f"{len(targets)} targets; a mission has at most {MAX_TARGETS}")
    level = body.get("level", "a")
    if level not in LEVELS:
        raise InputError(source, f"{prefix}level", f"unknown level {level!r}; expected one of a, b, c, d")
    power_model = body.get("power-model", 0)
    if isinstance(power_model, bool) or not isinstance(power_model, int | str) or power_model == "":
        raise InputError(source, f"{prefix}power-model", "expected a CP1 model number or a model file")
    budget = body.get("discharge-budget", 10)
    if isinstance(budget, bool) or not isinstance(budget, int) or not 0 <= budget <= MAX_BUDGET:
        raise InputError(source, f"{prefix}discharge-budget", f"expected an integer from 0 to {MAX_BUDGET:,}")
    spec = MissionSpec(start, tuple(targets), level, power_model, budget, perturbation)
    spec.check_budget(source, prefix)
    return spec


def load_spec(path: str | Path) -> MissionSpec:
    """Load a spec file.

    Raises:
        InputError: when the file is missing, is not JSON or is not a spec.
    """
    return load_json(path, parse_spec)
