"""ScanProbe: obstacles the ray-cast scan sees, reported at once (and once a sim second while they stay in view)."""

from __future__ import annotations

import math

from arcus.probes.base import PeriodicReporter
from arcus.runtime.messages import Message, ObstacleReport, Scan

__all__ = ["ScanProbe"]


class ScanProbe:
    """``sim/scan`` -> ``probe/obstacle`` when a ray hits an obstacle."""

    name = "scan_probe"
    layer = "probe"
    input_key = "sim/scan"
    input_type = Scan

    def __init__(self, period_s: float = 1.0) -> None:
        self._period = PeriodicReporter(period_s)
        self._in_view = False

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Report the nearest obstacle hit: when one comes into view, then on the period."""
        assert isinstance(message, Scan)
        hits = [(r, i) for i, (r, hit) in enumerate(zip(message.ranges, message.intensities, strict=True)) if hit > 0]
        if not hits:
            self._in_view = False
            return []
        new = not self._in_view
        self._in_view = True
        if not self._period.due(message.sim_time) and not new:
            return []
        rng, i = min(hits)
        n = len(message.ranges)
        bearing = message.start_angle + (message.end_angle - message.start_angle) * (i / (n - 1) if n > 1 else 0.0)
        q = message.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        p = message.pose.position
        report = ObstacleReport(
            sim_time=message.sim_time,
            range_m=rng,
            bearing_rad=bearing,
            x=p.x + rng * math.cos(yaw + bearing),
            y=p.y + rng * math.sin(yaw + bearing),
            event="seen" if new else "period",
        )
        return [("probe/obstacle", report)]
