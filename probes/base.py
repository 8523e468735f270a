"""What a probe is, and its lifecycle.

A probe watches one stream of the robot's raw telemetry (``sim/*``) and reports on a sim-time period or on an
event. It is a pure :class:`arcus.runtime.loop.stage.Stage`:

- ``__init__``: configuration only (period, map); no bus, no I/O.
- start: ``run_stage`` subscribes it to its input key and sets ``ready`` once subscribed.
- per message: ``step`` is fast and synchronous; it sees only the message (its sim time included), so the
  same inputs give the same reports, live or in replay. A malformed input is rejected, counted and logged.
- shutdown: cancelling ``run_stage`` undeclares the subscriber; a probe holds nothing to release.
"""

from __future__ import annotations

__all__ = ["PeriodicReporter"]


class PeriodicReporter:
    """Decides when a periodic report is due: at the first message, then every ``period`` sim seconds, and at once
    when sim time goes back before the last report (a reset restarts it at 0: the next mission on a daemon)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._next = 0.0

    def due(self, sim_time: float) -> bool:
        """Return whether a report is due at ``sim_time`` (and, if so, schedule the next)."""
        restarted = sim_time + 1e-9 < self._next - self.period_s
        if sim_time + 1e-9 < self._next and not restarted:
            return False
        self._next = sim_time + self.period_s
        return True
