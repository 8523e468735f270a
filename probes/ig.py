"""InstructionProbe: every instruction-graph event, as it happens."""

from __future__ import annotations

from arcus.runtime.messages import IgEvent, IgReport, Message

__all__ = ["InstructionProbe"]


class InstructionProbe:
    """``sim/ig`` -> ``probe/ig``."""

    name = "ig_probe"
    layer = "probe"
    input_key = "sim/ig"
    input_type = IgEvent

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Report every event."""
        assert isinstance(message, IgEvent)
        report = IgReport(
            sim_time=message.sim_time,
            graph_id=message.graph_id,
            index=message.index,
            instruction=message.instruction,
            status=message.status,
            reason=message.reason,
            x=message.x,
            y=message.y,
            charge_mwh=message.charge_mwh,
        )
        return [("probe/ig", report)]
