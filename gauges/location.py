"""LocationGauge: location reports -> set-pose operations."""

from __future__ import annotations

from gauges.base import op, require_finite
from runtime.messages import LocationReport, Message, OpSetPose

__all__ = ["LocationGauge"]


class LocationGauge:
    """``probe/location`` -> ``gauge/ops`` (set-pose)."""

    name = "location_gauge"
    layer = "gauge"
    input_key = "probe/location"
    input_type = LocationReport

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, LocationReport)
        require_finite(message, "probe/location", "x", "y", "yaw")
        operation = OpSetPose(
            x=message.x, y=message.y, yaw=message.yaw, nearest=message.nearest, distance_m=message.distance_m
        )
        return op(message.sim_time, operation)
