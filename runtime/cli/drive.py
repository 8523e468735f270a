"""The harness's side of a run, on the run's bus: place the robot, start the mission, wait for its end.

:func:`drive` plays CP1's test harness once the run's sessions are up: it waits for the robot's liveliness token,
places the robot (``effect/reset``), starts the mission and waits for ``mission/done``. If the daemon goes first, the
mission ends ``other-outcome`` at what the harness last saw of it; if the run is interrupted (SIGINT, SIGTERM), that end
is published before anything is stopped. If sim time stands still for ``timing.stall_wall_s`` wall seconds while the
robot and the daemon hold their tokens (one of them wedged), the run writes where every thread of it stood, ends the
mission so, and fails (docs/time-and-determinism.md, "A run that stands still"). :class:`Harness` is what gates the
robot and perturbs it meanwhile.
"""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import signal
import sys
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
from arcus.runtime.settings import ArcusSettings

__all__ = [
    "INTERRUPTED_REASON",
    "ROBOT_START_TIMEOUT_S",
    "STALLED_REASON",
    "STOP_TIMEOUT_S",
    "Harness",
    "collect_reports",
    "drive",
    "stall_bound",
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
    stall_wall_s: float = 0.0,
) -> tuple[MissionDone | None, str, float]:
    """Play CP1's test harness: wait for the robot, place it, start the mission, wait for its end.

    In lockstep the mission starts only once the daemon has consumed what the reset published (the robot's marker
    came back released), so the loop sees the placed robot before the mission, on every run alike. Then
    ``before_start``, if given, is awaited (``arcus serve-cp1`` waits there for the harness's ``/start``).
    ``stall_wall_s`` (0: no bound) bounds how long the mission's sim time may stand still.

    Returns the mission/done message (None if the robot went away), why it is missing, and the wall seconds.

    Raises:
        SimulatorError: the mission did not start, or its sim time stood still for ``stall_wall_s`` (its end is
            published first, saying so, so the recording holds it).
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
            watch = _Stall(progress, stall_wall_s, robot_process)
            done, missing = await _wait_done(done_inbox, robot_alive, daemon_alive, progress, watch)
            if watch.reason:
                await _publish_end(harness, progress, watch.reason)
                raise SimulatorError(watch.reason)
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
    await _publish_end(harness, progress, INTERRUPTED_REASON)


async def _publish_end(harness: ZenohBus, progress: _Progress, reason: str) -> None:
    """Publish the mission's end as the harness last saw it, for ``reason``, within a deadline (best effort: the
    run is ending)."""
    with contextlib.suppress(Exception):
        async with asyncio.timeout(STOP_TIMEOUT_S):
            await harness.publish(harness.keys.key("mission", "done"), progress.lost(reason), "harness")


class _Progress:
    """What the harness last saw of the mission (tasks, charge, sim time): the outcome it writes if the daemon goes."""

    def __init__(self, start: MissionStart) -> None:
        targets = start.spec.get("target-locs", [])
        self.tasks = [TaskResult(target=str(t)) for t in targets] if isinstance(targets, list) else []
        self.charge_mwh = 0.0
        self.sim_time = 0.0
        self.moved_at = time.monotonic()  # when sim time last moved on (wall)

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
            if sim_time > self.sim_time:
                self.sim_time, self.moved_at = sim_time, time.monotonic()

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


#: How a run whose sim time stood still ends (a SimulatorError; the mission's end, other-outcome, says the same).
STALLED_REASON = (
    "stalled: sim time stood still at {sim:.1f} s for {wall:g} wall s while the robot and the daemon held their "
    "tokens (one of them wedged; where each thread stood is on stderr; timing.stall_wall_s bounds it)"
)


def stall_bound(settings: ArcusSettings) -> float:
    """The run's bound on standing still (``timing.stall_wall_s``), longer for a robot paced slower than real time."""
    bound, rtf = settings.timing.stall_wall_s, settings.sim.real_time_factor
    return bound / rtf if bound > 0 and 0 < rtf < 1 else bound


class _Stall:
    """Watches the mission's sim time: done once it has stood still ``bound_s`` wall seconds (never, 0)."""

    def __init__(self, progress: _Progress, bound_s: float, robot: RobotProcess | RobotInProcess | None) -> None:
        self.progress, self.bound_s, self.robot = progress, bound_s, robot
        self.reason = ""
        progress.moved_at = time.monotonic()  # from the mission's start (serve-cp1 may wait long for /start)

    async def watch(self) -> None:
        if self.bound_s <= 0:
            await asyncio.Future()  # no bound: wait for ever (cancelled with the mission's end)
        while True:  # progress.moved_at is moved by the harness's subscription, so polled, not awaited
            left = self.bound_s - (time.monotonic() - self.progress.moved_at)
            if left <= 0:
                break
            await asyncio.sleep(min(left, 5.0) + 0.01)
        self.reason = STALLED_REASON.format(sim=self.progress.sim_time, wall=self.bound_s)
        log.error("run_stalled", sim_time=self.progress.sim_time, wall_s=self.bound_s)
        _dump_stacks(self.robot)


def _dump_stacks(robot: RobotProcess | RobotInProcess | None) -> None:
    """Write every thread's stack of this process to stderr, and have the robot's process (its own) do the same."""
    with contextlib.suppress(ValueError, OSError, AttributeError):  # a stderr with no file descriptor
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    if isinstance(robot, RobotProcess):
        with contextlib.suppress(ProcessLookupError):
            robot.send_signal(signal.SIGUSR1)  # every arcus command writes its stacks on SIGUSR1 and goes on


async def _wait_done(
    done_inbox: Any, robot_alive: Any, daemon_alive: Any, progress: _Progress, stall: _Stall
) -> tuple[MissionDone | None, str]:
    """Wait for mission/done. If the robot's token goes first, give the daemon a moment to end the mission; if the
    daemon's token goes before mission/done comes, the mission ends other-outcome at what was last seen of it. If
    ``stall`` ends first, return (None, "") with its reason set."""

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
    stall_task = asyncio.create_task(stall.watch())
    try:
        await asyncio.wait({done_task, robot_task, daemon_task, stall_task}, return_when=asyncio.FIRST_COMPLETED)
        if stall_task.done() and not done_task.done():
            return None, ""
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
        for task in (done_task, robot_task, daemon_task, stall_task):
            task.cancel()


async def collect_reports(bus: ZenohBus, reports: list[PerturbReport], ready: asyncio.Event) -> None:
    """Keep the robot's perturbation reports (``perturb/report``) until cancelled."""
    async with bus.subscribe(bus.keys.key("perturb", "report")) as inbox:
        ready.set()
        async for sample in inbox:
            with contextlib.suppress(InputError):  # the recording keeps what cannot be read
                reports.append(decode(PerturbReport, sample.payload, sample.key))
