"""The harness's side of a run, on the run's bus: place the robot, start the mission, wait for its end.

:func:`drive` plays CP1's test harness once the run's sessions are up: it waits for the robot's liveliness token,
places the robot (``effect/reset``), starts the mission and waits for ``mission/done``. If the daemon goes first, the
mission ends ``other-outcome`` at what the harness last saw of it; if the run is interrupted (SIGINT, SIGTERM), that end
is published before anything is stopped. :class:`Harness` is what gates the robot and perturbs it meanwhile.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable
from typing import Any, Protocol

import structlog

from arcus.robot_sim import COMPONENT as ROBOT
from arcus.runtime.bus.zenoh_bus import ZenohBus
from arcus.runtime.cli.robot_process import RobotInProcess, RobotProcess
from arcus.runtime.cli.startup import wait_up
from arcus.runtime.errors import BusError, InputError, SimulatorError
from arcus.runtime.loop.dataflow import DAEMON
from arcus.runtime.messages import (
    Battery,
    EffectReply,
    MissionDone,
    MissionStart,
    MissionStatus,
    Perturbed,
    PerturbReport,
    Reset,
    TaskResult,
    decode,
)

__all__ = [
    "INTERRUPTED_REASON",
    "ROBOT_START_TIMEOUT_S",
    "STOP_TIMEOUT_S",
    "Harness",
    "collect_reports",
    "drive",
]

log = structlog.get_logger(component="app")

ROBOT_START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 5.0


class Harness(Protocol):
    """What plays CP1's test harness on the run's bus: the robot's lockstep gate and the source of perturbations.

    :class:`PerturbationDriver` (a spec's schedule) is one; ``arcus serve-cp1`` passes its own (an external
    harness's REST requests), and ``arcus rerun`` one that re-applies what a recording holds.
    """

    release_sent: asyncio.Event  # set at each lockstep release
    applied: list[Perturbed]  # every perturbation applied or refused, as published on perturb/applied

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Follow the run until cancelled; set ``ready`` once subscribed."""


async def _wait_alive(bus: ZenohBus, component: str, process: RobotProcess | RobotInProcess | None) -> None:
    async with bus.watch_alive(bus.keys.alive(component)) as changes:
        await wait_up(changes, process, f"the {component} process", ROBOT_START_TIMEOUT_S)  # its exit noticed at once


async def drive(
    harness: ZenohBus,
    start: MissionStart,
    reset: Reset,
    robot_process: RobotProcess | RobotInProcess | None,
    *,
    driver: Harness,
    lockstep: bool,
    before_start: Callable[[], Awaitable[None]] | None = None,
) -> tuple[MissionDone | None, str, float]:
    """Play CP1's test harness: wait for the robot, place it, start the mission, wait for its end.

    In lockstep the mission starts only once the daemon has consumed what the reset published (the robot's marker
    came back released), so the loop sees the placed robot before the mission, on every run alike. Then
    ``before_start``, if given, is awaited (``arcus serve-cp1`` waits there for the harness's ``/start``).

    Returns the mission/done message (None if the robot went away), why it is missing, and the wall seconds.
    """
    keys = harness.keys
    await _wait_alive(harness, ROBOT, robot_process)
    driver.release_sent.clear()
    reply = decode(EffectReply, (await harness.query(keys.key("effect", "reset"), reset, 10.0)).payload)
    if not reply.ok:
        raise SimulatorError(f"the robot refused the reset: {reply.cause}: {reply.message}")
    if lockstep:
        await asyncio.wait_for(driver.release_sent.wait(), ROBOT_START_TIMEOUT_S)
    progress = _Progress(start)
    if before_start is not None:
        await before_start()
    async with (
        harness.subscribe(keys.key("mission", "done")) as done_inbox,
        harness.subscribe(keys.key("mission", "status"), keys.key("sim", "battery")) as progress_inbox,
        harness.watch_alive(keys.alive(ROBOT)) as robot_alive,
        harness.watch_alive(keys.alive(DAEMON)) as daemon_alive,
    ):
        follow = asyncio.create_task(progress.follow(progress_inbox))
        try:
            wall_start = time.monotonic()
            sample = await harness.query(keys.key("mission", "start"), start, 10.0)
            started = decode(EffectReply, sample.payload, sample.key)
            if not started.ok:
                raise SimulatorError(f"the mission did not start: {started.cause}: {started.message}")
            done, missing = await _wait_done(done_inbox, robot_alive, daemon_alive, progress)
        except asyncio.CancelledError:  # SIGINT or SIGTERM: say so in the recording before anything is stopped
            await _record_interrupted(harness, progress)
            raise
        finally:
            follow.cancel()
            await asyncio.gather(follow, return_exceptions=True)
    return done, missing, time.monotonic() - wall_start


#: The reason of a mission stopped by SIGINT or SIGTERM (outcome ``other-outcome``).
INTERRUPTED_REASON = "interrupted: the run was stopped (SIGINT or SIGTERM) before the mission ended"


async def _record_interrupted(harness: ZenohBus, progress: _Progress) -> None:
    """Publish the interrupted mission's end (what the harness last saw of it) and log it; within a deadline."""
    log.warning("run_interrupted", sim_time=progress.sim_time)
    with contextlib.suppress(Exception):
        async with asyncio.timeout(STOP_TIMEOUT_S):
            await harness.publish(harness.keys.key("mission", "done"), progress.lost(INTERRUPTED_REASON), "harness")


class _Progress:
    """What the harness last saw of the mission (tasks, charge, sim time): the outcome it writes if the daemon goes."""

    def __init__(self, start: MissionStart) -> None:
        targets = start.spec.get("target-locs", [])
        self.tasks = [TaskResult(target=str(t)) for t in targets] if isinstance(targets, list) else []
        self.charge_mwh = 0.0
        self.sim_time = 0.0

    async def follow(self, inbox: Any) -> None:
        async for sample in inbox:
            try:
                if sample.key.endswith("/mission/status"):
                    status = decode(MissionStatus, sample.payload, sample.key)
                    self.tasks, self.charge_mwh, sim_time = list(status.tasks), status.charge_mwh, status.sim_time
                else:
                    battery = decode(Battery, sample.payload, sample.key)
                    self.charge_mwh, sim_time = battery.charge_mwh, battery.sim_time
            except InputError:
                continue  # the harness only keeps what it can read; the recording keeps everything
            self.sim_time = max(self.sim_time, sim_time)

    def lost(self, reason: str) -> MissionDone:
        """The mission's end as the harness saw it when the daemon went."""
        return MissionDone(
            sim_time=self.sim_time,
            source="harness",
            outcome="other-outcome",
            reason=reason,
            tasks=self.tasks,
            charge_mwh=self.charge_mwh,
        )


async def _wait_done(
    done_inbox: Any, robot_alive: Any, daemon_alive: Any, progress: _Progress
) -> tuple[MissionDone | None, str]:
    """Wait for mission/done. If the robot's token goes first, give the daemon a moment to end the mission; if the
    daemon's token goes before mission/done comes, the mission ends other-outcome at what was last seen of it."""

    async def next_done() -> MissionDone:
        async for sample in done_inbox:
            return decode(MissionDone, sample.payload, sample.key)
        raise BusError("mission/done subscription closed")

    async def gone(changes: Any) -> None:
        async for change in changes:
            if not change.alive:
                return

    done_task = asyncio.create_task(next_done())
    robot_task = asyncio.create_task(gone(robot_alive))
    daemon_task = asyncio.create_task(gone(daemon_alive))
    try:
        await asyncio.wait({done_task, robot_task, daemon_task}, return_when=asyncio.FIRST_COMPLETED)
        if not done_task.done() and not daemon_task.done():  # the robot went: the daemon should end the mission
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(STOP_TIMEOUT_S):
                    await asyncio.wait({done_task, daemon_task}, return_when=asyncio.FIRST_COMPLETED)
        if done_task.done() and not done_task.cancelled() and done_task.exception() is None:
            return done_task.result(), ""
        if daemon_task.done():
            reason = "the daemon went away (its liveliness token alive/daemon was dropped) before the mission ended"
            log.warning("daemon_lost", reason=reason, sim_time=progress.sim_time)
            return progress.lost(reason), ""
        return None, "the robot process went away and the daemon did not end the mission"
    finally:
        for task in (done_task, robot_task, daemon_task):
            task.cancel()


async def collect_reports(bus: ZenohBus, reports: list[PerturbReport], ready: asyncio.Event) -> None:
    """Keep the robot's perturbation reports (``perturb/report``) until cancelled."""
    async with bus.subscribe(bus.keys.key("perturb", "report")) as inbox:
        ready.set()
        async for sample in inbox:
            with contextlib.suppress(InputError):  # the recording keeps what cannot be read
                reports.append(decode(PerturbReport, sample.payload, sample.key))
