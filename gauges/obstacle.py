"""ObstacleGauge: obstacle reports -> obstacle-seen operations."""

from __future__ import annotations

from gauges.base import op, require, require_finite
from runtime.messages import Message, ObstacleReport, OpObstacleSeen

__all__ = ["ObstacleGauge"]


class ObstacleGauge:
    """``probe/obstacle`` -> ``gauge/ops`` (obstacle-seen)."""

    name = "obstacle_gauge"
    layer = "gauge"
    input_key = "probe/obstacle"
    input_type = ObstacleReport

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, ObstacleReport)
        require_finite(message, "probe/obstacle", "x", "y", "range_m")
        require(message.range_m >= 0, "probe/obstacle", "range_m", "negative")
        return op(message.sim_time, OpObstacleSeen(x=message.x, y=message.y, range_m=message.range_m))
