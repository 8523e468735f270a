"""The world as a Foxglove scene: a marker and label per waypoint (stations green), walls grey, obstacles red and
labelled, and the robot's body (a Husky's size) in its own frame ``base_link``, which the recording's
``foxglove.FrameTransform`` channel moves along the driven path."""

from __future__ import annotations

import math
from collections.abc import Sequence

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    PoseValue,
    Quaternion,
    Scene,
    SceneEntity,
    TextPrimitive,
    Time,
    Vector3,
)

__all__ = ["ROBOT_FRAME", "robot_entity", "scene_of"]

_WAYPOINT = Color(r=0.2, g=0.5, b=1.0, a=0.8)
_STATION = Color(r=0.1, g=0.8, b=0.2, a=0.9)
_WALL = Color(r=0.6, g=0.6, b=0.6, a=1.0)
_TEXT = Color(r=1.0, g=1.0, b=1.0, a=1.0)
_OBSTACLE = Color(r=0.9, g=0.2, b=0.1, a=1.0)
_BODY = Color(r=0.95, g=0.75, b=0.1, a=1.0)
_WHEEL = Color(r=0.1, g=0.1, b=0.1, a=1.0)

#: The robot's frame: the scene draws its body there, frame-locked, and the pose moves the frame.
ROBOT_FRAME = "base_link"
#: A Clearpath Husky (the robot the simulator loads): 0.99 m x 0.67 m, wheels 0.33 m across.
_BODY_SIZE = Vector3(x=0.99, y=0.67, z=0.25)
_WHEEL_D = 0.33


def _at(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> PoseValue:
    return PoseValue(position=Vector3(x=x, y=y, z=z), orientation=Quaternion.yaw(yaw))


def _at_roll(x: float, y: float, z: float, roll: float) -> PoseValue:
    return PoseValue(
        position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=math.sin(roll / 2), w=math.cos(roll / 2))
    )


def robot_entity(stamp: Time, frame: str = ROBOT_FRAME) -> SceneEntity:
    """Return the robot's body in its own frame: a box, four wheels, and an arrow along its heading (+x)."""
    wheel = Vector3(x=_WHEEL_D, y=_WHEEL_D, z=0.1)
    wheels = [
        CylinderPrimitive(pose=_at_roll(dx, dy, _WHEEL_D / 2, math.pi / 2), size=wheel, color=_WHEEL)
        for dx in (-0.26, 0.26)
        for dy in (-0.39, 0.39)
    ]
    body = CubePrimitive(pose=_at(0.0, 0.0, 0.3), size=_BODY_SIZE, color=_BODY)
    heading = {
        "pose": _at(0.0, 0.0, 0.45).model_dump(),
        "shaft_length": 0.5,
        "shaft_diameter": 0.06,
        "head_length": 0.2,
        "head_diameter": 0.15,
        "color": _TEXT.model_dump(),
    }
    return SceneEntity(
        timestamp=stamp,
        frame_id=frame,
        id="robot",
        frame_locked=True,
        cubes=[body],
        cylinders=wheels,
        arrows=[heading],
    )


def scene_of(
    env: EnvMap, sim_time: float, obstacles: Sequence[tuple[str, float, float, float]] = (), frame: str = ROBOT_FRAME
) -> Scene:
    """Return the map and the obstacles ``(id, x, y, size)`` drawn as one SceneUpdate, the robot in ``frame``."""
    stamp = Time.of(sim_time)
    markers, labels = [], []
    for wp in env.waypoints.values():
        color = _STATION if wp.id in env.stations else _WAYPOINT
        markers.append(CylinderPrimitive(pose=_at(wp.x, wp.y, 0.01), size=Vector3(x=0.6, y=0.6, z=0.02), color=color))
        labels.append(TextPrimitive(pose=_at(wp.x, wp.y, 0.8), color=_TEXT, text=wp.id))
    walls = []
    for wall in env.walls:
        length = math.hypot(wall.x2 - wall.x1, wall.y2 - wall.y1)
        yaw = math.atan2(wall.y2 - wall.y1, wall.x2 - wall.x1)
        middle = _at((wall.x1 + wall.x2) / 2, (wall.y1 + wall.y2) / 2, 0.5, yaw)
        walls.append(CubePrimitive(pose=middle, size=Vector3(x=length, y=0.1, z=1.0), color=_WALL))
    boxes = [
        CubePrimitive(pose=_at(x, y, size / 2), size=Vector3(x=size, y=size, z=size), color=_OBSTACLE)
        for _, x, y, size in obstacles
    ]
    names = [
        TextPrimitive(pose=_at(x, y, size + 0.3), color=_TEXT, text=obstacle_id)
        for obstacle_id, x, y, size in obstacles
    ]
    entities = [
        SceneEntity(timestamp=stamp, id="waypoints", cylinders=markers, texts=labels),
        SceneEntity(timestamp=stamp, id="walls", cubes=walls),
        SceneEntity(timestamp=stamp, id="obstacles", cubes=boxes, texts=names),
        robot_entity(stamp, frame),
    ]
    return Scene(sim_time=sim_time, entities=entities)
