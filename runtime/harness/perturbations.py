"""Where RoboTest's perturbations land, computed from the model: an obstacle on the path, a battery drop.

RoboTest places an obstacle on the current planned path at ``ratio`` x the remaining distance to the next target
(at least 3 m from the robot and 2 m from the target, so only with at least 5 m left), never on an edge whose loss
would leave a remaining target unreachable (RoboTest dropped CP1's stubs ``l1`` and ``l8`` from the plan before
choosing), and sets the battery to ``charge - ratio x (charge - 3255)``, only above that floor.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import InputError
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.progress import progress

__all__ = [
    "BATTERY_FLOOR_MWH",
    "MIN_PATH_LEFT_M",
    "battery_after",
    "cut_edges",
    "obstacle_on_path",
    "remaining_legs",
    "remaining_route",
]

#: RoboTest's floor for battery perturbations (10 % of CP1's capacity).
BATTERY_FLOOR_MWH = 3255.0
#: The clearances RoboTest keeps around an obstacle: from the robot, from the target; so the path it needs left.
FROM_ROBOT_M = 3.0
FROM_TARGET_M = 2.0
MIN_PATH_LEFT_M = FROM_ROBOT_M + FROM_TARGET_M


def battery_after(charge_mwh: float, ratio: float, floor_mwh: float = BATTERY_FLOOR_MWH) -> float:
    """Return the charge a battery perturbation of severity ``ratio`` (0..1) sets.

    Raises:
        InputError: when the ratio is outside 0..1.
    """
    if not 0.0 <= ratio <= 1.0:
        raise InputError("perturb battery", "--ratio", f"{ratio} is outside 0..1")
    if charge_mwh <= floor_mwh:
        return charge_mwh
    return charge_mwh - ratio * (charge_mwh - floor_mwh)


def remaining_route(env: EnvMap, model: Knowledge) -> list[tuple[float, float]]:
    """Return the polyline from the robot to the next target along the running plan (robot first).

    Raises:
        InputError: when no mission is running or every target is reached.
    """
    legs = remaining_legs(env, model)
    return [legs[0][0]] + [b for _, b, _ in legs] if legs else [(model.robot.x, model.robot.y)]


Point = tuple[float, float]


def remaining_legs(env: EnvMap, model: Knowledge) -> list[tuple[Point, Point, tuple[str, str]]]:
    """Return the segments from the robot to the next target along the running plan, each with the map edge it
    lies on (the first from the robot's position, on the edge it is driving).

    Raises:
        InputError: when no mission is running or every target is reached.
    """
    mission = model.mission
    where = progress(model)
    if where is None or mission.outcome:
        raise InputError("model", "mission", "no mission is running")
    if mission.next_task >= len(mission.targets):
        raise InputError("model", "mission", "every target is reached")
    target = mission.targets[mission.next_task]
    moves = [step.to for step in mission.steps]
    try:
        end = moves.index(target, where.index)
    except ValueError:
        raise InputError("model", "mission.steps", f"the plan does not reach {target}") from None
    legs: list[tuple[Point, Point, tuple[str, str]]] = []
    here: Point = (model.robot.x, model.robot.y)
    last = where.frm
    for w in moves[where.index : end + 1]:
        point = (env.waypoints[w].x, env.waypoints[w].y)
        if point != here:
            legs.append((here, point, (last, w)))
        here, last = point, w
    return legs


def cut_edges(env: EnvMap, frm: str, targets: Sequence[str]) -> set[tuple[str, str]]:
    """The edges whose loss alone leaves one of ``targets`` unreachable from ``frm`` (both orders of each)."""
    out: set[tuple[str, str]] = set()
    for a in env.waypoints:
        for b in env.neighbours(a):
            if (a, b) in out:
                continue
            without = env.without_edges([(a, b)])
            if any(without.shortest_path(frm, t) is None for t in targets if t != frm):
                out |= {(a, b), (b, a)}
    return out


def obstacle_on_path(
    route: Sequence[tuple[float, float]],
    ratio: float,
    *,
    from_robot_m: float = FROM_ROBOT_M,
    from_target_m: float = FROM_TARGET_M,
) -> tuple[float, float]:
    """Return the point at ``ratio`` of the route's length, kept ``from_robot_m`` and ``from_target_m`` clear.

    Raises:
        InputError: when the ratio is outside 0..1 or the route is too short to keep both clearances.
    """
    if not 0.0 <= ratio <= 1.0:
        raise InputError("perturb obstacle", "--on-path", f"{ratio} is outside 0..1")
    lengths = [math.dist(a, b) for a, b in itertools.pairwise(route)]
    total = sum(lengths)
    if total < from_robot_m + from_target_m:
        raise InputError("perturb obstacle", "--on-path", f"only {total:.1f} m left to the target: no room")
    along = min(max(ratio * total, from_robot_m), total - from_target_m)
    for (a, b), length in zip(itertools.pairwise(route), lengths, strict=True):
        if along <= length and length > 0:
            t = along / length
            return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        along -= length
    return route[-1]
