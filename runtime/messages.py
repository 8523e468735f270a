"""The wire contract: every message on the bus, its schema name, and the key it travels on.

Keys are ``arcus/<run>/<robot>/<layer>/<name>``. Payloads are the JSON of these frozen pydantic models
(``extra="forbid"``), encoding ``application/json`` with the schema name (``arcus.Battery``, or a Foxglove
well-known name such as ``foxglove.PoseInFrame`` where one fits, so recordings open in Foxglove).

Every message carries what orders it: ``sim_time`` (seconds of simulated time it is about), ``seq`` (a
per-publisher sequence number, set by the bus) and ``source`` (the publishing component).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from runtime.errors import InputError

__all__ = [
    "MAX_ID_CHARS",
    "MAX_SIM_TIME_S",
    "SCHEMA_VERSION",
    "Battery",
    "BatteryReport",
    "Cancel",
    "Clock",
    "EffectExchange",
    "EffectReply",
    "FrontEntry",
    "Heartbeat",
    "IgEvent",
    "IgReport",
    "Instruction",
    "InstructionOp",
    "Keys",
    "LearningState",
    "LocationReport",
    "LogRecord",
    "LoopInput",
    "Message",
    "MissionDone",
    "MissionStart",
    "MissionStatus",
    "ModelChange",
    "ModelOp",
    "ObstacleReport",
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
    "PerturbReport",
    "Perturbed",
    "PlaceObstacle",
    "PlanMessage",
    "PlanStep",
    "Pose",
    "Problem",
    "RemoveObstacle",
    "Rescue",
    "Reset",
    "RunGraph",
    "Scan",
    "Scene",
    "SetBattery",
    "SetConfig",
    "Snapshot",
    "SnapshotRequest",
    "TacticOutcome",
    "TaskResult",
    "Tick",
    "decode",
    "schema_class",
]

#: Version of the message schemas. 2: per-publisher seq across keys, ``ModelChange.op_sim_time``, lockstep ticks,
#: recorded effect exchanges and loop inputs (what ``arcus regress`` and ``arcus rerun`` need). See
#: docs/time-and-determinism.md for what a recording of another version can do.
SCHEMA_VERSION = 2
#: The latest sim time a message may be about (about 31 years): beyond it no sim time is a log time (the recorder's
#: bound), and 1e300 overflowed what derived timestamps from it (found by benchmarks/robustness.py --full).
MAX_SIM_TIME_S = 1e9


class Message(BaseModel):
    """Base of every bus message: frozen, no unknown fields, ordered by (sim_time, source, seq)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    #: Name carried in the sample's encoding and used as the MCAP schema name.
    SCHEMA: ClassVar[str] = "arcus.Message"

    schema_version: int = SCHEMA_VERSION
    sim_time: float = Field(
        ge=0.0, le=MAX_SIM_TIME_S, allow_inf_nan=False, description="simulated seconds the message is about"
    )
    seq: int = Field(default=0, ge=0, description="per-publisher sequence number, set when published")
    source: str = Field(default="", description="the component that published it")

    @field_validator("schema_version")
    @classmethod
    def _spoken_here(cls, version: int) -> int:
        """Refuse a message of another schema version: its fields may mean something else."""
        if version != SCHEMA_VERSION:
            raise ValueError(f"this build speaks schema version {SCHEMA_VERSION}, not {version}")
        return version

    def to_bytes(self) -> bytes:
        """Return the JSON payload."""
        return self.model_dump_json(by_alias=True).encode()


# --- Foxglove-compatible pieces --------------------------------------------------------------------------


class Time(BaseModel):
    """foxglove Time: seconds and nanoseconds."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    sec: int
    nsec: int

    @classmethod
    def of(cls, seconds: float) -> Time:
        """Return the Time of a number of seconds."""
        ns = round(seconds * 1e9)
        return cls(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


class Vector3(BaseModel):
    """foxglove Vector3 / position."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    x: float
    y: float
    z: float = 0.0


class Quaternion(BaseModel):
    """foxglove Quaternion."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0

    @classmethod
    def yaw(cls, yaw: float) -> Quaternion:
        """Return the rotation by ``yaw`` radians about +z."""
        return cls(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


class PoseValue(BaseModel):
    """foxglove Pose."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    position: Vector3
    orientation: Quaternion


class Color(BaseModel):
    """foxglove Color, components in 0..1."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    r: float
    g: float
    b: float
    a: float = 1.0


class Duration(BaseModel):
    """foxglove Duration."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    sec: int = 0
    nsec: int = 0


class CubePrimitive(BaseModel):
    """foxglove CubePrimitive."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    pose: PoseValue
    size: Vector3
    color: Color


class CylinderPrimitive(BaseModel):
    """foxglove CylinderPrimitive."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    pose: PoseValue
    size: Vector3
    bottom_scale: float = 1.0
    top_scale: float = 1.0
    color: Color


class TextPrimitive(BaseModel):
    """foxglove TextPrimitive."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    pose: PoseValue
    billboard: bool = True
    font_size: float = 14.0
    scale_invariant: bool = True
    color: Color
    text: str


class SceneEntity(BaseModel):
    """foxglove SceneEntity (only the primitive kinds Arcus draws are filled; the others stay empty)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    timestamp: Time
    frame_id: str = "map"
    id: str
    lifetime: Duration = Field(default_factory=Duration)
    frame_locked: bool = False
    metadata: list[dict[str, str]] = Field(default_factory=list)
    arrows: list[dict[str, Any]] = Field(default_factory=list)
    cubes: list[CubePrimitive] = Field(default_factory=list)
    spheres: list[dict[str, Any]] = Field(default_factory=list)
    cylinders: list[CylinderPrimitive] = Field(default_factory=list)
    lines: list[dict[str, Any]] = Field(default_factory=list)
    triangles: list[dict[str, Any]] = Field(default_factory=list)
    texts: list[TextPrimitive] = Field(default_factory=list)
    models: list[dict[str, Any]] = Field(default_factory=list)


# --- sim: raw telemetry from the robot process ---------------------------------------------------------


class Clock(Message):
    """The simulator's time, published at a fixed sim-time rate."""

    SCHEMA: ClassVar[str] = "arcus.Clock"
    running: bool = Field(description="whether sim time is advancing (a graph is active)")


class Scene(Message):
    """The world as drawn in Foxglove (foxglove.SceneUpdate): waypoints, stations, walls, obstacles."""

    SCHEMA: ClassVar[str] = "foxglove.SceneUpdate"
    deletions: list[dict[str, Any]] = Field(default_factory=list)
    entities: list[SceneEntity]


class Scan(Message):
    """A planar ray-cast scan (foxglove.LaserScan), drawn in the map frame at the robot's pose."""

    SCHEMA: ClassVar[str] = "foxglove.LaserScan"
    timestamp: Time
    frame_id: str = "map"
    pose: PoseValue
    start_angle: float
    end_angle: float
    ranges: list[float]
    intensities: list[float] = Field(description="1 where the ray hit an obstacle, 0 otherwise")

    @field_validator("intensities")
    @classmethod
    def _one_intensity_per_range(cls, intensities: list[float], info: ValidationInfo) -> list[float]:
        """Refuse a scan whose arrays disagree: every consumer pairs each range with its intensity."""
        ranges = info.data.get("ranges")
        if ranges is not None and len(intensities) != len(ranges):
            raise ValueError(f"{len(ranges)} ranges but {len(intensities)} intensities")
        return intensities


class Pose(Message):
    """The robot's pose (foxglove.PoseInFrame, plus its yaw and speed)."""

    SCHEMA: ClassVar[str] = "foxglove.PoseInFrame"
    timestamp: Time
    frame_id: str = "map"
    pose: PoseValue
    yaw: float = Field(description="heading, radians counter-clockwise from +x")
    speed: float = Field(description="ground speed, m/s")

    @classmethod
    def at(cls, sim_time: float, x: float, y: float, yaw: float, speed: float, **kw: Any) -> Pose:
        """Build a pose from plane coordinates."""
        return cls(
            sim_time=sim_time,
            timestamp=Time.of(sim_time),
            pose=PoseValue(position=Vector3(x=x, y=y), orientation=Quaternion.yaw(yaw)),
            yaw=yaw,
            speed=speed,
            **kw,
        )

    @property
    def x(self) -> float:
        """x in metres."""
        return self.pose.position.x

    @property
    def y(self) -> float:
        """y in metres."""
        return self.pose.position.y


class Battery(Message):
    """The battery as the simulator holds it (mWh)."""

    SCHEMA: ClassVar[str] = "arcus.Battery"
    charge_mwh: float = Field(ge=0.0)
    capacity_mwh: float = Field(gt=0.0)
    charging: bool
    power_w: float = Field(ge=0.0, description="true power drawn now (0 while charging)")
    config: int = Field(ge=0, description="active configuration id (bitmask over the options)")
    reason: Literal["period", "event"] = Field(
        default="period", description="event: sent at once (reset, reconfiguration, graph ended, battery empty)"
    )


IgStatus = Literal["started", "succeeded", "failed", "cancelled", "graph-done", "graph-failed", "graph-cancelled"]


class IgEvent(Message):
    """One step of instruction-graph execution: an instruction started or ended, or the graph ended."""

    SCHEMA: ClassVar[str] = "arcus.IgEvent"
    graph_id: str
    index: int = Field(ge=-1, description="instruction index in the graph, -1 for graph-level events")
    instruction: str = ""
    status: IgStatus
    reason: str = Field(default="", description="why it failed: no-progress, out-of-battery, ...")
    x: float
    y: float
    charge_mwh: float = Field(ge=0.0, description="the battery at that moment, so the event stands on its own")


# --- effect: requests to the robot (queryables) ---------------------------------------------------------


class RunGraph(Message):
    """Run an instruction graph (CP1 text), cancelling the one running."""

    SCHEMA: ClassVar[str] = "arcus.RunGraph"
    graph_id: str
    graph: str


class SetConfig(Message):
    """Switch the robot to a configuration."""

    SCHEMA: ClassVar[str] = "arcus.SetConfig"
    config: int = Field(ge=0)


class Cancel(Message):
    """Cancel the running graph; the robot stops."""

    SCHEMA: ClassVar[str] = "arcus.Cancel"


class Reset(Message):
    """Place the robot (harness only): at a waypoint, with a heading, a charge, a configuration and a true model."""

    SCHEMA: ClassVar[str] = "arcus.Reset"
    x: float
    y: float
    yaw: float = 0.0
    charge_mwh: float | None = Field(default=None, ge=0.0, description="None: full")
    config: int = Field(ge=0)
    power_model: dict[str, Any] = Field(description="the true power model, Arcus JSON form")
    speed_model: dict[str, Any] | None = Field(
        default=None, description="the true speed model (m/s); moves are capped at it. None: no cap"
    )


# --- perturb: requests to the robot (queryables; CP1's test-adapter API) -------------------------------


class PlaceObstacle(Message):
    """Place an obstacle (CP1: a 1.8 m box) centred at (x, y)."""

    SCHEMA: ClassVar[str] = "arcus.PlaceObstacle"
    x: float = Field(allow_inf_nan=False)
    y: float = Field(allow_inf_nan=False)


class RemoveObstacle(Message):
    """Remove an obstacle placed earlier."""

    SCHEMA: ClassVar[str] = "arcus.RemoveObstacle"
    obstacle_id: str


class SetBattery(Message):
    """Set the battery's charge; never above the current charge (CP1's rule)."""

    SCHEMA: ClassVar[str] = "arcus.SetBattery"
    charge_mwh: float = Field(ge=0.0, allow_inf_nan=False)


class Perturbed(Message):
    """The harness's record of one perturbation it applied (or tried): what, where, and the robot's answer."""

    SCHEMA: ClassVar[str] = "arcus.Perturbed"
    label: str = Field(description="RoboTest's type: op_easy, bp_hard, ...")
    kind: Literal["obstacle", "battery"]
    ratio: float
    leg: int = Field(ge=0, description="index of the target the robot was heading to")
    ok: bool
    cause: str = ""
    message: str = ""
    x: float | None = None
    y: float | None = None
    charge_mwh: float | None = None
    obstacle_id: str = ""


class PerturbReport(Message):
    """The robot's own record of one perturbation request it answered (``perturb/report``, the robot's alone).

    ``requester`` is the identity the request came from, read from the key it asked on (``perturb/<name>`` is the
    harness's, ``perturb/<name>/<identity>`` that identity's). On a secured run the hub admits each identity only on
    its own keys, so ``checked`` is true and the name is proven; on an open run it is what the key claims.
    """

    SCHEMA: ClassVar[str] = "arcus.PerturbReport"
    requester: str = Field(description="harness, perturber, ...: who asked (see checked)")
    checked: bool = Field(description="the run's hub admitted the request under the requester's own grant")
    effect: Literal["place_obstacle", "remove_obstacle", "set_battery"]
    kind: Literal["obstacle", "battery"]
    ok: bool
    cause: str = ""
    message: str = ""
    x: float | None = None
    y: float | None = None
    charge_mwh: float | None = None
    obstacle_id: str = ""


class EffectReply(Message):
    """A queryable's answer: accepted, or refused with a cause."""

    SCHEMA: ClassVar[str] = "arcus.EffectReply"
    ok: bool
    cause: str = ""
    message: str = ""
    obstacle_id: str = Field(default="", description="the id of an obstacle placed (perturb/place_obstacle)")


# --- probe: reports on a sim-time period or an event -----------------------------------------------------


class BatteryReport(Message):
    """The battery probe's report."""

    SCHEMA: ClassVar[str] = "arcus.BatteryReport"
    charge_mwh: float
    capacity_mwh: float
    charging: bool
    power_w: float
    config: int
    event: str = Field(default="period", description="period, charging-started, charging-stopped, empty, robot-event")


class LocationReport(Message):
    """The location probe's report: pose and the nearest waypoint."""

    SCHEMA: ClassVar[str] = "arcus.LocationReport"
    x: float
    y: float
    yaw: float
    speed: float
    nearest: str
    distance_m: float
    event: str = "period"


class IgReport(Message):
    """The instruction-graph probe's report, one per instruction event."""

    SCHEMA: ClassVar[str] = "arcus.IgReport"
    graph_id: str
    index: int
    instruction: str
    status: IgStatus
    reason: str
    x: float
    y: float
    charge_mwh: float


class ObstacleReport(Message):
    """The scan probe's report: the nearest obstacle in view, where it is."""

    SCHEMA: ClassVar[str] = "arcus.ObstacleReport"
    range_m: float
    bearing_rad: float = Field(description="relative to the robot's heading")
    x: float
    y: float
    event: str = "period"


# --- gauge: model operations -----------------------------------------------------------------------------


class OpSetCharge(BaseModel):
    """Set the robot's charge."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["set-charge"] = "set-charge"
    charge_mwh: float
    charging: bool
    power_w: float
    config: int


class OpSetPose(BaseModel):
    """Set the robot's pose."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["set-pose"] = "set-pose"
    x: float
    y: float
    yaw: float
    nearest: str
    distance_m: float


class OpObstacleSeen(BaseModel):
    """The robot sees an obstacle at (x, y), ``range_m`` away."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["obstacle-seen"] = "obstacle-seen"
    x: float
    y: float
    range_m: float


class OpInstruction(BaseModel):
    """Record an instruction's progress."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["instruction"] = "instruction"
    graph_id: str
    index: int
    status: IgStatus
    reason: str
    x: float
    y: float
    charge_mwh: float


class FrontEntry(BaseModel):
    """One configuration of the learned front: its id (bitmask), predicted power and speed."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    config: int = Field(ge=0)
    power_w: float = Field(ge=0.0, allow_inf_nan=False)
    speed: float = Field(gt=0.0, allow_inf_nan=False)


InstructionOp = Literal["MoveAbsH", "SetConfig", "Charge"]


class Instruction(BaseModel):
    """One instruction of a graph: ``MoveAbsH`` (x, y, speed, theta), ``SetConfig`` (id) or ``Charge`` (until mWh).

    The one form an instruction takes from the planner to the robot's edge, where CP1's text form is written from
    it (``runtime/planning/instructions.py``) and parsed back to it in the robot. Built positionally, as the planners
    do: ``Instruction("Charge", (32560.0,))``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: InstructionOp
    args: tuple[float, ...]

    def __init__(self, op: InstructionOp | None = None, args: Sequence[float] | None = None, **data: Any) -> None:
        # Pydantic calls this when it decodes a plan, too: what is missing or extra stays its ValidationError.
        given = {name: value for name, value in (("op", op), ("args", args)) if value is not None}
        super().__init__(**given, **data)


class PlanStep(BaseModel):
    """What one instruction of a graph does: drive to ``to``, switch to ``config``, or charge (at ``to``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: Literal["move", "config", "charge"]
    to: str = Field(description="the waypoint the robot is at when the instruction ends")
    config: int = Field(ge=0, description="the configuration the instruction runs in (after it, for config)")


class Rescue(BaseModel):
    """A plan that lets the charge fall below the floor to reach a station, because no plan keeps the floor.

    The floor is a margin, not the end of the battery (docs/adaptation.md, "The rescue"): the plan drives to the
    station it can reach losing the least charge below the floor, charges there, and plans the rest with the floor.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    station: str = Field(description="the charging station the plan charges at first")
    charge_step: int = Field(ge=0, description="the index, in the plan's steps, of that charge")
    lowest_mwh: float = Field(ge=0.0, description="the lowest charge the plan expects before it (at planned power)")
    below_floor_mwh: float = Field(ge=0.0, description="how far below the floor that is")


class LearningState(BaseModel):
    """What level d needs to re-learn online: the learner, its offline measurements, and the speed model."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    learner: str
    seed: int
    options: list[str]
    configs: list[int]
    power_w: list[float]
    speed_model: dict[str, Any] = Field(description="the learned speed model (Arcus JSON form)")


class OpMission(BaseModel):
    """Start a mission in the model: level, targets, start waypoint, and the first graph (if one was sent)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["mission"] = "mission"
    start: str
    targets: list[str]
    level: Literal["a", "b", "c", "d"] = "a"
    graph_id: str = Field(default="", description="empty until a plan is running (level c plans first)")
    steps: list[PlanStep] = Field(default_factory=list, description="one per instruction of the graph")
    origin: str = Field(default="", description="the waypoint the first instruction starts from")
    front: list[FrontEntry] = Field(default_factory=list, description="the learned Pareto front (level c/d)")
    learning: LearningState | None = Field(default=None, description="level d: what to re-learn from")


class OpPlan(BaseModel):
    """A new graph is running: it replaces the mission's plan."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["plan"] = "plan"
    graph_id: str
    steps: list[PlanStep]
    origin: str
    trigger: str
    front: list[FrontEntry] = Field(default_factory=list, description="a re-learned front, if the plan brought one")
    rescue: Rescue | None = Field(default=None, description="set when the plan goes below the floor to a station")


class OpFront(BaseModel):
    """A re-learned front replaces the mission's, while the running plan stays (it is still the best one)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["front"] = "front"
    trigger: str
    front: list[FrontEntry]


class OpBlockEdge(BaseModel):
    """An edge of the map cannot be driven (an obstacle on it)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["block-edge"] = "block-edge"
    a: str
    b: str
    reason: str


class OpTask(BaseModel):
    """Mark the next task reached."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    op: Literal["task"] = "task"
    index: int
    target: str


class OpOutcome(BaseModel):
    """End the mission with an outcome."""

    model_config = ConfigDict(extra="forbid", frozen=True)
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


class Heartbeat(Message):
    """A component saying it is alive, with counts of what it did."""

    SCHEMA: ClassVar[str] = "arcus.Heartbeat"
    received: int = 0
    rejected: int = 0


# --- analysis, plan, tactic ---------------------------------------------------------------------------


ProblemKind = Literal["new-mission", "blocked-edge", "energy", "stuck", "drift"]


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


class PlanMessage(Message):
    """The planner's answer to a problem: a graph to run, or why there is none."""

    SCHEMA: ClassVar[str] = "arcus.Plan"
    trigger: ProblemKind
    for_graph: str = Field(description="the plan this one replaces")
    graph_id: str
    status: Literal["ok", "bounded", "infeasible", "unchanged"] = Field(
        description="unchanged: the new plan is the one running; nothing is sent to the robot"
    )
    reason: str = ""
    instructions: list[Instruction] = Field(
        default_factory=list, description="the graph to run, typed (the executor sends these)"
    )
    graph: str = Field(default="", description="the same graph in CP1's text form, for people to read")
    steps: list[PlanStep] = Field(default_factory=list)
    origin: str = ""
    front: list[FrontEntry] = Field(default_factory=list, description="level d: the front re-learned for this plan")
    rescue: Rescue | None = Field(
        default=None, description="no plan keeps the floor: this one goes below it to a station (how far, where)"
    )
    time_s: float | None = None
    energy_mwh: float | None = None
    expansions: int = Field(default=0, ge=0, description="labels the planner's search expanded")
    planning_wall_s: float = Field(ge=0.0, description="a metric, never read by a decision")
    problem_sim_time: float
    problem_seen_wall_ns: int = 0


class TacticOutcome(Message):
    """How a tactic ended, and how long the adaptation took from problem to running graph."""

    SCHEMA: ClassVar[str] = "arcus.TacticOutcome"
    tactic: str
    graph_id: str
    outcome: Literal["done", "failed", "timed-out"]
    reason: str = ""
    trigger: str = ""
    reaction_sim_s: float | None = None
    reaction_wall_s: float | None = None
    planning_wall_s: float | None = None
    configs_used: list[int] = Field(default_factory=list)
    reconfigurations: int = 0
    rescue: Rescue | None = Field(default=None, description="the plan enacted was a rescue (docs/adaptation.md)")


# --- mission -------------------------------------------------------------------------------------------


class MissionStart(Message):
    """Start a mission (a CP1/RoboTest spec, as JSON)."""

    SCHEMA: ClassVar[str] = "arcus.MissionStart"
    spec: dict[str, Any]
    front: list[FrontEntry] = Field(default_factory=list, description="the learned front, for levels c and d")
    learning: LearningState | None = Field(default=None, description="level d: the offline measurements")


class TaskResult(BaseModel):
    """One task: its target and the sim time it was reached (None if never)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    target: str
    reached_at: float | None = None


class MissionStatus(Message):
    """Progress: a task was reached."""

    SCHEMA: ClassVar[str] = "arcus.MissionStatus"
    tasks: list[TaskResult]
    charge_mwh: float


class MissionDone(Message):
    """The mission's end: outcome, tasks, final charge."""

    SCHEMA: ClassVar[str] = "arcus.MissionDone"
    outcome: Literal["at-goal", "out-of-battery", "other-outcome"]
    reason: str
    tasks: list[TaskResult]
    charge_mwh: float
    adaptations: list[TacticOutcome] = Field(default_factory=list, description="every plan enacted after the first")


# --- lockstep and the loop's own inputs ------------------------------------------------------------------


class Tick(Message):
    """A lockstep marker: on ``sim/tick`` the robot has published everything up to ``sim_time`` and waits; on
    ``lockstep/consumed`` the daemon has consumed it all and has no decision in flight; on ``lockstep/release``
    the harness has also acted on it, and the robot may step on. ``round`` counts markers at one tick."""

    SCHEMA: ClassVar[str] = "arcus.Tick"
    tick: int = Field(ge=0, description="ticks stepped since the reset")
    round: int = Field(ge=0, description="markers sent at this tick (effects made while waiting add one)")
    version: int = Field(default=0, ge=0, description="lockstep/consumed: the model version the loop is at")
    adapting: bool = Field(
        default=False, description="lockstep/consumed: a problem about the running plan is not yet answered"
    )


class EffectExchange(Message):
    """One query the loop made of the robot and the reply it got (recorded: replay answers from it)."""

    SCHEMA: ClassVar[str] = "arcus.EffectExchange"
    effect: str = Field(description="the queryable, relative: effect/run_graph, effect/cancel")
    request: dict[str, Any]
    reply: EffectReply


class LoopInput(Message):
    """An input the loop consumed that is not robot telemetry, and where in the telemetry it came (recorded)."""

    SCHEMA: ClassVar[str] = "arcus.LoopInput"
    kind: Literal["mission-start", "robot-lost"]
    after: int = Field(ge=0, description="robot messages the loop had consumed before this one")
    start: MissionStart | None = None


class LogRecord(Message):
    """A log line (foxglove.Log)."""

    SCHEMA: ClassVar[str] = "foxglove.Log"
    timestamp: Time
    level: int = Field(description="foxglove.Log level: 1 debug, 2 info, 3 warning, 4 error, 5 fatal")
    message: str
    name: str
    file: str = ""
    line: int = 0


_ALL: tuple[type[Message], ...] = (
    Clock,
    Scene,
    Scan,
    PlaceObstacle,
    RemoveObstacle,
    SetBattery,
    Scan,
    PlaceObstacle,
    RemoveObstacle,
    SetBattery,
    Pose,
    Battery,
    IgEvent,
    RunGraph,
    SetConfig,
    Cancel,
    Reset,
    EffectReply,
    BatteryReport,
    LocationReport,
    IgReport,
    ObstacleReport,
    ModelOp,
    ModelChange,
    SnapshotRequest,
    Snapshot,
    Heartbeat,
    MissionStart,
    MissionStatus,
    MissionDone,
    LogRecord,
    Problem,
    PlanMessage,
    TacticOutcome,
    Perturbed,
    PerturbReport,
    Tick,
    EffectExchange,
    LoopInput,
)
M = TypeVar("M", bound=Message)
_BY_SCHEMA: dict[str, type[Message]] = {cls.SCHEMA: cls for cls in _ALL}


def schema_class(name: str) -> type[Message] | None:
    """Return the message class of a schema name, or None if it is not ours."""
    return _BY_SCHEMA.get(name)


class _NotFinite:
    """A number in a payload that is no finite float (NaN, Infinity, or a literal beyond the float range)."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


def _finite(text: str) -> float | _NotFinite:
    value = float(text)
    return value if math.isfinite(value) else _NotFinite(text)


def _first_not_finite(value: Any, path: tuple[str, ...] = ()) -> tuple[tuple[str, ...], str] | None:
    """The path and text of the first number that is not finite in a parsed payload, None if there is none."""
    if isinstance(value, _NotFinite):
        return path, value.text
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for name, inner in items:
        found = _first_not_finite(inner, (*path, str(name)))
        if found is not None:
            return found
    return None


#: What a JSON text must hold for one of its numbers not to be finite: a NaN or Infinity literal, an exponent of three
#: digits or more, or a literal of 300 digits or more (beyond the float range). Seen through _FOLD (digits and signs
#: as 0, E as e) the last two are "e000" and a run of 300 zeros. A payload without any of these cannot carry a number
#: that is not finite, so it skips the parse-and-walk of _refuse_not_finite (most of decode's cost: a scan's ranges).
#: Byte searches, not a regular expression: ``re`` took 40 us on a scan, these 5.
_FOLD = bytes.maketrans(b"123456789+-E", b"00000000000e")
_FOLDED_NOT_FINITE = (b"e000", b"0" * 300)


def _maybe_not_finite(payload: bytes) -> bool:
    """Whether ``payload`` could hold a number that is not finite (False: it cannot)."""
    if b"NaN" in payload or b"Infinity" in payload:
        return True
    folded = payload.translate(_FOLD)
    return _FOLDED_NOT_FINITE[0] in folded or _FOLDED_NOT_FINITE[1] in folded


def decode(cls: type[M], payload: bytes, key: str = "") -> M:
    """Parse a payload as ``cls``. Every number in it must be finite (no message of ours carries NaN or Infinity:
    they serialise as null), wherever it is: a pose at x NaN would reach every component.

    Raises:
        InputError: naming the key and the first field that is wrong.
    """
    if _maybe_not_finite(payload):
        _refuse_not_finite(cls, payload, key)
    try:
        return cls.model_validate_json(payload)
    except ValidationError as exc:
        first = exc.errors()[0]
        field = ".".join(str(p) for p in first["loc"]) or "payload"
        raise InputError(key or cls.SCHEMA, field, first["msg"]) from None


def _refuse_not_finite(cls: type[Message], payload: bytes, key: str) -> None:
    """Raise InputError naming the first number of ``payload`` that is not finite, if there is one."""
    try:
        parsed = json.loads(payload, parse_float=_finite, parse_constant=_NotFinite)
    except (ValueError, RecursionError):
        pass  # not JSON at all: decode's validation names what is wrong
    else:
        try:
            found = _first_not_finite(parsed)
        except RecursionError:
            found = ((), "a payload nested this deep")
        if found is not None:
            raise InputError(key or cls.SCHEMA, ".".join(found[0]) or "payload", f"{found[1]} is not a finite number")


#: The longest run or robot id: a run id names the run's files (``<run>.robot.log``, a rerun's ``<run>-rerun-...``),
#: and a file name has at most 255 bytes.
MAX_ID_CHARS = 128


class Keys:
    """Key names of one run and robot: ``arcus/<run>/<robot>/<layer>/<name>``."""

    def __init__(self, run_id: str, robot: str = "bot") -> None:
        for part, value in (("run id", run_id), ("robot id", robot)):
            if not value or any(c in value for c in "/*$#?"):
                raise InputError("keys", part, f"{value!r} is empty or holds one of / * $ # ?")
            if len(value) > MAX_ID_CHARS:  # a run id names files (<run>.mcap, <run>.robot.log): keep it short
                raise InputError("keys", part, f"{len(value)} characters; at most {MAX_ID_CHARS}")
        self.run_id = run_id
        self.robot = robot
        self.root = f"arcus/{run_id}"

    def key(self, layer: str, name: str) -> str:
        """Return the key of ``layer/name`` for this run and robot."""
        return f"{self.root}/{self.robot}/{layer}/{name}"

    def all(self) -> str:
        """Return the key expression matching every key of this run."""
        return f"{self.root}/**"

    def alive(self, component: str) -> str:
        """Return the liveliness key of a component."""
        return f"{self.root}/{self.robot}/alive/{component}"

    def relative(self, key: str) -> str:
        """Return ``layer/name`` of a key of this run (the key itself if it is not one)."""
        prefix = f"{self.root}/{self.robot}/"
        return key[len(prefix) :] if key.startswith(prefix) else key


# --- view: what the recorder derives for viewers (not on the bus) ----------------------------------------


class FrameTransform(Message):
    """Where a frame is in its parent (foxglove.FrameTransform): the recorder's map -> base_link from each pose."""

    SCHEMA: ClassVar[str] = "foxglove.FrameTransform"
    timestamp: Time
    parent_frame_id: str = "map"
    child_frame_id: str = "base_link"
    translation: Vector3
    rotation: Quaternion


class PoseTrack(Message):
    """The path driven so far (foxglove.PosesInFrame), one pose per stretch of road, for a viewer to draw."""

    SCHEMA: ClassVar[str] = "foxglove.PosesInFrame"
    timestamp: Time
    frame_id: str = "map"
    poses: list[PoseValue]


__all__ += ["FrameTransform", "PoseTrack"]
_BY_SCHEMA.update({cls.SCHEMA: cls for cls in (FrameTransform, PoseTrack)})
