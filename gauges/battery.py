"""BatteryGauge: battery reports -> set-charge operations."""

from __future__ import annotations

from gauges.base import op, require, require_finite
from runtime.messages import BatteryReport, Message, OpSetCharge

__all__ = ["BatteryGauge"]


class BatteryGauge:
    """``probe/battery`` -> ``gauge/ops`` (set-charge)."""

    name = "battery_gauge"
    layer = "gauge"
    input_key = "probe/battery"
    input_type = BatteryReport

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, BatteryReport)
        require_finite(message, "probe/battery", "charge_mwh")
        require(
            0.0 <= message.charge_mwh <= message.capacity_mwh,
            "probe/battery",
            "charge_mwh",
            f"{message.charge_mwh} is outside 0..{message.capacity_mwh}",
        )
        operation = OpSetCharge(
            charge_mwh=message.charge_mwh,
            charging=message.charging,
            power_w=message.power_w,
            config=message.config,
        )
        return op(message.sim_time, operation)
