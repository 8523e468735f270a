"""LocationGauge: location reports -> set-pose operations."""

from __future__ import annotations

from arcus.gauges.base import PERIODIC_AHEAD_S, SimTimeGuard, op, require_finite
from arcus.runtime.messages import LocationReport, Message, OpSetPose

__all__ = ["LocationGauge"]


class LocationGauge:
    """``probe/location`` -> ``gauge/ops`` (set-pose)."""

    name = "location_gauge"
    layer = "gauge"
    input_key = "probe/location"
    input_type = LocationReport

    def __init__(self, since: float = 0.0, max_ahead_s: float = PERIODIC_AHEAD_S) -> None:
        """``since``: the sim time to measure the first report from (the model's, on a restart)."""
        self._time = SimTimeGuard(max_ahead_s, since)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, LocationReport)
        self._time.check(message, "probe/location")
        require_finite(message, "probe/location", "x", "y", "yaw")
        operation = OpSetPose(
            x=message.x, y=message.y, yaw=message.yaw, nearest=message.nearest, distance_m=message.distance_m
        )
        self._time.accept(message)
        return op(message.sim_time, operation)
