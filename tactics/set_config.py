"""SetConfigTactic: switch the robot to a configuration now (``effect/set_config``).

The executor's plans change configuration inside their graphs (a ``SetConfig`` instruction, CP1's way), so they
need no tactic of their own; this one is the robot's direct effect, for a switch outside a graph.
"""

from __future__ import annotations

from arcus.runtime.loop.flow import Flow
from arcus.runtime.messages import SetConfig
from arcus.tactics.base import Outcome, Status, Tactic

__all__ = ["SetConfigTactic"]

_TIMEOUT_S = 10.0


class SetConfigTactic(Tactic):
    """Switch to configuration ``config`` (its id, the bitmask over the options); done once the robot accepts."""

    name = "set-config"

    def __init__(self, config: int) -> None:
        super().__init__()
        self.config = config

    def start(self, now: float) -> Flow[Outcome]:
        """Ask the robot to switch at sim time ``now``; a switch is finished as soon as it is taken."""
        outcome = yield from self._asked("effect/set_config", SetConfig(sim_time=now, config=self.config), _TIMEOUT_S)
        if outcome is Outcome.DONE:
            self.status = Status.SUCCESS
        return outcome
