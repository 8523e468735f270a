"""EnergyPredictor: with the learned model, the rest of the plan cannot finish above the battery floor.

Runs on every battery report (continuously, not only between tasks). The energy the plan still needs is the
learned power of each remaining move's configuration times its length over that configuration's learned speed,
from the robot's position up to the plan's next charge stop (or its end), times a safety margin. A configuration
the battery has been seen to draw more in than learned is counted at what it drew (``MissionState.corrected_power``): a
learned model that is too optimistic is caught by the drain it fails to predict.
"""

from __future__ import annotations

import math

from arcus.analyzers.base import Finding
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.levels import ADAPTIVE_LEVELS
from arcus.runtime.messages import ModelChange, OpPlan, OpSetCharge
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.progress import progress
from arcus.runtime.planning.problem import MWH_PER_JOULE as MWH_PER_WATT_SECOND

__all__ = ["EnergyPredictor", "charge_stop_ahead", "energy_needed", "rescue_ahead"]


def charge_stop_ahead(model: Knowledge) -> bool:
    """Whether the running plan charges somewhere ahead of the robot."""
    where = progress(model)
    return where is not None and any(step.kind == "charge" for step in model.mission.steps[where.index :])


def rescue_ahead(model: Knowledge) -> bool:
    """Whether the running plan is a rescue (it goes below the floor to a station) not yet at its charge stop."""
    rescue = model.mission.rescue
    where = progress(model)
    return rescue is not None and where is not None and where.index <= rescue.charge_step


def energy_needed(env: EnvMap, model: Knowledge) -> float | None:
    """Return the mWh the running plan needs before its next charge stop, or None if it cannot be told."""
    where = progress(model)
    if where is None:
        return None
    front = {entry.config: entry for entry in model.mission.front}
    power_of = model.mission.corrected_power()
    x, y = model.robot.x, model.robot.y
    need = 0.0
    for step in model.mission.steps[where.index :]:
        if step.kind == "charge":
            break
        if step.kind != "move":
            continue
        entry = front.get(step.config)
        if entry is None:
            return None
        wp = env.waypoints[step.to]
        need += power_of[step.config] * math.hypot(wp.x - x, wp.y - y) / entry.speed * MWH_PER_WATT_SECOND
        x, y = wp.x, wp.y
    return need


class EnergyPredictor:
    """Raises ``energy`` once per plan when the plan's remaining need exceeds the charge above the floor."""

    name = "energy_predictor"

    def __init__(self, env: EnvMap, floor_mwh: float, margin: float = 1.1) -> None:
        self._env = env
        self._floor = floor_mwh
        self._margin = margin
        self._raised_for = ""

    def on_change(self, model: Knowledge, change: ModelChange) -> list[Finding]:
        """Check after every battery report and every new plan."""
        mission = model.mission
        if mission.level not in ADAPTIVE_LEVELS or mission.outcome or not mission.graph_id:
            return []
        if not isinstance(change.operation, OpSetCharge | OpPlan) or self._raised_for == mission.graph_id:
            return []
        need = energy_needed(self._env, model)
        if need is None:
            return []
        charge = model.robot.charge_mwh
        # The floor is a margin, not the end of the battery: below it, a plan on its way to a charge stop may spend
        # what is left, and so may a rescue (a plan that goes below the floor to a station because none keeps it,
        # runtime/planning/replanner.py) up to its charge stop. Either is flagged only when it cannot get there at all.
        rescue = charge_stop_ahead(model) and (charge < self._floor or rescue_ahead(model))
        spare = charge if rescue else charge - self._floor
        if need * self._margin <= spare:
            return []
        self._raised_for = mission.graph_id
        above = "left" if rescue else "above the floor"
        detail = f"plan needs {need:.0f} mWh (x{self._margin:g}) before its next charge, {spare:.0f} mWh {above}"
        return [Finding("energy", detail)]
