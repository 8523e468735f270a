"""Pure mission logic: the route graph of a mission, and the tracker that decides tasks and the outcome."""

from __future__ import annotations

import itertools
import math

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.levels import ADAPTABLE, ADAPTIVE_LEVELS
from arcus.runtime.messages import Instruction, Operation, OpInstruction, OpOutcome, OpTask, TaskResult
from arcus.runtime.model.knowledge import Knowledge

__all__ = ["MissionTracker", "route_instructions", "route_path", "task_results"]


def task_results(model: Knowledge) -> list[TaskResult]:
    """The mission's targets in order, each with when it was reached (None: not yet)."""
    mission = model.mission
    return [
        TaskResult(target=t, reached_at=mission.reached_at[i] if i < len(mission.reached_at) else None)
        for i, t in enumerate(mission.targets)
    ]


def route_path(env: EnvMap, start: str, targets: list[str]) -> list[str] | None:
    """Return the waypoints of the shortest route through the targets in order, start first; None if unreachable."""
    legs = env.path_through(start, targets)
    if legs is None:
        return None
    return [start] + [node for leg in legs for node in leg[1:]]


def route_instructions(env: EnvMap, path: list[str], speed: float) -> list[Instruction]:
    """Return one MoveAbsH per step of ``path``; each move ends facing the direction it travelled."""
    moves = []
    for a, b in itertools.pairwise(path):
        wb = env.waypoints[b]
        moves.append(Instruction("MoveAbsH", (wb.x, wb.y, speed, round(env.heading(a, b), 4))))
    return moves


class MissionTracker:
    """Decides, from model changes, when a task is reached and how the mission ends.

    A task counts when an instruction of the mission's graph succeeds with the robot within ``task_radius_m`` of
    the next target (CP1's rule: the robot stopped within 2 m of it).
    """

    def __init__(self, env: EnvMap, task_radius_m: float, timeout_s: float) -> None:
        self._env = env
        self._radius = task_radius_m
        self._timeout = timeout_s
        self._tasks_emitted = 0
        self._ended = False

    def on_change(self, model: Knowledge, operation: Operation) -> list[Operation]:
        """Return the operations this change calls for (tasks reached, the outcome)."""
        mission = model.mission
        if self._ended or mission.outcome or not mission.targets:
            return []
        out: list[Operation] = []
        next_task = max(mission.next_task, self._tasks_emitted)
        if model.sim_time > self._timeout:
            return self._end("other-outcome", f"mission timeout after {self._timeout:g} sim s")
        if not isinstance(operation, OpInstruction) or operation.graph_id != mission.graph_id:
            return out
        if operation.status == "succeeded" and next_task < len(mission.targets):
            target = self._env.waypoints[mission.targets[next_task]]
            if math.hypot(target.x - operation.x, target.y - operation.y) <= self._radius:
                out.append(OpTask(index=next_task, target=target.id))
                self._tasks_emitted = next_task + 1
                next_task += 1
        elif operation.status == "graph-done":
            if next_task >= len(mission.targets):
                out += self._end("at-goal", "")
            else:
                out += self._end("other-outcome", f"graph ended with {len(mission.targets) - next_task} tasks left")
        elif operation.status == "graph-failed":
            if operation.reason == "out-of-battery":
                out += self._end("out-of-battery", "the battery ran out")
            elif not (mission.level in ADAPTIVE_LEVELS and operation.reason in ADAPTABLE):
                out += self._end("other-outcome", f"instruction failed: {operation.reason}")
        return out

    def _end(self, outcome: str, reason: str) -> list[Operation]:
        self._ended = True
        return [OpOutcome(outcome=outcome, reason=reason)]  # type: ignore[arg-type]
