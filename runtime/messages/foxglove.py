"""Foxglove's well-known pieces (time, pose, scene primitives) and the messages the recorder derives for viewers."""

from __future__ import annotations

import math
from typing import Any, ClassVar

from pydantic import Field

from arcus.runtime.messages.base import Frozen, Message

__all__ = [
    "Color",
    "CubePrimitive",
    "CylinderPrimitive",
    "Duration",
    "FrameTransform",
    "PoseTrack",
    "PoseValue",
    "Quaternion",
    "SceneEntity",
    "TextPrimitive",
    "Time",
    "Vector3",
]


class Time(Frozen):
    """foxglove Time: seconds and nanoseconds."""

    sec: int
    nsec: int

    @classmethod
    def of(cls, seconds: float) -> Time:
        """Return the Time of a number of seconds."""
        ns = round(seconds * 1e9)
        return cls(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


class Vector3(Frozen):
    """foxglove Vector3 / position."""

    x: float
    y: float
    z: float = 0.0


class Quaternion(Frozen):
    """foxglove Quaternion."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0

    @classmethod
    def yaw(cls, yaw: float) -> Quaternion:
        """Return the rotation by ``yaw`` radians about +z."""
        return cls(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


class PoseValue(Frozen):
    """foxglove Pose."""

    position: Vector3
    orientation: Quaternion


class Color(Frozen):
    """foxglove Color, components in 0..1."""

    r: float
    g: float
    b: float
    a: float = 1.0


class Duration(Frozen):
    """foxglove Duration."""

    sec: int = 0
    nsec: int = 0


class CubePrimitive(Frozen):
    """foxglove CubePrimitive."""

    pose: PoseValue
    size: Vector3
    color: Color


class CylinderPrimitive(Frozen):
    """foxglove CylinderPrimitive."""

    pose: PoseValue
    size: Vector3
    bottom_scale: float = 1.0
    top_scale: float = 1.0
    color: Color


class TextPrimitive(Frozen):
    """foxglove TextPrimitive."""

    pose: PoseValue
    billboard: bool = True
    font_size: float = 14.0
    scale_invariant: bool = True
    color: Color
    text: str


class SceneEntity(Frozen):
    """foxglove SceneEntity (only the primitive kinds Arcus draws are filled; the others stay empty)."""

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
