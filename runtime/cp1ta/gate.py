"""The harness's part of lockstep, with perturbations that come from outside the spec: REST requests, or a recording.

Like :class:`arcus.runtime.harness.driver.PerturbationDriver`, a gate is a
:class:`~arcus.runtime.harness.follower.RunFollower`: on each ``lockstep/consumed`` marker, once its replica holds the
version the marker names, it applies what is due and only then publishes ``lockstep/release``. So a perturbation lands
at the very tick (and round) at which it was applied, whatever the wall clock did; each one is published on
``perturb/applied`` and the release that follows it names that tick and round, which is what ``arcus rerun`` re-applies
it at.

- :class:`RestGate`: what ``arcus serve-cp1`` runs. Perturbations the harness asked for over REST wait in a queue
  for the next marker; the request gets its reply once the robot answered.
- :class:`RecordedGate`: what ``arcus rerun`` runs for a recording of ``serve-cp1``: the recorded requests, each at
  the tick and round it was applied at.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import structlog

from arcus.runtime.errors import BusError, InputError
from arcus.runtime.harness.effects import place_obstacle, remove_obstacle, set_battery
from arcus.runtime.harness.follower import COMPONENT, RunFollower
from arcus.runtime.messages import EffectReply, Message, ModelChange, Perturbed, PlanMessage, Problem, Tick
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.ports import Bus

__all__ = [
    "COMPONENT",
    "LABELS",
    "GateHooks",
    "LockstepGate",
    "MissionOver",
    "RecordedGate",
    "Request",
    "RestGate",
    "recorded_requests",
]

Endpoint = Literal["place-obstacle", "remove-obstacle", "battery"]
#: The ``label`` of a REST perturbation on ``perturb/applied``, by endpoint (a spec's are RoboTest's op_*, bp_*).
LABELS: dict[Endpoint, str] = {
    "place-obstacle": "ta-place-obstacle",
    "remove-obstacle": "ta-remove-obstacle",
    "battery": "ta-battery",
}
_ENDPOINTS: dict[str, Endpoint] = {label: endpoint for endpoint, label in LABELS.items()}
_MWH_PER_WATT_SECOND = 1000.0 / 3600.0
#: Kept below the estimated charge when a battery request is clamped to it (the robot refuses anything above).
_CLAMP_MARGIN_MWH = 1e-6
log = structlog.get_logger(component=COMPONENT)


@dataclass(frozen=True)
class Request:
    """A perturbation as sent to the robot: an obstacle at (x, y), an obstacle removed, the battery set."""

    endpoint: Endpoint
    x: float = 0.0
    y: float = 0.0
    obstacle_id: str = ""
    charge_mwh: float = 0.0


class LockstepGate(RunFollower):
    """Follows the model and releases each lockstep marker once :meth:`at_marker` has applied what is due."""

    def __init__(self, bus: Bus, lockstep: bool) -> None:
        if not lockstep:
            raise InputError("timing", "mode", "a gate releases lockstep markers: the run must be in lockstep")
        super().__init__(bus)

    # --- what subclasses share -----------------------------------------------------------------------------------

    def charge_now(self, model: Knowledge, sim_time: float) -> float:
        """The robot's charge at ``sim_time``: the last reported, less what its power drew since (none charging)."""
        robot = model.robot
        if not robot.reported:
            return math.inf  # nothing known yet: nothing to clamp to
        if robot.charging:
            return robot.charge_mwh  # it only rose since
        drawn = robot.power_w * max(0.0, sim_time - self.charge_at) * _MWH_PER_WATT_SECOND
        return max(0.0, robot.charge_mwh - drawn)

    async def apply(self, marker: Tick, model: Knowledge, request: Request) -> Perturbed:
        """Send ``request`` to the robot, publish what came of it on ``perturb/applied`` and return that."""
        mission = model.mission
        battery = request.endpoint == "battery"
        place = request.endpoint == "place-obstacle"
        try:
            if battery:
                reply = await set_battery(self._bus, request.charge_mwh)
            elif place:
                reply = await place_obstacle(self._bus, request.x, request.y)
            else:
                reply = await remove_obstacle(self._bus, request.obstacle_id)
        except (InputError, BusError) as exc:
            reply = EffectReply(sim_time=marker.sim_time, ok=False, cause="not-applied", message=str(exc))
        record = Perturbed(
            sim_time=marker.sim_time,
            label=LABELS[request.endpoint],
            kind="battery" if battery else "obstacle",
            ratio=0.0,
            leg=max(0, min(mission.next_task, len(mission.targets) - 1)),
            ok=reply.ok,
            cause=reply.cause,
            message=reply.message,
            x=None if battery else request.x if place else None,
            y=None if battery else request.y if place else None,
            charge_mwh=request.charge_mwh if battery else None,
            obstacle_id=reply.obstacle_id if place else request.obstacle_id,
        )
        log.info("perturbed", label=record.label, ok=record.ok, cause=record.cause, sim_time=marker.sim_time)
        await self.record(record)
        return record


class MissionOver(Exception):
    """The mission ended before the perturbation's marker came: it was not applied."""


@dataclass
class _Pending:
    request: Request
    future: asyncio.Future[Perturbed]
    taken: bool = False  # handed to the robot: the answer will come


class GateHooks(Protocol):
    """What a :class:`RestGate` tells of the run as it follows it (the adapter's status tracker)."""

    def on_change(self, model: Knowledge, change: ModelChange) -> None:
        """One model change (``model`` after it)."""

    def on_problem(self, model: Knowledge, problem: Problem) -> None:
        """A problem the analyzers raised."""

    def on_plan(self, model: Knowledge, plan: PlanMessage) -> None:
        """A plan the planner made."""


class RestGate(LockstepGate):
    """The gate of ``arcus serve-cp1``: REST perturbations applied at the next marker; ``hooks`` told of the run.

    A battery request is clamped at its marker to the charge the robot has then (estimated from the last report
    and the power drawn since), when it asks for more.
    """

    def __init__(self, bus: Bus, lockstep: bool, hooks: GateHooks | None = None) -> None:
        super().__init__(bus, lockstep)
        self.hooks = hooks
        self.pending: list[_Pending] = []

    def submit(self, request: Request) -> _Pending:
        """Queue ``request`` for the next marker."""
        pending = _Pending(request, asyncio.get_running_loop().create_future())
        self.pending.append(pending)
        return pending

    def withdraw(self, pending: _Pending) -> bool:
        """Take back a request not yet handed to the robot; False when it was (its answer will come)."""
        if pending.taken:
            return False
        with contextlib.suppress(ValueError):
            self.pending.remove(pending)
        return True

    async def at_marker(self, marker: Tick, model: Knowledge) -> None:
        """Apply every queued request, in the order they came (a battery request clamped to the charge now)."""
        batch, self.pending = self.pending, []
        for pending in batch:
            pending.taken = True
        for pending in batch:
            request = pending.request
            if request.endpoint == "battery":
                now = self.charge_now(model, marker.sim_time)
                if request.charge_mwh > now - _CLAMP_MARGIN_MWH:
                    request = replace(request, charge_mwh=max(0.0, now - _CLAMP_MARGIN_MWH))
            record = await self.apply(marker, model, request)
            if not pending.future.done():
                pending.future.set_result(record)

    def fail_pending(self, reason: str) -> None:
        """Answer every queued request with :class:`MissionOver` (the mission ended: no marker will come)."""
        batch, self.pending = self.pending, []
        for pending in batch:
            if not pending.future.done():
                pending.future.set_exception(MissionOver(reason))

    async def on_change(self, model: Knowledge, change: ModelChange) -> None:
        """Statuses; once the mission has an outcome, the queue is answered."""
        if self.hooks is not None:
            self.hooks.on_change(model, change)
        if model.mission.outcome:
            self.fail_pending(f"the mission is over ({model.mission.outcome}): nothing was changed")

    async def on_problem(self, model: Knowledge, problem: Problem) -> None:
        """Statuses."""
        if self.hooks is not None:
            self.hooks.on_problem(model, problem)

    async def on_plan(self, model: Knowledge, plan: PlanMessage) -> None:
        """Statuses."""
        if self.hooks is not None:
            self.hooks.on_plan(model, plan)


class RecordedGate(LockstepGate):
    """The gate of ``arcus rerun`` for a ``serve-cp1`` recording: each recorded request at its tick and round."""

    def __init__(self, bus: Bus, lockstep: bool, requests: Sequence[tuple[int, int, Request]]) -> None:
        super().__init__(bus, lockstep)
        self._due = list(requests)

    async def at_marker(self, marker: Tick, model: Knowledge) -> None:
        """Apply the requests recorded at this marker (or, had the rerun gone another way, before it)."""
        while self._due and self._due[0][:2] <= (marker.tick, marker.round):
            _, _, request = self._due.pop(0)
            await self.apply(marker, model, request)


def recorded_requests(messages: Sequence[tuple[str, Message]]) -> list[tuple[int, int, Request]]:
    """The REST perturbations a recording holds, each with the (tick, round) of the release that followed it.

    The harness numbers its messages with one count across keys, so the release after a ``perturb/applied`` (in
    ``seq`` order) is the one of the marker it was applied at.
    """
    harness = sorted(((k, m) for k, m in messages if m.source == COMPONENT), key=lambda km: km[1].seq)
    out: list[tuple[int, int, Request]] = []
    waiting: list[Request] = []
    for key, message in harness:
        if key == "perturb/applied" and isinstance(message, Perturbed) and message.label in _ENDPOINTS:
            endpoint = _ENDPOINTS[message.label]
            waiting.append(
                Request(
                    endpoint,
                    x=message.x or 0.0,
                    y=message.y or 0.0,
                    obstacle_id=message.obstacle_id if endpoint == "remove-obstacle" else "",
                    charge_mwh=message.charge_mwh or 0.0,
                )
            )
        elif key == "lockstep/release" and isinstance(message, Tick) and waiting:
            out += [(message.tick, message.round, request) for request in waiting]
            waiting = []
    return out
