"""BatteryProbe: the battery every sim second, and at once on an event (charging, empty, graph ended)."""

from __future__ import annotations

from arcus.probes.base import PeriodicReporter
from arcus.runtime.messages import Battery, BatteryReport, Message

__all__ = ["BatteryProbe"]


class BatteryProbe:
    """``sim/battery`` -> ``probe/battery``."""

    name = "battery_probe"
    layer = "probe"
    input_key = "sim/battery"
    input_type = Battery

    def __init__(self, period_s: float = 1.0) -> None:
        self._period = PeriodicReporter(period_s)
        self._charging: bool | None = None
        self._empty = False

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Report on the period, or on an event."""
        assert isinstance(message, Battery)
        event = ""
        if self._charging is not None and message.charging != self._charging:
            event = "charging-started" if message.charging else "charging-stopped"
        if message.charge_mwh <= 0.0 and not self._empty:
            event = "empty"
        if not event and message.reason == "event":
            event = "robot-event"
        self._charging = message.charging
        self._empty = message.charge_mwh <= 0.0
        if not self._period.due(message.sim_time) and not event:
            return []
        report = BatteryReport(
            sim_time=message.sim_time,
            charge_mwh=message.charge_mwh,
            capacity_mwh=message.capacity_mwh,
            charging=message.charging,
            power_w=message.power_w,
            config=message.config,
            event=event or "period",
        )
        return [("probe/battery", report)]
