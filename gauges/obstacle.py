"""ObstacleGauge: obstacle reports -> obstacle-seen operations."""

from __future__ import annotations

from arcus.gauges.base import EVENT_AHEAD_S, SimTimeGuard, op, require, require_finite
from arcus.runtime.messages import Message, ObstacleReport, OpObstacleSeen

__all__ = ["ObstacleGauge"]


class ObstacleGauge:
    """``probe/obstacle`` -> ``gauge/ops`` (obstacle-seen)."""

    name = "obstacle_gauge"
    layer = "gauge"
    input_key = "probe/obstacle"
    input_type = ObstacleReport

    def __init__(self, since: float = 0.0, max_ahead_s: float = EVENT_AHEAD_S) -> None:
        """``since``: the sim time to measure the first report from (the model's, on a restart)."""
        self._time = SimTimeGuard(max_ahead_s, since)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, ObstacleReport)
        self._time.check(message, "probe/obstacle")
        require_finite(message, "probe/obstacle", "x", "y", "range_m")
        require(message.range_m >= 0, "probe/obstacle", "range_m", "negative")
        self._time.accept(message)
        return op(message.sim_time, OpObstacleSeen(x=message.x, y=message.y, range_m=message.range_m))
