"""What the robot publishes (``sim/*``) and what the probes report of it (``probe/*``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, ValidationInfo, field_validator

from arcus.runtime.messages.base import Message
from arcus.runtime.messages.foxglove import PoseValue, Quaternion, SceneEntity, Time, Vector3

__all__ = [
    "Battery",
    "BatteryReport",
    "Clock",
    "IgEvent",
    "IgReport",
    "IgStatus",
    "LocationReport",
    "ObstacleReport",
    "Pose",
    "Scan",
    "Scene",
]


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
