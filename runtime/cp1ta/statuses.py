"""What the test adapter tells the harness, read off the model: status messages, the plan, the tasks finished.

Pure: the model (a :class:`Replica` of it) and the loop's messages in, status bodies out. The plan a status carries
is the running plan's waypoints to the *next* target, as RoboTest's harness reads it (it scores a task by the last
waypoint of the plan it holds, and places obstacles along it): for ``live`` and ``at-waypoint`` it starts at the
waypoint the robot stands at, for ``adapt-done`` at the waypoint the robot heads to (RoboTest measures from the robot
to the plan's first waypoint after an adaptation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from arcus.runtime.cp1ta.contract import StatusCode, StatusParams, TaskFinished
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.messages import ModelChange, OpMission, OpPlan, OpTask, PlanMessage, Problem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.progress import progress

__all__ = ["StatusTracker", "charge_int", "plan_to_target", "where"]


def _dedupe(names: list[str]) -> list[str]:
    out: list[str] = []
    for name in names:
        if not out or out[-1] != name:
            out.append(name)
    return out


def plan_to_target(model: Knowledge, *, heading: bool = False) -> list[str]:
    """The running plan's waypoints from the robot to the next target (``heading``: without the one behind it).

    After the last target, or with no plan running, the waypoint the robot is nearest to alone (or nothing).
    """
    mission = model.mission
    where_now = progress(model)
    if where_now is None or mission.next_task >= len(mission.targets):
        return [model.robot.nearest] if model.robot.nearest else []
    moves = [step.to for step in mission.steps]
    target = mission.targets[mission.next_task]
    try:
        end = moves.index(target, where_now.index)
    except ValueError:
        end = len(moves) - 1
    names = moves[where_now.index : end + 1]
    if not heading:
        names = [where_now.frm, *names]
    return _dedupe(names)


def charge_int(charge_mwh: float) -> int:
    """A charge as the contract's integer mWh: rounded down, never below 0 (it may not exceed the real charge)."""
    return max(0, math.floor(charge_mwh)) if math.isfinite(charge_mwh) else 0


def where(model: Knowledge, env: EnvMap, start: str, capacity_mwh: float) -> tuple[float, float, int, int]:
    """(x, y, charge, sim-time) of the robot in the model; before any report, the start waypoint and a full battery."""
    robot = model.robot
    wp = env.waypoints[start]
    heard = model.last_instruction is not None  # an instruction's event carries the pose and the charge too
    x, y = (robot.x, robot.y) if robot.located or heard else (wp.x, wp.y)
    charge = robot.charge_mwh if robot.reported or heard else capacity_mwh
    return x, y, charge_int(charge), math.floor(model.sim_time)


@dataclass
class StatusTracker:
    """Follows the model and the loop's problems and plans; returns the status messages each one calls for.

    ``at-waypoint`` once per task reached (with the robot's position then); ``charging-started`` and
    ``charging-done`` as the battery starts and stops charging; ``adapt-started`` when a problem is raised about the
    running plan, ``adapt-done`` when a plan answers it, and the pair together when the plan to the next target
    changes without a problem (level c's first plan differing from the shortest path ``live`` announced, a reactive
    charge stop).
    """

    env: EnvMap
    start: str
    capacity_mwh: float
    started: bool = False
    announced: list[str] = field(default_factory=list)  # the plan the harness holds (the robot-first form)
    adapting: str = ""  # the graph a problem was raised about, until a plan answers it
    charging: bool = False
    reached: int = 0
    graph_id: str = ""
    finished: list[TaskFinished] = field(default_factory=list)

    def _status(self, code: StatusCode, model: Knowledge, plan: list[str] | None = None) -> StatusParams:
        x, y, charge, sim_time = where(model, self.env, self.start, self.capacity_mwh)
        return StatusParams(status=code, x=x, y=y, charge=charge, sim_time=sim_time, plan=plan)

    def live(self, model: Knowledge, targets: tuple[str, ...]) -> StatusParams:
        """The ``live`` status: the robot placed, the shortest path to the first target as the plan."""
        path = self.env.shortest_path(self.start, targets[0]) or [self.start, targets[0]]
        self.announced = list(path)
        return self._status("live", model, list(path))

    def on_change(self, model: Knowledge, change: ModelChange) -> list[StatusParams]:
        """The statuses one model change calls for (``model`` is the model after it)."""
        out: list[StatusParams] = []
        if not self.started or (model.mission.outcome and not isinstance(change.operation, OpTask)):
            return out
        robot = model.robot
        if robot.reported and robot.charging != self.charging:
            self.charging = robot.charging
            out.append(self._status("charging-started" if robot.charging else "charging-done", model))
        op = change.operation
        if isinstance(op, OpTask) and model.mission.next_task > self.reached:
            self.reached = model.mission.next_task
            when = model.mission.reached_at[-1]
            x, y, _, _ = where(model, self.env, self.start, self.capacity_mwh)
            self.finished.append(TaskFinished(x=x, y=y, sim_time=math.floor(when), name=op.target))
            self.announced = plan_to_target(model)
            out.append(self._status("at-waypoint", model, list(self.announced)))
        elif isinstance(op, OpPlan | OpMission) and model.mission.graph_id != self.graph_id:
            self.graph_id = model.mission.graph_id
            plan = plan_to_target(model)
            if self.adapting or plan != self.announced:
                if not self.adapting:
                    out.append(self._status("adapt-started", model))
                self.adapting = ""
                self.announced = plan
                out.append(self._status("adapt-done", model, plan_to_target(model, heading=True)))
        return out

    def on_problem(self, model: Knowledge, problem: Problem) -> list[StatusParams]:
        """``adapt-started`` for a problem about the running plan (once until a plan answers)."""
        mission = model.mission
        if not self.started or mission.outcome or self.adapting or problem.graph_id != mission.graph_id:
            return []
        if not problem.graph_id:  # the first plan (level c plans at the start): no adaptation yet
            return []
        self.adapting = problem.graph_id or "<first>"
        return [self._status("adapt-started", model)]

    def on_plan(self, model: Knowledge, plan: PlanMessage) -> list[StatusParams]:
        """``adapt-done`` for a plan that answers the problem without replacing the running one."""
        if not self.adapting or plan.for_graph != self.adapting or plan.status not in ("unchanged", "infeasible"):
            return []
        self.adapting = ""
        return [self._status("adapt-done", model, plan_to_target(model, heading=True))]
