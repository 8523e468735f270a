"""ObstacleGauge: obstacle reports -> obstacle-seen operations."""

from __future__ import annotations

from arcus.gauges.base import EVENT_AHEAD_S, Gauge, require, require_finite
from arcus.runtime.messages import Message, ObstacleReport, Operation, OpObstacleSeen

__all__ = ["ObstacleGauge"]


class ObstacleGauge(Gauge):
    """``probe/obstacle`` -> ``gauge/ops`` (obstacle-seen)."""

    name = "obstacle_gauge"
    input_key = "probe/obstacle"
    input_type = ObstacleReport
    max_ahead_s = EVENT_AHEAD_S

    def translate(self, message: Message) -> Operation:
        """A finite position and a range not negative."""
        assert isinstance(message, ObstacleReport)
        require_finite(message, "probe/obstacle", "x", "y", "range_m")
        require(message.range_m >= 0, "probe/obstacle", "range_m", "negative")
        return OpObstacleSeen(x=message.x, y=message.y, range_m=message.range_m)
