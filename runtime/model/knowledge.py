"""The Knowledge (Rainbow's model): robot state, mission, last instruction; and ``apply``, the only way to change it.

Pure and immutable: ``apply(knowledge, operation, sim_time)`` returns a new Knowledge one version on. The model
manager applies operations in the order it receives them and announces each change with that version, so the
order it consumed its inputs in is part of its output (and of the recording).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from arcus.runtime.messages import (
    FrontEntry,
    LearningState,
    OpBlockEdge,
    Operation,
    OpFront,
    OpInstruction,
    OpMission,
    OpObstacleSeen,
    OpOutcome,
    OpPlan,
    OpSetCharge,
    OpSetPose,
    OpTask,
    PlanStep,
    Rescue,
)

__all__ = ["Knowledge", "MissionState", "RobotState", "apply", "knowledge_from_json"]


@dataclass(frozen=True, slots=True)
class RobotState:
    """What the model believes of the robot."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    nearest: str = ""
    charge_mwh: float = 0.0
    charging: bool = False
    power_w: float = 0.0
    config: int = 0
    reported: bool = False  # the battery has been reported at least once
    located: bool = False  # the pose has been reported at least once
    obstacle_seen: tuple[float, float, float] | None = None  # (sim time, x, y) of the last obstacle in view


@dataclass(frozen=True, slots=True)
class MissionState:
    """The mission: targets in order, when each was reached, the plan running, blocked edges, the outcome.

    ``steps[i]`` says what instruction ``i`` of the running graph does (and where it ends); ``origin`` is the
    waypoint the graph starts from; ``plans`` counts the graphs sent after the first.
    """

    number: int = 0  # missions started so far, this one included
    start: str = ""
    targets: tuple[str, ...] = ()
    reached_at: tuple[float, ...] = ()
    level: str = "a"
    graph_id: str = ""
    steps: tuple[PlanStep, ...] = ()
    origin: str = ""
    blocked: tuple[tuple[str, str], ...] = ()
    plans: int = 0
    front: tuple[FrontEntry, ...] = ()
    observed: tuple[tuple[int, float], ...] = ()  # (configuration, watts) the battery showed, latest per config
    learning: LearningState | None = None
    rescue: Rescue | None = None  # the running plan goes below the floor to a station (no plan keeps the floor)

    def corrected_power(self) -> dict[int, float]:
        """The power to plan each front configuration at, correcting the learned model by what the battery showed.

        A configuration seen: the larger of its learned and its observed power. One not yet seen: its learned power
        plus the largest excess seen so far over a learned prediction (an optimistic model is likely optimistic
        everywhere; this keeps a replan from trying the next optimistic configuration, and the next).
        """
        learned = {e.config: e.power_w for e in self.front}
        seen = dict(self.observed)
        excess = max((w - learned[c] for c, w in seen.items() if c in learned), default=0.0)
        return {c: max(p, seen[c]) if c in seen else p + max(0.0, excess) for c, p in learned.items()}

    outcome: str = ""
    reason: str = ""
    ended_at: float | None = None

    @property
    def next_task(self) -> int:
        """Index of the next target to reach (``len(targets)`` when all are reached)."""
        return len(self.reached_at)


@dataclass(frozen=True, slots=True)
class Knowledge:
    """The whole model at one version."""

    version: int = 0
    sim_time: float = 0.0
    robot: RobotState = field(default_factory=RobotState)
    mission: MissionState = field(default_factory=MissionState)
    last_instruction: OpInstruction | None = None

    def to_json(self) -> dict[str, Any]:
        """Return the model as plain JSON data (the snapshot's body)."""
        data = asdict(self)
        data["last_instruction"] = self.last_instruction.model_dump() if self.last_instruction else None
        data["mission"]["front"] = [entry.model_dump() for entry in self.mission.front]
        data["mission"]["steps"] = [step.model_dump() for step in self.mission.steps]
        data["mission"]["learning"] = self.mission.learning.model_dump() if self.mission.learning else None
        data["mission"]["rescue"] = self.mission.rescue.model_dump() if self.mission.rescue else None
        return data


def _triple(value: Any) -> tuple[float, float, float] | None:
    return (float(value[0]), float(value[1]), float(value[2])) if value else None


def knowledge_from_json(data: dict[str, Any]) -> Knowledge:
    """Rebuild a Knowledge from :meth:`Knowledge.to_json` (a snapshot's body)."""
    mission = dict(data["mission"])
    for name in ("targets", "reached_at"):
        mission[name] = tuple(mission[name])
    mission["steps"] = tuple(PlanStep.model_validate(step) for step in mission["steps"])
    mission["blocked"] = tuple(tuple(edge) for edge in mission["blocked"])
    mission["front"] = tuple(FrontEntry.model_validate(entry) for entry in mission["front"])
    mission["observed"] = tuple((int(c), float(w)) for c, w in mission["observed"])
    mission["learning"] = LearningState.model_validate(mission["learning"]) if mission["learning"] else None
    mission["rescue"] = Rescue.model_validate(mission["rescue"]) if mission.get("rescue") else None
    last = data.get("last_instruction")
    return Knowledge(
        version=data["version"],
        sim_time=data["sim_time"],
        robot=RobotState(**{**data["robot"], "obstacle_seen": _triple(data["robot"]["obstacle_seen"])}),
        mission=MissionState(**mission),
        last_instruction=OpInstruction.model_validate(last) if last else None,
    )


def apply(model: Knowledge, operation: Operation, sim_time: float) -> Knowledge:
    """Return the model after ``operation``, one version on."""
    robot, mission, last = model.robot, model.mission, model.last_instruction
    match operation:
        case OpSetCharge():
            if not operation.charging and mission.targets and operation.power_w > 0:
                seen = tuple((c, w) for c, w in mission.observed if c != operation.config)
                mission = replace(mission, observed=tuple(sorted((*seen, (operation.config, operation.power_w)))))
            robot = replace(
                robot,
                charge_mwh=operation.charge_mwh,
                charging=operation.charging,
                power_w=operation.power_w,
                config=operation.config,
                reported=True,
            )
        case OpObstacleSeen():
            robot = replace(robot, obstacle_seen=(sim_time, operation.x, operation.y))
        case OpSetPose():
            robot = replace(
                robot, x=operation.x, y=operation.y, yaw=operation.yaw, nearest=operation.nearest, located=True
            )
        case OpInstruction():
            if operation.index >= 0:  # graph-level events (index -1) keep the last instruction's own event
                last = operation
            robot = replace(robot, x=operation.x, y=operation.y, charge_mwh=operation.charge_mwh)
        case OpMission():
            mission = MissionState(
                number=mission.number + 1,
                start=operation.start,
                targets=tuple(operation.targets),
                level=operation.level,
                graph_id=operation.graph_id,
                steps=tuple(operation.steps),
                origin=operation.origin or operation.start,
                front=tuple(operation.front),
                learning=operation.learning,
            )
        case OpPlan():
            mission = replace(
                mission,
                graph_id=operation.graph_id,
                steps=tuple(operation.steps),
                origin=operation.origin,
                plans=mission.plans + 1,
                front=tuple(operation.front) or mission.front,
                rescue=operation.rescue,
            )
        case OpFront():
            mission = replace(mission, front=tuple(operation.front))
        case OpBlockEdge():
            edge = (min(operation.a, operation.b), max(operation.a, operation.b))
            # Kept in the order found, the last the latest: an edge found blocked again moves to the end.
            mission = replace(mission, blocked=(*(e for e in mission.blocked if e != edge), edge))
        case OpTask():
            if operation.index == mission.next_task:
                mission = replace(mission, reached_at=(*mission.reached_at, sim_time))
        case OpOutcome():
            if not mission.outcome:
                mission = replace(mission, outcome=operation.outcome, reason=operation.reason, ended_at=sim_time)
    # A mission starts the model's time again (the robot was reset to 0 for it): else the last mission's end, or a
    # timeout, would stay the model's time and end every later mission on the daemon at once.
    now = sim_time if isinstance(operation, OpMission) else max(model.sim_time, sim_time)
    return Knowledge(model.version + 1, now, robot, mission, last)
