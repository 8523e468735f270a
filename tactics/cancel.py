"""CancelTactic: stop the robot's running graph (``effect/cancel``)."""

from __future__ import annotations

from arcus.runtime.loop.flow import Flow
from arcus.runtime.messages import Cancel
from arcus.tactics.base import Outcome, Tactic

__all__ = ["CancelTactic"]

#: How long the robot has to answer a cancel (wall seconds, the network round trip only).
CANCEL_TIMEOUT_S = 2.0


class CancelTactic(Tactic):
    """Cancel whatever graph the robot runs; the robot reports it ``graph-cancelled`` and stops."""

    name = "cancel"

    def start(self, now: float) -> Flow[Outcome]:
        """Ask the robot to cancel at sim time ``now``."""
        return (yield from self._asked("effect/cancel", Cancel(sim_time=now), CANCEL_TIMEOUT_S))
