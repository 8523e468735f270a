"""LocationGauge: location reports -> set-pose operations."""

from __future__ import annotations

from arcus.gauges.base import Gauge, require_finite
from arcus.runtime.messages import LocationReport, Message, Operation, OpSetPose

__all__ = ["LocationGauge"]


class LocationGauge(Gauge):
    """``probe/location`` -> ``gauge/ops`` (set-pose)."""

    name = "location_gauge"
    input_key = "probe/location"
    input_type = LocationReport

    def translate(self, message: Message) -> Operation:
        """A finite pose."""
        assert isinstance(message, LocationReport)
        require_finite(message, "probe/location", "x", "y", "yaw")
        return OpSetPose(
            x=message.x, y=message.y, yaw=message.yaw, nearest=message.nearest, distance_m=message.distance_m
        )
