"""Following the model from outside the loop: a replica kept by applying every announced change with ``apply``."""

from __future__ import annotations

from arcus.runtime.messages import ModelChange
from arcus.runtime.model.knowledge import Knowledge, apply

__all__ = ["Replica"]


class Replica:
    """A copy of the model rebuilt from ``model/changes`` (in version order, each at its operation's time)."""

    def __init__(self) -> None:
        self.model = Knowledge()

    def apply(self, change: ModelChange) -> Knowledge:
        """Apply one announced change; return the model after it."""
        self.model = apply(self.model, change.operation, change.op_sim_time)
        return self.model
