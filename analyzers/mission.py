"""MissionAnalyzer: the mission is off track (a new mission has no plan; an instruction failed on an edge)."""

from __future__ import annotations

from arcus.analyzers.base import Finding
from arcus.runtime.domain.levels import ADAPTABLE, ADAPTIVE_LEVELS
from arcus.runtime.messages import ModelChange, OpBlockEdge, OpInstruction
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.progress import progress

__all__ = ["MissionAnalyzer"]


class MissionAnalyzer:
    """New mission without a plan -> ``new-mission``; a move failed for an obstacle -> block the edge, replan.

    A failure off any edge (a turn or a charge that cannot proceed) is ``stuck``: there is nothing to plan around.
    """

    name = "mission_analyzer"

    def __init__(self) -> None:
        self._planned_mission = 0

    def on_change(self, model: Knowledge, change: ModelChange) -> list[Finding]:
        """Return the finding this change calls for."""
        mission = model.mission
        if mission.level not in ADAPTIVE_LEVELS or mission.outcome:
            return []
        op = change.operation
        robot = model.robot
        if not mission.graph_id and robot.reported and robot.located and self._planned_mission != mission.number:
            # The first plan waits until the model knows the robot's charge and pose, whichever came first.
            self._planned_mission = mission.number
            return [Finding("new-mission", f"{mission.start} -> {' '.join(mission.targets)}")]
        if not (isinstance(op, OpInstruction) and op.graph_id == mission.graph_id and op.status == "failed"):
            return []
        if op.reason not in ADAPTABLE:
            return []
        where = progress(model)
        if where is None or where.frm == where.to:
            at = f"({model.robot.x:.1f}, {model.robot.y:.1f})"
            return [Finding("stuck", f"{op.reason} at {at}, not on an edge")]
        # An edge found blocked before is blocked again: re-asserting it makes it the latest the planner knows of.
        block = OpBlockEdge(a=where.frm, b=where.to, reason=op.reason)
        return [Finding("blocked-edge", f"{where.frm}-{where.to}: {op.reason}", (block,))]
