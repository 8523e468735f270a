"""InstructionGauge: instruction-graph reports -> instruction operations."""

from __future__ import annotations

import math

from arcus.gauges.base import EVENT_AHEAD_S, Gauge, require
from arcus.runtime.messages import IgReport, Message, Operation, OpInstruction

__all__ = ["InstructionGauge"]


class InstructionGauge(Gauge):
    """``probe/ig`` -> ``gauge/ops`` (instruction)."""

    name = "ig_gauge"
    input_key = "probe/ig"
    input_type = IgReport
    max_ahead_s = EVENT_AHEAD_S

    def translate(self, message: Message) -> Operation:
        """A graph id and a finite position."""
        assert isinstance(message, IgReport)
        require(bool(message.graph_id), "probe/ig", "graph_id", "empty")
        require(math.isfinite(message.x) and math.isfinite(message.y), "probe/ig", "x", "not finite")
        return OpInstruction(
            graph_id=message.graph_id,
            index=message.index,
            status=message.status,
            reason=message.reason,
            x=message.x,
            y=message.y,
            charge_mwh=message.charge_mwh,
        )
