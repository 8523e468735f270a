"""The simulated battery: pure arithmetic in mWh over sim seconds."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MWH_PER_WATT_SECOND", "BatteryState"]

#: 1 W for 1 s is 1 J = 1000/3600 mWh.
MWH_PER_WATT_SECOND = 1000.0 / 3600.0


@dataclass(frozen=True, slots=True)
class BatteryState:
    """Charge and capacity in mWh; ``charging`` while standing at a station under a Charge instruction."""

    charge_mwh: float
    capacity_mwh: float
    charging: bool = False

    def drain(self, power_w: float, dt: float) -> BatteryState:
        """Return the state after drawing ``power_w`` for ``dt`` seconds; never below 0."""
        # Built directly rather than through dataclasses.replace: the physics thread drains every step (17,500 times in
        # the default mission), and replace's field copying was a tenth of the engine's own time.
        return BatteryState(
            max(0.0, self.charge_mwh - power_w * dt * MWH_PER_WATT_SECOND), self.capacity_mwh, self.charging
        )

    def charge(self, rate_mwh_per_s: float, dt: float, until_mwh: float) -> BatteryState:
        """Return the state after charging at ``rate`` for ``dt`` seconds, up to ``until`` and the capacity."""
        top = min(until_mwh, self.capacity_mwh)
        return BatteryState(
            max(self.charge_mwh, min(top, self.charge_mwh + rate_mwh_per_s * dt)), self.capacity_mwh, self.charging
        )

    @property
    def empty(self) -> bool:
        """Whether the battery is flat."""
        return self.charge_mwh <= 0.0
