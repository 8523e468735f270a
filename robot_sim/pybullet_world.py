"""PyBulletWorld: the physical world in PyBullet DIRECT mode. The only module that imports pybullet.

A floor, a marker per waypoint, the map's walls as thin boxes, and a Husky (skid-steer) driven by wheel velocities.
Every call must come from the one thread that created the world (PyBullet's client is not thread-safe).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
from collections.abc import Iterator, Sequence

import pybullet
import pybullet_data

from arcus.robot_sim.world import RobotPose
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import SimulatorError

__all__ = ["PyBulletWorld"]

_WHEEL_RADIUS_M = 0.17775  # husky.urdf wheel cylinders
_EFFECTIVE_TRACK_M = 0.86  # skid-steer slips in turns: 1.5 x the URDF's 0.571 m track
_WHEEL_FORCE_N = 50.0
_WALL_HEIGHT_M = 1.0
_FLOOR_MARGIN_M = 20.0
_WALL_THICKNESS_M = 0.1
_LIDAR_HEIGHT_M = 0.4
_LIDAR_OFFSET_M = 0.6  # the Husky is 0.99 m long: rays start beyond its nose


@contextlib.contextmanager
def _c_stdout_silenced() -> Iterator[None]:
    """Send C's stdout to /dev/null inside the block.

    PyBullet's URDF importer prints one ``b3Warning`` per Husky link without inertial data (it then uses mass 1
    and unit inertia, as the URDF intends), through C's stdout and without newlines. Left alone, those warnings run
    into the JSON lines of the robot's log. Only the importer writes while the block runs.
    """
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class PyBulletWorld:
    """A headless PyBullet world built from a map. Close it with :meth:`close`."""

    def __init__(self, env: EnvMap, time_step_s: float, *, walls: bool = True) -> None:
        try:
            self._client = pybullet.connect(pybullet.DIRECT)
        except pybullet.error as exc:
            raise SimulatorError(f"cannot start PyBullet: {exc}") from exc
        self._c = {"physicsClientId": self._client}
        self.time_step_s = time_step_s
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), **self._c)
        pybullet.setGravity(0, 0, -9.81, **self._c)
        pybullet.setPhysicsEngineParameter(fixedTimeStep=time_step_s, numSubSteps=1, **self._c)
        self._add_floor(env)
        marker = pybullet.createVisualShape(
            pybullet.GEOM_CYLINDER, radius=0.3, length=0.02, rgbaColor=[0.2, 0.6, 1.0, 1.0], **self._c
        )
        for wp in env.waypoints.values():
            pybullet.createMultiBody(baseVisualShapeIndex=marker, basePosition=[wp.x, wp.y, 0.01], **self._c)
        if walls:
            for wall in env.walls:
                self._add_wall(wall.x1, wall.y1, wall.x2, wall.y2)
        with _c_stdout_silenced():
            self._robot = pybullet.loadURDF("husky/husky.urdf", [0, 0, 0.15], **self._c)
        self._wheels = self._find_wheels()
        self._command: tuple[float, float] | None = None  # the last drive(): motors keep it until told otherwise

    def _add_floor(self, env: EnvMap) -> None:
        """A flat static floor under the whole map, with a margin (PyBullet's plane.urdf ends at 100 m)."""
        xs = [w.x for w in env.waypoints.values()]
        ys = [w.y for w in env.waypoints.values()]
        cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
        half = [(max(xs) - min(xs)) / 2 + _FLOOR_MARGIN_M, (max(ys) - min(ys)) / 2 + _FLOOR_MARGIN_M, 0.5]
        shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, **self._c)
        visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.9, 0.9, 0.9, 1.0], **self._c
        )
        floor = pybullet.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=visual,
            basePosition=[cx, cy, -0.5],
            **self._c,
        )
        pybullet.changeDynamics(floor, -1, lateralFriction=1.0, **self._c)

    def _add_wall(self, x1: float, y1: float, x2: float, y2: float) -> None:
        length = math.hypot(x2 - x1, y2 - y1)
        if length < 1e-6:
            return
        half = [length / 2, _WALL_THICKNESS_M / 2, _WALL_HEIGHT_M / 2]
        shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, **self._c)
        visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.6, 0.6, 1.0], **self._c
        )
        orientation = pybullet.getQuaternionFromEuler([0, 0, math.atan2(y2 - y1, x2 - x1)])
        pybullet.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=visual,
            basePosition=[(x1 + x2) / 2, (y1 + y2) / 2, _WALL_HEIGHT_M / 2],
            baseOrientation=orientation,
            **self._c,
        )

    def _find_wheels(self) -> tuple[list[int], list[int]]:
        left, right = [], []
        for j in range(pybullet.getNumJoints(self._robot, **self._c)):
            name = pybullet.getJointInfo(self._robot, j, **self._c)[1].decode()
            if name.endswith("left_wheel"):
                left.append(j)
            elif name.endswith("right_wheel"):
                right.append(j)
        if len(left) != 2 or len(right) != 2:
            raise SimulatorError(f"the Husky URDF has unexpected wheels: {left} {right}")
        return left, right

    def place(self, x: float, y: float, yaw: float) -> None:
        """Put the robot at rest at (x, y) facing ``yaw``."""
        orientation = pybullet.getQuaternionFromEuler([0, 0, yaw])
        pybullet.resetBasePositionAndOrientation(self._robot, [x, y, 0.15], orientation, **self._c)
        pybullet.resetBaseVelocity(self._robot, [0, 0, 0], [0, 0, 0], **self._c)
        self.drive(0.0, 0.0)
        for _ in range(10):  # settle on the floor
            pybullet.stepSimulation(**self._c)

    def drive(self, v: float, omega: float) -> None:
        """Command a forward speed (m/s) and a turn rate (rad/s).

        The same command twice in a row sets nothing: PyBullet's motors keep their targets, so the physics is the
        same to the bit (checked on 3,000 steps of turns and straights), and turning in place repeats its command.
        """
        if (v, omega) == self._command:
            return
        self._command = (v, omega)
        left = (v - omega * _EFFECTIVE_TRACK_M / 2) / _WHEEL_RADIUS_M
        right = (v + omega * _EFFECTIVE_TRACK_M / 2) / _WHEEL_RADIUS_M
        wheels_left, wheels_right = self._wheels
        for joints, speed in ((wheels_left, left), (wheels_right, right)):
            for j in joints:
                pybullet.setJointMotorControl2(
                    self._robot,
                    j,
                    pybullet.VELOCITY_CONTROL,
                    targetVelocity=speed,
                    force=_WHEEL_FORCE_N,
                    **self._c,
                )

    def step(self) -> None:
        """Advance physics by one fixed step."""
        pybullet.stepSimulation(**self._c)

    def pose(self) -> RobotPose:
        """Return the robot's pose."""
        position, orientation = pybullet.getBasePositionAndOrientation(self._robot, **self._c)
        velocity, _ = pybullet.getBaseVelocity(self._robot, **self._c)
        yaw = pybullet.getEulerFromQuaternion(orientation)[2]
        return RobotPose(position[0], position[1], yaw, math.hypot(velocity[0], velocity[1]))

    def add_obstacle(self, x: float, y: float, size: float) -> int:
        """Place a fixed box (CP1's obstacles are 1.8 m cubes) centred at (x, y) on the floor."""
        half = [size / 2, size / 2, size / 2]
        shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, **self._c)
        visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.9, 0.2, 0.1, 1], **self._c
        )
        body: int = pybullet.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=visual,
            basePosition=[x, y, size / 2],
            **self._c,
        )
        return body

    def remove_obstacle(self, handle: int) -> None:
        """Remove a box placed by :meth:`add_obstacle`."""
        pybullet.removeBody(handle, **self._c)

    def scan(self, angles: Sequence[float], max_range: float) -> list[tuple[float, int]]:
        """Cast rays at lidar height; return (range from the robot's centre, body hit or -1).

        Rays start just outside the robot's own body so they cannot hit it.
        """
        pose = self.pose()
        starts, ends = [], []
        for a in angles:
            c, s = math.cos(pose.yaw + a), math.sin(pose.yaw + a)
            starts.append([pose.x + _LIDAR_OFFSET_M * c, pose.y + _LIDAR_OFFSET_M * s, _LIDAR_HEIGHT_M])
            ends.append([pose.x + max_range * c, pose.y + max_range * s, _LIDAR_HEIGHT_M])
        out = []
        reach = max_range - _LIDAR_OFFSET_M
        for hit in pybullet.rayTestBatch(starts, ends, **self._c):
            body, fraction = hit[0], hit[2]
            if body < 0 or body == self._robot:
                out.append((max_range, -1))
            else:
                out.append((_LIDAR_OFFSET_M + fraction * reach, body))
        return out

    def close(self) -> None:
        """Disconnect from PyBullet."""
        with contextlib.suppress(pybullet.error):
            pybullet.disconnect(**self._c)
