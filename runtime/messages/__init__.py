"""The wire contract: every message on the bus, its schema name, and the key it travels on.

Keys are ``arcus/<run>/<robot>/<layer>/<name>``. Payloads are the JSON of these frozen pydantic models
(``extra="forbid"``), encoding ``application/json`` with the schema name (``arcus.Battery``, or a Foxglove
well-known name such as ``foxglove.PoseInFrame`` where one fits, so recordings open in Foxglove).

Every message carries what orders it: ``sim_time`` (seconds of simulated time it is about), ``seq`` (a
per-publisher sequence number, set by the bus) and ``source`` (the publishing component).

The types live in modules by what they carry, all re-exported here (``from arcus.runtime.messages import X``):
:mod:`~arcus.runtime.messages.base` (``Frozen``, ``Message``), :mod:`~arcus.runtime.messages.foxglove`,
:mod:`~arcus.runtime.messages.telemetry`, :mod:`~arcus.runtime.messages.effects`, :mod:`~arcus.runtime.messages.plans`,
:mod:`~arcus.runtime.messages.model`, :mod:`~arcus.runtime.messages.mission`, :mod:`~arcus.runtime.messages.records`,
:mod:`~arcus.runtime.messages.keys` and :mod:`~arcus.runtime.messages.codec` (the registry and ``decode``). A module
imports only the ones before it in that list.

May import: :mod:`arcus.runtime.errors` only; every layer imports these.
"""

from __future__ import annotations

from arcus.runtime.messages.base import MAX_SIM_TIME_S, SCHEMA_VERSION, Frozen, Message
from arcus.runtime.messages.codec import decode, schema_class
from arcus.runtime.messages.effects import (
    Cancel,
    EffectReply,
    Perturbed,
    PerturbReport,
    PlaceObstacle,
    RemoveObstacle,
    Reset,
    RunGraph,
    SetBattery,
    SetConfig,
)
from arcus.runtime.messages.foxglove import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    FrameTransform,
    PoseTrack,
    PoseValue,
    Quaternion,
    SceneEntity,
    TextPrimitive,
    Time,
    Vector3,
)
from arcus.runtime.messages.keys import MAX_ID_CHARS, ROBOT, Keys
from arcus.runtime.messages.mission import MissionDone, MissionStart, MissionStatus, TaskResult
from arcus.runtime.messages.model import (
    ModelChange,
    ModelOp,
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
    Problem,
    Snapshot,
    SnapshotRequest,
)
from arcus.runtime.messages.plans import (
    FrontEntry,
    Instruction,
    InstructionOp,
    LearningState,
    PlanMessage,
    PlanStep,
    ProblemKind,
    Rescue,
    TacticOutcome,
)
from arcus.runtime.messages.records import EffectExchange, Heartbeat, LogRecord, LoopInput, Tick
from arcus.runtime.messages.telemetry import (
    Battery,
    BatteryReport,
    Clock,
    IgEvent,
    IgReport,
    IgStatus,
    LocationReport,
    ObstacleReport,
    Pose,
    Scan,
    Scene,
)

__all__ = [
    "MAX_ID_CHARS",
    "MAX_SIM_TIME_S",
    "ROBOT",
    "SCHEMA_VERSION",
    "Battery",
    "BatteryReport",
    "Cancel",
    "Clock",
    "Color",
    "CubePrimitive",
    "CylinderPrimitive",
    "Duration",
    "EffectExchange",
    "EffectReply",
    "FrameTransform",
    "FrontEntry",
    "Frozen",
    "Heartbeat",
    "IgEvent",
    "IgReport",
    "IgStatus",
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
    "Operation",
    "PerturbReport",
    "Perturbed",
    "PlaceObstacle",
    "PlanMessage",
    "PlanStep",
    "Pose",
    "PoseTrack",
    "PoseValue",
    "Problem",
    "ProblemKind",
    "Quaternion",
    "RemoveObstacle",
    "Rescue",
    "Reset",
    "RunGraph",
    "Scan",
    "Scene",
    "SceneEntity",
    "SetBattery",
    "SetConfig",
    "Snapshot",
    "SnapshotRequest",
    "TacticOutcome",
    "TaskResult",
    "TextPrimitive",
    "Tick",
    "Time",
    "Vector3",
    "decode",
    "schema_class",
]
