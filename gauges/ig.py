"""InstructionGauge: instruction-graph reports -> instruction operations."""

from __future__ import annotations

import math

from arcus.gauges.base import EVENT_AHEAD_S, SimTimeGuard, op, require
from arcus.runtime.messages import IgReport, Message, OpInstruction

__all__ = ["InstructionGauge"]


class InstructionGauge:
    """``probe/ig`` -> ``gauge/ops`` (instruction)."""

    name = "ig_gauge"
    layer = "gauge"
    input_key = "probe/ig"
    input_type = IgReport

    def __init__(self, since: float = 0.0, max_ahead_s: float = EVENT_AHEAD_S) -> None:
        """``since``: the sim time to measure the first report from (the model's, on a restart)."""
        self._time = SimTimeGuard(max_ahead_s, since)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, IgReport)
        self._time.check(message, "probe/ig")
        require(bool(message.graph_id), "probe/ig", "graph_id", "empty")
        require(math.isfinite(message.x) and math.isfinite(message.y), "probe/ig", "x", "not finite")
        operation = OpInstruction(
            graph_id=message.graph_id,
            index=message.index,
            status=message.status,
            reason=message.reason,
            x=message.x,
            y=message.y,
            charge_mwh=message.charge_mwh,
        )
        self._time.accept(message)
        return op(message.sim_time, operation)
