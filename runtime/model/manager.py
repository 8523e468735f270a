"""ModelManager: the only writer of the Knowledge. Applies each operation it is given and announces the change.

Pure: the loop (``runtime/loop/dataflow.py``) hands it the operations of ``gauge/ops``, ``analysis/ops`` and
``tactic/ops`` in the loop's one order, so the version sequence is a function of the loop's inputs. Each change
is stamped with the model's time (never behind the last), and carries the operation's own time beside it.
"""

from __future__ import annotations

from arcus.runtime.messages import ModelChange, ModelOp, Snapshot
from arcus.runtime.model.knowledge import Knowledge, apply

__all__ = ["COMPONENT", "ModelManager"]

COMPONENT = "model_manager"


class ModelManager:
    """Holds the model; ``apply`` one operation at a time; ``snapshot`` answers ``model/snapshot``."""

    name = COMPONENT

    def __init__(self) -> None:
        self.model = Knowledge()

    def apply(self, key: str, request: ModelOp) -> ModelChange:
        """Apply ``request`` (from ``key``, relative) and return the change to announce."""
        self.model = apply(self.model, request.operation, request.sim_time)
        return ModelChange(
            sim_time=self.model.sim_time,
            op_sim_time=request.sim_time,
            version=self.model.version,
            operation=request.operation,
            from_key=key,
            from_source=request.source,
            from_seq=request.seq,
        )

    def follow(self, change: ModelChange) -> Knowledge:
        """Apply a change another manager announced (the model manager in a process of its own: this one is the
        loop's copy); return the model after it."""
        self.model = apply(self.model, change.operation, change.op_sim_time)
        return self.model

    def snapshot(self) -> Snapshot:
        """The whole model now."""
        return Snapshot(sim_time=self.model.sim_time, version=self.model.version, model=self.model.to_json())
