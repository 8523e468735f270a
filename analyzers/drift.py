"""DriftAnalyzer (level d): the power the battery shows departs from what the learned model predicted.

On each battery report in a front configuration, if the observed power differs from the learned one by more than
``tolerance`` (relative) and ``floor_w`` (absolute), it raises ``drift`` once per configuration: the planner then
re-learns the power model from the offline measurements plus everything observed, and plans over the new front.
"""

from __future__ import annotations

from arcus.analyzers.base import Finding
from arcus.runtime.messages import ModelChange, OpSetCharge
from arcus.runtime.model.knowledge import Knowledge

__all__ = ["DriftAnalyzer"]


class DriftAnalyzer:
    """Raises ``drift`` when observation and learned model part."""

    name = "drift_analyzer"

    def __init__(self, tolerance: float = 0.1, floor_w: float = 2.0) -> None:
        self._tolerance = tolerance
        self._floor_w = floor_w
        self._flagged: set[tuple[int, int]] = set()  # (mission number, configuration)

    def on_change(self, model: Knowledge, change: ModelChange) -> list[Finding]:
        """Check each battery report of a level-d mission."""
        mission = model.mission
        op = change.operation
        if mission.level != "d" or mission.outcome or not mission.graph_id or mission.learning is None:
            return []
        if not isinstance(op, OpSetCharge) or op.charging or op.power_w <= 0:
            return []
        learned = {e.config: e.power_w for e in mission.front}.get(op.config)
        key = (mission.number, op.config)
        if learned is None or key in self._flagged:
            return []
        gap = abs(op.power_w - learned)
        if gap <= max(self._floor_w, self._tolerance * learned):
            return []
        self._flagged.add(key)
        return [Finding("drift", f"configuration {op.config}: learned {learned:.1f} W, observed {op.power_w:.1f} W")]
