"""Where the robot is in its plan, read off the Knowledge: the instruction under way and the edge it is on."""

from __future__ import annotations

from dataclasses import dataclass

from arcus.runtime.model.knowledge import Knowledge

__all__ = ["Progress", "progress"]


@dataclass(frozen=True, slots=True)
class Progress:
    """The running graph's progress.

    Attributes:
        index: the instruction under way, or the next to start.
        frm: the waypoint the robot last stood at (the start of the edge it is on).
        to: the waypoint instruction ``index`` ends at.
        stopped: the robot is not driving: the instruction failed or was cancelled mid-edge, or none has started.
    """

    index: int
    frm: str
    to: str
    stopped: bool


def progress(model: Knowledge) -> Progress | None:
    """Return the progress of the mission's running graph, or None when there is no graph."""
    mission = model.mission
    moves = [step.to for step in mission.steps]
    if not moves:
        return None
    last = model.last_instruction
    if last is None or last.graph_id != mission.graph_id:
        return Progress(0, mission.origin, moves[0], stopped=True)
    i = min(last.index, len(moves) - 1)
    before = moves[i - 1] if i > 0 else mission.origin
    if last.status == "succeeded":
        nxt = min(i + 1, len(moves) - 1)
        return Progress(i + 1, moves[i], moves[nxt], stopped=i + 1 >= len(moves))
    return Progress(i, before, moves[i], stopped=last.status != "started")
