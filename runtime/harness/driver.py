"""The perturbation driver: applies a spec's RoboTest perturbations to a running mission over the bus.

RoboTest gives, per target, an ordered list of ``{type, ratio}`` (``op_*`` an obstacle on the path, ``bp_*`` a
battery drop). Arcus spreads a leg's k perturbations along it: the j-th (from 0) is applied once what is left of the
leg (along the running plan, to the leg's target) is at most ``(k - j) / (k + 1)`` of what it was when the leg began
(the previous task reached, or the first plan running). One at a time, and never while an adaptation is under way
(a problem raised for the running plan and not yet answered by a new one). A perturbation whose leg ends before it
is due is not applied. As in RoboTest, one obstacle stands at a time: placing the next removes the last. Each one
applied, or refused, is published on ``perturb/applied``, so the recording holds it.

The sim time a perturbation lands at is the robot's when the request reaches it: the one input of a run that
depends on wall-clock latency (``--rtf`` narrows it). Replays read it from the recording.
"""

from __future__ import annotations

import asyncio
import itertools
import math
from dataclasses import dataclass
from typing import Any

import structlog

from runtime.domain.envmap import EnvMap
from runtime.domain.spec import MissionSpec
from runtime.errors import BusError, InputError
from runtime.harness.perturbations import battery_after, obstacle_on_path, remaining_route
from runtime.messages import (
    EffectReply,
    ModelChange,
    Perturbed,
    PlaceObstacle,
    PlanMessage,
    Problem,
    RemoveObstacle,
    SetBattery,
    decode,
)
from runtime.model.knowledge import Knowledge
from runtime.model.replica import follow_model
from runtime.ports import Bus
from runtime.receive import received

__all__ = ["COMPONENT", "Perturbation", "PerturbationDriver", "schedule_of"]

COMPONENT = "harness"
#: RoboTest's perturbation types: an obstacle (op) or a battery drop (bp) of a severity.
_LABELS = tuple(f"{kind}_{severity}" for kind in ("op", "bp") for severity in ("easy", "medium", "hard"))
_SHIFTS = (0.0, 0.05, -0.05, 0.1, -0.1, 0.15)  # ratios tried around the asked one when a spot is refused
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


def _length(route: list[tuple[float, float]]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(route))


class PerturbationDriver:
    """Follows the model and applies the schedule; ``applied`` lists what it did."""

    def __init__(self, bus: Bus, env: EnvMap, schedule: list[Perturbation]) -> None:
        self._bus = bus
        self._env = env
        self._pending = list(schedule)
        self._leg = -1
        self._leg_length = 0.0
        self._in_leg = 0
        self._fired_in_leg = 0
        self._problem_for = ""
        self._obstacle = ""  # the obstacle standing now: RoboTest keeps one at a time
        self.applied: list[Perturbed] = []

    async def _problems(self) -> None:
        async with self._bus.subscribe(self._bus.keys.key("analysis", "problems")) as inbox:
            async for _, problem in received(inbox, Problem, log):
                self._problem_for = problem.graph_id or "<first>"

    async def _plans(self) -> None:
        """A plan answering the open problem closes it, whether or not it replaced the running one."""
        async with self._bus.subscribe(self._bus.keys.key("plan", "plans")) as inbox:
            async for _, plan in received(inbox, PlanMessage, log):
                if plan.for_graph == self._problem_for:
                    self._problem_for = ""

    async def _on_change(self, model: Knowledge, change: ModelChange) -> None:
        mission = model.mission
        if not mission.targets or mission.outcome or not mission.graph_id:
            return
        try:
            left = _length(remaining_route(self._env, model))
        except InputError:
            return
        if mission.next_task != self._leg:
            self._leg, self._leg_length, self._fired_in_leg = mission.next_task, left, 0
            self._pending = [p for p in self._pending if p.leg >= self._leg]
            self._in_leg = sum(1 for p in self._pending if p.leg == self._leg)
        due = [p for p in self._pending if p.leg == self._leg]
        if not due or self._problem_for == mission.graph_id:
            return
        k, j = self._in_leg, self._fired_in_leg
        if left > self._leg_length * (k - j) / (k + 1):
            return
        perturbation = due[0]
        self._pending.remove(perturbation)
        self._fired_in_leg += 1
        record = await self._apply(model, perturbation)
        self.applied.append(record)
        await self._bus.publish(self._bus.keys.key("perturb", "applied"), record, COMPONENT)

    async def _apply(self, model: Knowledge, p: Perturbation) -> Perturbed:
        keys = self._bus.keys
        base: dict[str, Any] = {
            "sim_time": model.sim_time,
            "label": p.label,
            "kind": p.kind,
            "ratio": p.ratio,
            "leg": p.leg,
        }
        try:
            if p.kind == "battery":
                charge = battery_after(model.robot.charge_mwh, p.ratio)
                if p.ratio == 0:  # a severity-0 drop changes nothing: nothing to send
                    return Perturbed(
                        **base, ok=True, message="severity 0: no change", charge_mwh=model.robot.charge_mwh
                    )
                sample = await self._bus.query(
                    keys.key("perturb", "set_battery"), SetBattery(sim_time=0.0, charge_mwh=charge)
                )
                reply = decode(EffectReply, sample.payload, sample.key)
                log.info("perturbed", label=p.label, charge=round(charge), ok=reply.ok)
                return Perturbed(**base, ok=reply.ok, cause=reply.cause, message=reply.message, charge_mwh=charge)
            route = remaining_route(self._env, model)
            if self._obstacle:
                await self._bus.query(
                    keys.key("perturb", "remove_obstacle"), RemoveObstacle(sim_time=0.0, obstacle_id=self._obstacle)
                )
                self._obstacle = ""
            reply, x, y = EffectReply(sim_time=0.0, ok=False, cause="no-spot"), 0.0, 0.0
            for shift in _SHIFTS:
                ratio = min(1.0, max(0.0, p.ratio + shift))
                x, y = obstacle_on_path(route, ratio)
                sample = await self._bus.query(
                    keys.key("perturb", "place_obstacle"), PlaceObstacle(sim_time=0.0, x=x, y=y)
                )
                reply = decode(EffectReply, sample.payload, sample.key)
                if reply.ok or reply.cause != "bad-coordinates":
                    break
            self._obstacle = reply.obstacle_id if reply.ok else ""
            log.info("perturbed", label=p.label, x=round(x, 2), y=round(y, 2), ok=reply.ok, cause=reply.cause)
            return Perturbed(
                **base, ok=reply.ok, cause=reply.cause, message=reply.message, x=x, y=y, obstacle_id=reply.obstacle_id
            )
        except (InputError, BusError) as exc:
            log.warning("perturbation_failed", label=p.label, error=str(exc))
            return Perturbed(**base, ok=False, cause="not-applied", message=str(exc))

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Drive until cancelled."""
        following = asyncio.Event()
        async with asyncio.TaskGroup() as group:
            group.create_task(self._problems())
            group.create_task(self._plans())
            group.create_task(follow_model(self._bus, COMPONENT, self._on_change, following))
            await following.wait()
            if ready is not None:
                ready.set()
