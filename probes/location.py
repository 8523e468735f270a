"""LocationProbe: the pose and nearest waypoint every sim second."""

from __future__ import annotations

from arcus.probes.base import PeriodicReporter
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.messages import LocationReport, Message, Pose

__all__ = ["LocationProbe"]


class LocationProbe:
    """``sim/pose`` -> ``probe/location``."""

    name = "location_probe"
    layer = "probe"
    input_key = "sim/pose"
    input_type = Pose

    def __init__(self, env: EnvMap, period_s: float = 1.0) -> None:
        self._env = env
        self._period = PeriodicReporter(period_s)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Report on the period."""
        assert isinstance(message, Pose)
        if not self._period.due(message.sim_time):
            return []
        nearest, distance = self._env.nearest_waypoint(message.x, message.y)
        report = LocationReport(
            sim_time=message.sim_time,
            x=message.x,
            y=message.y,
            yaw=message.yaw,
            speed=message.speed,
            nearest=nearest,
            distance_m=distance,
        )
        return [("probe/location", report)]
