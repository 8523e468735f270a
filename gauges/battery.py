"""BatteryGauge: battery reports -> set-charge operations."""

from __future__ import annotations

from arcus.gauges.base import Gauge, require, require_finite
from arcus.runtime.messages import BatteryReport, Message, Operation, OpSetCharge

__all__ = ["BatteryGauge"]


class BatteryGauge(Gauge):
    """``probe/battery`` -> ``gauge/ops`` (set-charge)."""

    name = "battery_gauge"
    input_key = "probe/battery"
    input_type = BatteryReport

    def translate(self, message: Message) -> Operation:
        """A finite charge within the battery's capacity."""
        assert isinstance(message, BatteryReport)
        require_finite(message, "probe/battery", "charge_mwh")
        require(
            0.0 <= message.charge_mwh <= message.capacity_mwh,
            "probe/battery",
            "charge_mwh",
            f"{message.charge_mwh} is outside 0..{message.capacity_mwh}",
        )
        return OpSetCharge(
            charge_mwh=message.charge_mwh,
            charging=message.charging,
            power_w=message.power_w,
            config=message.config,
        )
