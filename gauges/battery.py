"""BatteryGauge: battery reports -> set-charge operations."""

from __future__ import annotations

from arcus.gauges.base import PERIODIC_AHEAD_S, SimTimeGuard, op, require, require_finite
from arcus.runtime.messages import BatteryReport, Message, OpSetCharge

__all__ = ["BatteryGauge"]


class BatteryGauge:
    """``probe/battery`` -> ``gauge/ops`` (set-charge)."""

    name = "battery_gauge"
    layer = "gauge"
    input_key = "probe/battery"
    input_type = BatteryReport

    def __init__(self, since: float = 0.0, max_ahead_s: float = PERIODIC_AHEAD_S) -> None:
        """``since``: the sim time to measure the first report from (the model's, on a restart)."""
        self._time = SimTimeGuard(max_ahead_s, since)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, BatteryReport)
        self._time.check(message, "probe/battery")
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
        self._time.accept(message)
        return op(message.sim_time, operation)
