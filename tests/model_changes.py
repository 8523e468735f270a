"""Model changes as the model manager announces them, for the unit tests of what consumes them."""

from __future__ import annotations

from arcus.runtime.messages import ModelChange, Operation


def model_change(
    operation: Operation, sim_time: float, *, version: int = 1, source: str = "g", seq: int = 1
) -> ModelChange:
    """``operation``, applied at ``sim_time`` as model ``version``, from ``source``'s ``seq``-th ``gauge/ops``."""
    return ModelChange(
        sim_time=sim_time,
        version=version,
        operation=operation,
        op_sim_time=sim_time,
        from_key="gauge/ops",
        from_source=source,
        from_seq=seq,
    )
