"""Model operations (``*/ops``), the manager's changes (``model/changes``), snapshots, and the analyzers' problems."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.messages.base import Frozen, Message
from arcus.runtime.messages.plans import FrontEntry, LearningState, PlanStep, ProblemKind, Rescue
from arcus.runtime.messages.telemetry import IgStatus

__all__ = [
    "ModelChange",
    "ModelOp",
    "OpBlockEdge",
    "OpFront",
    "OpInstruction",
    "OpMission",
    "OpObstacleSeen",
    "OpOutcome",
    "OpPlan",
    "OpSetCharge",
    "OpSetPose",
    "OpTask",
    "Operation",
    "Problem",
    "Snapshot",
    "SnapshotRequest",
]


class OpSetCharge(Frozen):
    """Set the robot's charge."""

    op: Literal["set-charge"] = "set-charge"
    charge_mwh: float
    charging: bool
    power_w: float
    config: int


class OpSetPose(Frozen):
    """Set the robot's pose."""

    op: Literal["set-pose"] = "set-pose"
    x: float
    y: float
    yaw: float
    nearest: str
    distance_m: float


class OpObstacleSeen(Frozen):
    """The robot sees an obstacle at (x, y), ``range_m`` away."""

    op: Literal["obstacle-seen"] = "obstacle-seen"
    x: float
    y: float
    range_m: float


class OpInstruction(Frozen):
    """Record an instruction's progress."""

    op: Literal["instruction"] = "instruction"
    graph_id: str
    index: int
    status: IgStatus
    reason: str
    x: float
    y: float
    charge_mwh: float


class OpMission(Frozen):
    """Start a mission in the model: level, targets, start waypoint, and the first graph (if one was sent)."""

    op: Literal["mission"] = "mission"
    start: str
    targets: list[str]
    level: Literal["a", "b", "c", "d"] = "a"
    graph_id: str = Field(default="", description="empty until a plan is running (level c plans first)")
    steps: list[PlanStep] = Field(default_factory=list, description="one per instruction of the graph")
    origin: str = Field(default="", description="the waypoint the first instruction starts from")
    front: list[FrontEntry] = Field(default_factory=list, description="the learned Pareto front (level c/d)")
    learning: LearningState | None = Field(default=None, description="level d: what to re-learn from")


class OpPlan(Frozen):
    """A new graph is running: it replaces the mission's plan."""

    op: Literal["plan"] = "plan"
    graph_id: str
    steps: list[PlanStep]
    origin: str
    trigger: str
    front: list[FrontEntry] = Field(default_factory=list, description="a re-learned front, if the plan brought one")
    rescue: Rescue | None = Field(default=None, description="set when the plan goes below the floor to a station")


class OpFront(Frozen):
    """A re-learned front replaces the mission's, while the running plan stays (it is still the best one)."""

    op: Literal["front"] = "front"
    trigger: str
    front: list[FrontEntry]


class OpBlockEdge(Frozen):
    """An edge of the map cannot be driven (an obstacle on it)."""

    op: Literal["block-edge"] = "block-edge"
    a: str
    b: str
    reason: str


class OpTask(Frozen):
    """Mark the next task reached."""

    op: Literal["task"] = "task"
    index: int
    target: str


class OpOutcome(Frozen):
    """End the mission with an outcome."""

    op: Literal["outcome"] = "outcome"
    outcome: Literal["at-goal", "out-of-battery", "other-outcome"]
    reason: str


Operation = Annotated[
    OpSetCharge
    | OpSetPose
    | OpObstacleSeen
    | OpInstruction
    | OpMission
    | OpPlan
    | OpFront
    | OpBlockEdge
    | OpTask
    | OpOutcome,
    Field(discriminator="op"),
]


class ModelOp(Message):
    """A gauge's (or the executor's) request to change the model."""

    SCHEMA: ClassVar[str] = "arcus.ModelOp"
    operation: Operation


class ModelChange(Message):
    """The model manager's announcement: the model is now at ``version`` after applying ``operation``.

    ``from_key``, ``from_source`` and ``from_seq`` say which message the operation came from, so the order the
    manager consumed its inputs in is part of the recording.
    """

    SCHEMA: ClassVar[str] = "arcus.ModelChange"
    version: int = Field(ge=1)
    operation: Operation
    op_sim_time: float = Field(ge=0.0, description="the operation's own sim time (sim_time is the model's, >= it)")
    from_key: str
    from_source: str
    from_seq: int


class SnapshotRequest(Message):
    """Ask the model manager for the whole model."""

    SCHEMA: ClassVar[str] = "arcus.SnapshotRequest"


class Snapshot(Message):
    """The model manager's whole model at ``version``."""

    SCHEMA: ClassVar[str] = "arcus.Snapshot"
    version: int = Field(ge=0)
    model: dict[str, Any]


class Problem(Message):
    """An analyzer's finding that the mission needs a (new) plan."""

    SCHEMA: ClassVar[str] = "arcus.Problem"
    kind: ProblemKind
    graph_id: str = Field(description="the plan the problem is about ('' before the first)")
    detail: str
    version: int = Field(ge=0, description="the model version it was seen at")
    operations: list[Operation] = Field(
        default_factory=list, description="what the analyzer also asked of the model (the planner applies them first)"
    )
    seen_wall_ns: int = Field(default=0, description="wall clock when seen: a metric, never read by a decision")
