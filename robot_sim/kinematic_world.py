"""KinematicWorld: a fake ``World`` that integrates a unicycle exactly, for unit tests of the engine.

Live runs and integration tests use ``PyBulletWorld``. ``blocked`` makes the robot ignore drive commands, as if
it were stuck; obstacles are axis-aligned boxes the robot (a disc of ``ROBOT_RADIUS_M``) cannot enter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from arcus.robot_sim.world import RobotPose

__all__ = ["ROBOT_RADIUS_M", "KinematicWorld"]

ROBOT_RADIUS_M = 0.5


def _ray_box(x: float, y: float, dx: float, dy: float, box: tuple[float, float, float, float]) -> float:
    """Return the distance along the unit ray (x, y)+(dx, dy)t to the box (x0, y0, x1, y1), or inf."""
    t_near, t_far = -math.inf, math.inf
    for origin, direction, low, high in ((x, dx, box[0], box[2]), (y, dy, box[1], box[3])):
        if abs(direction) < 1e-12:
            if not low <= origin <= high:
                return math.inf
            continue
        t1, t2 = (low - origin) / direction, (high - origin) / direction
        t_near, t_far = max(t_near, min(t1, t2)), min(t_far, max(t1, t2))
    if t_near > t_far or t_far < 0:
        return math.inf
    return max(t_near, 0.0)


class KinematicWorld:
    """A point robot that goes exactly where it is driven, unless a box is in the way."""

    def __init__(self, time_step_s: float = 0.02) -> None:
        self.time_step_s = time_step_s
        self.x = self.y = self.yaw = 0.0
        self._v = self._omega = 0.0
        self.blocked = False
        self._boxes: dict[int, tuple[float, float, float, float]] = {}
        self._next_handle = 100

    def place(self, x: float, y: float, yaw: float) -> None:
        """Put the robot at rest."""
        self.x, self.y, self.yaw = x, y, yaw
        self._v = self._omega = 0.0

    def drive(self, v: float, omega: float) -> None:
        """Command speeds."""
        self._v, self._omega = v, omega

    def _inside(self, x: float, y: float) -> bool:
        r = ROBOT_RADIUS_M
        return any(b[0] - r < x < b[2] + r and b[1] - r < y < b[3] + r for b in self._boxes.values())

    def step(self) -> None:
        """Integrate one step; a move into a box does not happen."""
        if self.blocked:
            return
        self.yaw = (self.yaw + self._omega * self.time_step_s + math.pi) % (2 * math.pi) - math.pi
        x = self.x + self._v * math.cos(self.yaw) * self.time_step_s
        y = self.y + self._v * math.sin(self.yaw) * self.time_step_s
        if not self._inside(x, y):
            self.x, self.y = x, y

    def pose(self) -> RobotPose:
        """Return the pose."""
        return RobotPose(self.x, self.y, self.yaw, 0.0 if self.blocked else abs(self._v))

    def add_obstacle(self, x: float, y: float, size: float) -> int:
        """Place an axis-aligned box."""
        handle = self._next_handle
        self._next_handle += 1
        self._boxes[handle] = (x - size / 2, y - size / 2, x + size / 2, y + size / 2)
        return handle

    def remove_obstacle(self, handle: int) -> None:
        """Remove a box."""
        self._boxes.pop(handle, None)

    def scan(self, angles: Sequence[float], max_range: float) -> list[tuple[float, int]]:
        """Cast rays against the boxes."""
        out = []
        for angle in angles:
            dx, dy = math.cos(self.yaw + angle), math.sin(self.yaw + angle)
            hits = [(_ray_box(self.x, self.y, dx, dy, box), h) for h, box in self._boxes.items()]
            best = min(hits, default=(math.inf, -1))
            out.append(best if best[0] <= max_range else (max_range, -1))
        return out
