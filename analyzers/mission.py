"""MissionAnalyzer: the mission is off track (a new mission has no plan; an instruction failed on an edge)."""

from __future__ import annotations

import itertools

from arcus.analyzers.base import Finding
from arcus.runtime.domain.levels import ADAPTABLE, ADAPTIVE_LEVELS
from arcus.runtime.messages import FLEET_REASON, ModelChange, OpBlockEdge, OpInstruction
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
        if isinstance(op, OpBlockEdge) and op.reason.startswith(FLEET_REASON):
            return self._fleet_blocked(model, op)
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

    @staticmethod
    def _fleet_blocked(model: Knowledge, op: OpBlockEdge) -> list[Finding]:
        """Another robot found an edge blocked: a problem if what is left of the running plan drives it."""
        where = progress(model)
        if where is None:
            return []
        ahead = [where.frm, where.to, *(s.to for s in model.mission.steps[where.index + 1 :] if s.kind == "move")]
        edges = {frozenset(pair) for pair in itertools.pairwise(ahead) if pair[0] != pair[1]}
        if frozenset((op.a, op.b)) not in edges:
            return []
        return [Finding("fleet-blocked-edge", f"{op.a}-{op.b}: {op.reason}")]
