"""The test adapter: what each REST call does to the run, and what the harness is told of it.

One object per test, shared by the HTTP handlers (``server.py``), the lockstep gate (``gate.py``) and the glue that
runs the mission (``serve.py``). Its phases: ``waiting`` (the robot is being started), ``live`` (placed, ``live``
sent, waiting for ``/start``), ``running`` (``/start`` accepted), ``over`` (the mission has an outcome). A request
that does not fit the phase or the test, or that names an obstacle never placed, is refused at once with a
:class:`Refused` (a 400), nothing changed; one that fits waits for the next lockstep marker, where it lands.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Literal

import structlog

from arcus.runtime.cp1ta.contract import (
    BatteryReply,
    DoneParams,
    Observation,
    PlaceReply,
    RemoveReply,
    StatusParams,
)
from arcus.runtime.cp1ta.gate import MissionOver, Request, RestGate
from arcus.runtime.cp1ta.statuses import StatusTracker, charge_int, plan_to_target, where
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.messages import ModelChange, Perturbed, PlanMessage, Problem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.ports import Bus

__all__ = ["CLAMP_SHARE", "PERTURB_TIMEOUT_S", "Refused", "TestAdapter", "done_outcome"]

log = structlog.get_logger(component="cp1ta")

#: A battery request at most this share of the capacity above the current charge is clamped to it; more is refused.
CLAMP_SHARE = 0.02
#: Wall seconds a perturbation waits for its lockstep marker before it is refused (the robot is not stepping).
PERTURB_TIMEOUT_S = 30.0
#: The contract spells the place-obstacle cause this way.
BAD_COORDINATES = "bad-coordiantes"

Phase = Literal["waiting", "live", "running", "over"]


class Refused(Exception):
    """A request refused, nothing changed: the 400's ``cause`` and ``message``."""

    def __init__(self, cause: str, message: str) -> None:
        super().__init__(message)
        self.cause = cause
        self.message = message


def done_outcome(outcome: str) -> Literal["at-goal", "out-of-battery"]:
    """Arcus's outcome as one of the two RoboTest's harness accepts (``docs/cp1-adapter.md``).

    ``out-of-battery`` stays; ``at-goal`` stays; ``other-outcome`` (a move failed, the planner gave up, the timeout)
    is sent as ``at-goal`` with fewer tasks finished than targets, which the harness scores as an incomplete mission.
    """
    return "out-of-battery" if outcome == "out-of-battery" else "at-goal"


class TestAdapter:
    """The state of one test, between the REST API, the gate and the harness."""

    __test__ = False  # not a pytest test class, whatever its name

    def __init__(self, env: EnvMap, capacity_mwh: float, send_status: Callable[[StatusParams], None]) -> None:
        self.env = env
        self.capacity_mwh = capacity_mwh
        self._send = send_status
        self.phase: Phase = "waiting"
        self.spec = MissionSpec("", ())
        self.tracker = StatusTracker(env, "", capacity_mwh)
        self.gate: RestGate | None = None
        self._started = asyncio.Event()
        self._obstacles: set[str] = set()  # placed and not removed

    def configure(self, spec: MissionSpec) -> None:
        """The test configuration the harness gave (the API refuses everything until the robot is placed)."""
        self.spec = spec
        self.tracker = StatusTracker(self.env, spec.start, self.capacity_mwh)

    # --- what run_mission calls ----------------------------------------------------------------------------------

    def harness_factory(self, bus: Bus, lockstep: bool) -> RestGate:
        """Build the run's gate (``run_mission``'s ``harness_factory``)."""
        self.gate = RestGate(bus, lockstep, hooks=self)
        return self.gate

    async def before_start(self) -> None:
        """The robot is placed: send ``live`` and wait for ``/start``."""
        self.phase = "live"
        self._send(self.tracker.live(self.model, self.spec.targets))
        log.info("live", start=self.spec.start, targets=list(self.spec.targets))
        await self._started.wait()

    # --- the gate's hooks: statuses ------------------------------------------------------------------------------

    def on_change(self, model: Knowledge, change: ModelChange) -> None:
        """Statuses for one model change; the mission's end closes the API to perturbations."""
        for status in self.tracker.on_change(model, change):
            self._send(status)
        if model.mission.outcome and self.phase == "running":
            self.phase = "over"

    def on_problem(self, model: Knowledge, problem: Problem) -> None:
        """``adapt-started``."""
        for status in self.tracker.on_problem(model, problem):
            self._send(status)

    def on_plan(self, model: Knowledge, plan: PlanMessage) -> None:
        """``adapt-done`` for a plan that changed nothing."""
        for status in self.tracker.on_plan(model, plan):
            self._send(status)

    # --- the REST API --------------------------------------------------------------------------------------------

    @property
    def model(self) -> Knowledge:
        """The model as the gate last saw it."""
        return self.gate.replica.model if self.gate is not None else Knowledge()

    def start(self) -> None:
        """``/start``: start the mission (once, and only once live).

        Raises:
            Refused: before ``live`` or a second time.
        """
        if self.phase == "waiting":
            raise Refused("other-error", "the test adapter is not live yet: wait for the live status")
        if self.phase != "live":
            raise Refused("other-error", "the mission has already been started")
        self.phase = "running"
        self.tracker.started = True
        self._started.set()
        log.info("started")

    def observe(self) -> Observation:
        """``/observe``: the robot's position, battery and sim time, and the plan to the next target.

        Raises:
            Refused: before the robot is placed.
        """
        if self.phase == "waiting" or not self.spec.start:
            raise Refused("other-error", "the robot is not placed yet: wait for the live status")
        model = self.model
        x, y, charge, sim_time = where(model, self.env, self.spec.start, self.capacity_mwh)
        plan = plan_to_target(model) if model.mission.steps else list(self.tracker.announced)
        return Observation(x=x, y=y, battery=charge, sim_time=sim_time, plan=plan)

    def _check_open(self) -> RestGate:
        if self.phase in ("waiting", "live"):
            raise Refused("other-error", "the mission has not started: perturbations come after /start")
        if self.phase == "over" or self.gate is None or self.model.mission.outcome:
            raise Refused("other-error", "the mission is over: nothing was changed")
        if self.spec.level == "a":
            raise Refused("other-error", "level a takes no perturbations (CP1: no perturbations, no adaptation)")
        return self.gate

    async def _land(self, gate: RestGate, request: Request, timeout_s: float) -> Perturbed:
        """Queue ``request`` for the next marker and wait for what came of it."""
        pending = gate.submit(request)
        try:
            record = await asyncio.wait_for(asyncio.shield(pending.future), timeout_s)
        except TimeoutError:
            if gate.withdraw(pending):
                message = f"the robot did not step within {timeout_s:g} s: nothing changed"
                raise Refused("other-error", message) from None
            record = await pending.future
        except MissionOver as exc:
            raise Refused("other-error", str(exc)) from None
        return record

    async def place_obstacle(self, x: float, y: float, timeout_s: float = PERTURB_TIMEOUT_S) -> PlaceReply:
        """``/perturb/place-obstacle``: an obstacle at (x, y), at the next marker.

        Raises:
            Refused: ``bad-coordiantes`` (off the map, on a waypoint, on the robot), or ``other-error``.
        """
        gate = self._check_open()
        record = await self._land(gate, Request("place-obstacle", x, y), timeout_s)
        if not record.ok:
            cause = BAD_COORDINATES if record.cause == "bad-coordinates" else "other-error"
            raise Refused(cause, record.message or record.cause)
        self._obstacles.add(record.obstacle_id)
        return PlaceReply(obstacleid=record.obstacle_id, sim_time=math.floor(record.sim_time))

    async def remove_obstacle(self, obstacle_id: str, timeout_s: float = PERTURB_TIMEOUT_S) -> RemoveReply:
        """``/perturb/remove-obstacle``: remove an obstacle placed by ``/perturb/place-obstacle``, at the next marker.

        Raises:
            Refused: ``bad-obstacleid`` (never given out, or already removed), or ``other-error``.
        """
        gate = self._check_open()
        if obstacle_id not in self._obstacles:
            raise Refused("bad-obstacleid", f"no obstacle {obstacle_id!r} stands: ids come from place-obstacle")
        request = Request("remove-obstacle", obstacle_id=obstacle_id)
        record = await self._land(gate, request, timeout_s)
        if not record.ok:
            cause = "bad-obstacleid" if record.cause == "bad-obstacleid" else "other-error"
            raise Refused(cause, record.message or record.cause)
        self._obstacles.discard(obstacle_id)
        return RemoveReply(sim_time=math.floor(record.sim_time))

    async def set_battery(self, charge: float, timeout_s: float = PERTURB_TIMEOUT_S) -> BatteryReply:
        """``/perturb/battery``: set the charge (mWh) at the next marker, clamped to the charge then.

        Raises:
            Refused: ``bad-charge`` (above the capacity, or more than :data:`CLAMP_SHARE` of it above the charge
                now), or ``other-error``.
        """
        gate = self._check_open()
        if charge > self.capacity_mwh:
            raise Refused("bad-charge", f"{charge:g} mWh is above the battery's capacity {self.capacity_mwh:g} mWh")
        current = self.model.robot.charge_mwh if self.model.robot.reported else self.capacity_mwh
        slack = CLAMP_SHARE * self.capacity_mwh
        if charge > current + slack:
            raise Refused(
                "bad-charge",
                f"{charge:g} mWh is more than {slack:g} mWh above the current charge {current:.0f} mWh: "
                "a battery perturbation may only lower the charge",
            )
        record = await self._land(gate, Request("battery", charge_mwh=charge), timeout_s)
        if not record.ok:
            cause = "bad-charge" if record.cause == "bad-charge" else "other-error"
            raise Refused(cause, record.message or record.cause)
        sent = record.charge_mwh if record.charge_mwh is not None else charge
        note = None
        if sent < charge:
            note = f"clamped: {charge:g} mWh asked, {sent:.3f} mWh set (the charge the battery had then)"
        return BatteryReply(sim_time=math.floor(record.sim_time), message=note)

    # --- the end -------------------------------------------------------------------------------------------------

    def done_body(self, outcome: str, reason: str, charge_mwh: float, sim_time: float) -> DoneParams:
        """``/done``: the robot at the end, the outcome mapped, every task finished with where and when."""
        self.phase = "over"
        model = self.model
        x, y, _, _ = where(model, self.env, self.spec.start, self.capacity_mwh)
        finished = list(self.tracker.finished)
        mapped = done_outcome(outcome)
        message = f"arcus outcome {outcome}" + (f": {reason}" if reason else "")
        message += f"; {len(finished)} of {len(self.spec.targets)} tasks finished"
        return DoneParams(
            x=x,
            y=y,
            charge=charge_int(charge_mwh),
            sim_time=max(0, math.floor(sim_time)),
            tasks_finished=finished,
            outcome=mapped,
            message=message,
        )
