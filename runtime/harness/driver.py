"""The perturbation driver: applies a spec's RoboTest perturbations to a running mission over the bus.

RoboTest gives, per target, an ordered list of ``{type, ratio}`` (``op_*`` an obstacle on the path, ``bp_*`` a
battery drop). Arcus spreads a leg's k perturbations along it: the j-th (from 0) is due once what is left of the
leg (along the running plan, to the leg's target) is at most ``(k - j) / (k + 1)`` of what it was when the leg began
(the previous task reached, or the first plan running). It is then applied as RoboTest's harness would: one at a
time; never while an adaptation is under way (a problem raised for the running plan and not yet answered) or the
robot charges; an obstacle never while the robot is within 1 m of a waypoint, only with at least 5 m of path left
(3 m clear of the robot, 2 m of the target) and never on an edge whose loss would leave a remaining target
unreachable; a battery drop only above RoboTest's floor of 3255 mWh. A due perturbation held back waits for the
next moment that allows it. As in RoboTest one obstacle stands at a time (placing the next removes the last) and an
obstacle is removed once its leg's target is reached. Each one applied, refused, or skipped (its leg ended first,
the mission ended, below the floor) is published on ``perturb/applied`` with why, so the recording holds it.

It reads the daemon's messages in the order the daemon published them (one subscription). In lockstep it is the
robot's gate: on each ``lockstep/consumed`` marker it has seen every change before it and applied what they call
for, and only then publishes ``lockstep/release``, so a perturbation lands at the very tick that called for it.
In free timing a perturbation lands wherever the robot is when the request reaches it (``--rtf`` narrows that).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Awaitable
from dataclasses import dataclass
from typing import Any

import structlog

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.harness.effects import place_obstacle, remove_obstacle, set_battery
from arcus.runtime.harness.follower import COMPONENT, FleetGate, RunFollower
from arcus.runtime.harness.perturbations import (
    BATTERY_FLOOR_MWH,
    MIN_PATH_LEFT_M,
    Point,
    battery_after,
    cut_edges,
    obstacle_on_path,
    remaining_legs,
)
from arcus.runtime.messages import EffectReply, ModelChange, Perturbed, PlanMessage, Problem, Tick
from arcus.runtime.model.adaptation import OpenProblem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.ports import Bus

__all__ = ["COMPONENT", "FleetWorld", "Perturbation", "PerturbationDriver", "schedule_of"]

#: RoboTest's perturbation types: an obstacle (op) or a battery drop (bp) of a severity.
_LABELS = tuple(f"{kind}_{severity}" for kind in ("op", "bp") for severity in ("easy", "medium", "hard"))
_SHIFTS = (0.0, 0.05, -0.05, 0.1, -0.1, 0.15, -0.15, 0.2, -0.2)  # ratios tried around the asked one when refused
#: RoboTest placed no obstacle while the robot was this close to a waypoint.
NEAR_WAYPOINT_M = 1.0
log = structlog.get_logger(component=COMPONENT)


@dataclass(frozen=True)
class Perturbation:
    """One scheduled perturbation."""

    leg: int
    label: str
    kind: str
    ratio: float


def schedule_of(spec: MissionSpec, source: str = "spec") -> list[Perturbation]:
    """Read ``perturbation.perturbSeqs`` of a RoboTest spec.

    Raises:
        InputError: naming the entry that is not ``{type: op_|bp_ easy|medium|hard, ratio: 0..1}`` or a target that
            does not exist.
    """
    seqs = spec.perturbation.get("perturbSeqs", {}) if spec.perturbation else {}
    if not isinstance(seqs, dict):
        raise InputError(source, "perturbation.perturbSeqs", "expected {TargetN: [{type, ratio}, ...]}")
    out = []
    for name, entries in seqs.items():
        field = f"perturbation.perturbSeqs.{name}"
        if not (isinstance(name, str) and name.startswith("Target") and name[6:].isdigit()):
            raise InputError(source, field, "expected a key Target1, Target2, ...")
        leg = int(name[6:]) - 1
        if not 0 <= leg < len(spec.targets):
            raise InputError(source, field, f"the mission has {len(spec.targets)} targets")
        if not isinstance(entries, list):
            raise InputError(source, field, "expected a list of {type, ratio}")
        for k, entry in enumerate(entries):
            where = f"{field}[{k}]"
            label = entry.get("type") if isinstance(entry, dict) else None
            ratio = entry.get("ratio") if isinstance(entry, dict) else None
            if label not in _LABELS:
                raise InputError(source, f"{where}.type", f"expected one of {', '.join(_LABELS)}, got {label!r}")
            if isinstance(ratio, bool) or not isinstance(ratio, int | float) or not 0 <= ratio <= 1:
                raise InputError(source, f"{where}.ratio", f"expected a number in 0..1, got {ratio!r}")
            out.append(Perturbation(leg, label, "obstacle" if label.startswith("op_") else "battery", float(ratio)))
    return sorted(out, key=lambda p: p.leg)  # stable: each leg keeps its listed order


@dataclass(frozen=True)
class _Placed:
    """An obstacle placed in (or removed from) one robot's world, at that robot's tick."""

    origin: str
    tick: int
    n: int
    obstacle_id: str
    x: float = 0.0
    y: float = 0.0
    removed: bool = False


class FleetWorld:
    """A fleet's worlds kept in agreement (docs/fleet.md): each robot's PyBullet world is its own, and an obstacle
    the harness places in (or removes from) one robot's world at its tick T is placed in (removed from) every other
    robot's at that robot's first marker of tick T + 2 or later, which the fleet's gate guarantees comes after."""

    #: Ticks between a change in one robot's world and the same change in the others'.
    LAG_TICKS = 2

    def __init__(self) -> None:
        self._events: list[_Placed] = []
        self._taken: dict[str, set[int]] = {}  # robot -> the others' events its world has taken

    def placed(self, origin: str, tick: int, obstacle_id: str, x: float, y: float) -> None:
        """``origin``'s harness placed an obstacle in its world at its ``tick``."""
        self._events.append(_Placed(origin, tick, len(self._events), obstacle_id, x, y))

    def removed(self, origin: str, tick: int, obstacle_id: str) -> None:
        """``origin``'s harness removed one from its world at its ``tick``."""
        self._events.append(_Placed(origin, tick, len(self._events), obstacle_id, removed=True))

    def due(self, robot: str, tick: int) -> list[_Placed]:
        """The other robots' changes ``robot``'s world is to take now, at its ``tick``, in the fleet's order (tick,
        robot, and each robot's own order); each is handed out once."""
        taken = self._taken.setdefault(robot, set())
        ready = [e for e in self._events if e.origin != robot and e.n not in taken and e.tick + self.LAG_TICKS <= tick]
        taken.update(e.n for e in ready)
        return sorted(ready, key=lambda e: (e.tick, e.origin, e.n))


async def _asked(request: Awaitable[EffectReply]) -> EffectReply:
    """The robot's reply to a perturbation ``request``, or a not-applied one saying why none came (the harness goes
    on)."""
    try:
        return await request
    except (InputError, BusError) as exc:
        return EffectReply(sim_time=0.0, ok=False, cause="not-applied", message=str(exc))


class PerturbationDriver(RunFollower):
    """Follows the model and applies the schedule; ``applied`` lists what it did.

    In a fleet (``gate``, ``world``), each lockstep release waits for the fleet's tick, and the obstacles placed in
    the other robots' worlds are mirrored into this robot's (:class:`FleetWorld`)."""

    def __init__(
        self,
        bus: Bus,
        env: EnvMap,
        schedule: list[Perturbation],
        *,
        lockstep: bool = False,
        gate: FleetGate | None = None,
        world: FleetWorld | None = None,
    ) -> None:
        super().__init__(bus, gate)
        self._world = world
        self._tick = 0
        self._mirrored: dict[tuple[str, str], str] = {}  # (origin, its obstacle id) -> ours
        self._lockstep = lockstep
        self._env = env
        self._pending = list(schedule)
        self._leg = -1
        self._leg_length: float | None = None  # the leg's path when it began (the first time it was known)
        self._in_leg = 0
        self._fired_in_leg = 0
        self._waiting: dict[Perturbation, str] = {}  # due, held back: the last reason
        self._open = OpenProblem()
        self._obstacle = ""  # the obstacle standing now: RoboTest keeps one at a time
        self._obstacle_leg = -1

    async def on_change(self, model: Knowledge, change: ModelChange) -> None:
        """Free timing: decide on every change (lockstep decides once per marker, on the model it names)."""
        if not self._lockstep:
            await self._consider(model, adapting=self._open.adapting(model))

    async def on_problem(self, model: Knowledge, problem: Problem) -> None:
        """The running plan is being adapted until a plan answers this problem."""
        self._open.raised(problem)

    async def on_plan(self, model: Knowledge, plan: PlanMessage) -> None:
        """A plan answering the problem ends the adaptation, whether or not it replaced the running plan."""
        self._open.answered(plan)

    async def at_marker(self, marker: Tick, model: Knowledge) -> None:
        """Lockstep: decide on the model the marker names (in a fleet, first take the others' obstacles)."""
        self._tick = marker.tick
        if self._world is not None:
            for event in self._world.due(self._bus.keys.robot, marker.tick):
                await self._mirror(model, event)
        if self._lockstep:
            await self._consider(model, adapting=marker.adapting)

    async def _mirror(self, model: Knowledge, event: _Placed) -> None:
        """Make this robot's world agree with ``event`` in another's, and record it on ``perturb/applied``."""
        label = f"fleet:{event.origin}"
        leg = max(0, model.mission.next_task)
        base: dict[str, Any] = {
            "sim_time": model.sim_time,
            "label": label,
            "kind": "obstacle",
            "ratio": 0.0,
            "leg": leg,
        }
        if event.removed:
            ours = self._mirrored.pop((event.origin, event.obstacle_id), "")
            if not ours:
                return
            reply = await _asked(remove_obstacle(self._bus, ours))  # as a placement that fails: recorded
            why = f"removed, as from {event.origin}'s world at its tick {event.tick}"
            await self.record(Perturbed(**base, ok=reply.ok, cause=reply.cause, message=why, obstacle_id=ours))
            return
        reply = await _asked(place_obstacle(self._bus, event.x, event.y))
        if reply.ok:
            self._mirrored[(event.origin, event.obstacle_id)] = reply.obstacle_id
        why = f"as placed in {event.origin}'s world at its tick {event.tick}: {reply.message}".rstrip(": ")
        log.info("obstacle_mirrored", origin=event.origin, x=round(event.x, 2), y=round(event.y, 2), ok=reply.ok)
        await self.record(
            Perturbed(
                **base, ok=reply.ok, cause=reply.cause, message=why, x=event.x, y=event.y, obstacle_id=reply.obstacle_id
            )
        )

    async def _consider(self, model: Knowledge, *, adapting: bool) -> None:
        """Apply the next perturbation of the leg if it is due on ``model`` and RoboTest's rules allow it now."""
        mission = model.mission
        if not mission.targets or not mission.graph_id:
            return
        if mission.outcome:
            await self._skip_all(model, lambda p: "the mission ended before it was due")
            return
        if mission.next_task != self._leg:
            await self._leg_changed(model)
        try:
            legs = remaining_legs(self._env, model)
        except InputError:
            return
        left = sum(math.dist(a, b) for a, b, _ in legs)
        if self._leg_length is None:
            self._leg_length = left
        due = [p for p in self._pending if p.leg == self._leg]
        if not due:
            return
        k, j = self._in_leg, self._fired_in_leg
        if left > self._leg_length * (k - j) / (k + 1):
            return
        perturbation = due[0]
        if perturbation.kind == "obstacle":  # what is left where RoboTest would place one
            route = self._placeable(model, legs)
            left = sum(math.dist(a, b) for a, b in itertools.pairwise(route))
        wait = self._wait_reason(model, perturbation, adapting=adapting, left=left)
        if wait:
            self._waiting[perturbation] = wait
            return
        self._pending.remove(perturbation)
        self._fired_in_leg += 1
        if perturbation.kind == "battery" and model.robot.charge_mwh <= BATTERY_FLOOR_MWH:
            why = f"the charge {model.robot.charge_mwh:.0f} mWh is at or below RoboTest's floor {BATTERY_FLOOR_MWH:.0f}"
            await self.record(self._skipped(model, perturbation, why))
            return
        await self.record(await self._apply(model, perturbation, legs))

    def _placeable(self, model: Knowledge, legs: list[tuple[Point, Point, tuple[str, str]]]) -> list[Point]:
        """The remaining route up to its first edge whose loss would leave a remaining target unreachable: RoboTest
        dropped such stubs (CP1's ``l1``, ``l8``) from the plan before choosing where an obstacle goes."""
        mission = model.mission
        cut = cut_edges(self._env, legs[0][2][0], mission.targets[mission.next_task :])
        route = [legs[0][0]]
        for _, b, edge in legs:
            if edge in cut:
                break
            route.append(b)
        return route

    def _wait_reason(self, model: Knowledge, p: Perturbation, *, adapting: bool, left: float) -> str:
        """Why ``p`` cannot be applied at this moment (it stays due), or ``""``."""
        if adapting:
            return "an adaptation was under way"
        if model.robot.charging:
            return "the robot was charging"
        if p.kind == "obstacle":
            name, distance = self._env.nearest_waypoint(model.robot.x, model.robot.y)
            if distance < NEAR_WAYPOINT_M:
                return f"the robot was within {NEAR_WAYPOINT_M:.0f} m of {name}"
            if left < MIN_PATH_LEFT_M:
                return f"only {left:.1f} m of path clear of dead-end stubs was left (RoboTest: {MIN_PATH_LEFT_M:.0f} m)"
        return ""

    async def _leg_changed(self, model: Knowledge) -> None:
        """A task was reached (or the first plan runs): skip what the last leg left, remove its obstacle."""
        mission = model.mission
        await self._skip_all(
            model,
            lambda p: (
                "its leg ended before it was due" + (f" ({self._waiting[p]} when it was)" if p in self._waiting else "")
            ),
            before=mission.next_task,
        )
        if self._obstacle and self._obstacle_leg < mission.next_task:  # RoboTest: removed once its target is reached
            await self._remove_obstacle()
        self._leg, self._leg_length, self._fired_in_leg = mission.next_task, None, 0
        self._in_leg = sum(1 for p in self._pending if p.leg == self._leg)

    async def _skip_all(self, model: Knowledge, why: Any, before: int | None = None) -> None:
        for p in [p for p in self._pending if before is None or p.leg < before]:
            self._pending.remove(p)
            await self.record(self._skipped(model, p, why(p)))

    def _skipped(self, model: Knowledge, p: Perturbation, why: str) -> Perturbed:
        log.info("perturbation_skipped", label=p.label, leg=p.leg, why=why)
        return Perturbed(**self._base(model, p), ok=False, cause="skipped", message=why)

    @staticmethod
    def _base(model: Knowledge, p: Perturbation) -> dict[str, Any]:
        return {"sim_time": model.sim_time, "label": p.label, "kind": p.kind, "ratio": p.ratio, "leg": p.leg}

    async def _remove_obstacle(self) -> None:
        obstacle, self._obstacle = self._obstacle, ""
        if self._world is not None:
            self._world.removed(self._bus.keys.robot, self._tick, obstacle)
        reply = await _asked(remove_obstacle(self._bus, obstacle))
        if not reply.ok:
            log.warning("obstacle_not_removed", obstacle_id=obstacle, error=reply.message or reply.cause)

    async def _apply(
        self, model: Knowledge, p: Perturbation, legs: list[tuple[Point, Point, tuple[str, str]]]
    ) -> Perturbed:
        base = self._base(model, p)
        try:
            if p.kind == "battery":
                charge = battery_after(model.robot.charge_mwh, p.ratio)
                if p.ratio == 0:  # a severity-0 drop changes nothing: nothing to send
                    return Perturbed(
                        **base, ok=True, message="severity 0: no change", charge_mwh=model.robot.charge_mwh
                    )
                reply = await set_battery(self._bus, charge)
                log.info("perturbed", label=p.label, charge=round(charge), ok=reply.ok)
                return Perturbed(**base, ok=reply.ok, cause=reply.cause, message=reply.message, charge_mwh=charge)
            route = self._placeable(model, legs)
            if self._obstacle:
                await self._remove_obstacle()
            reply, x, y = EffectReply(sim_time=0.0, ok=False, cause="no-spot"), 0.0, 0.0
            for shift in _SHIFTS:
                ratio = min(1.0, max(0.0, p.ratio + shift))
                x, y = obstacle_on_path(route, ratio)
                reply = await place_obstacle(self._bus, x, y)
                if reply.ok or reply.cause != "bad-coordinates":
                    break
            if reply.ok:
                self._obstacle, self._obstacle_leg = reply.obstacle_id, p.leg
                if self._world is not None:
                    self._world.placed(self._bus.keys.robot, self._tick, reply.obstacle_id, x, y)
            log.info("perturbed", label=p.label, x=round(x, 2), y=round(y, 2), ok=reply.ok, cause=reply.cause)
            return Perturbed(
                **base, ok=reply.ok, cause=reply.cause, message=reply.message, x=x, y=y, obstacle_id=reply.obstacle_id
            )
        except (InputError, BusError) as exc:
            log.warning("perturbation_failed", label=p.label, error=str(exc))
            return Perturbed(**base, ok=False, cause="not-applied", message=str(exc))
