"""The composition root: the only module that builds adapters (Zenoh sessions, the robot process, the recorder).

``run_mission`` is what ``arcus run`` does: it opens a recorder session that listens on a free loopback port, starts
the robot process and the daemon connected to it, places the robot, starts the mission, waits for its outcome and
stops everything it started, in reverse order, each step under a deadline.

While a mission runs, the harness watches the daemon's liveliness token as well as the robot's: if the daemon goes
(killed, crashed, or the attached run's hub gone), the run ends ``other-outcome`` with that reason, from the last
progress it saw, and the recording is finished as on any other end. The summary lists every perturbation: the
harness's own, and those the robot reports (``perturb/report``) having answered for anyone else (``arcus perturb``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import platform
import signal
import tempfile
import time
import uuid
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Literal, Protocol

import structlog

from arcus.recordings.mcap_recorder import Attachment, McapRecorder, RecordObserver
from arcus.recordings.record import record_run
from arcus.robot_sim import COMPONENT as ROBOT
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint, hub_settings
from arcus.runtime.cli.robot_process import RobotInProcess, RobotProcess, start_in_process, start_robot
from arcus.runtime.cli.startup import ChildExited, failure_of, wait_up
from arcus.runtime.clock import SystemClock
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.errors import BusError, InputError, SimulatorError
from arcus.runtime.harness.driver import PerturbationDriver, schedule_of
from arcus.runtime.harness.levels import Truth
from arcus.runtime.logs import relay_logs
from arcus.runtime.loop.dataflow import DAEMON, run_loop
from arcus.runtime.messages import (
    SCHEMA_VERSION,
    Battery,
    EffectReply,
    FrontEntry,
    Keys,
    LearningState,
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

__all__ = ["Harness", "HarnessFactory", "RobotPlacement", "RunSummary", "new_run_id", "reset_for", "run_mission"]

#: Where a run's robot runs: its own process (``arcus run``), its own process from a spare left by the last run (a
#: worker's runs, one after another), or in this process on the hub's session (a campaign's; ``runtime/robot_process``).
RobotPlacement = Literal["process", "spare", "in-process"]

log = structlog.get_logger(component="app")

_ROBOT_START_TIMEOUT_S = 60.0
_STOP_TIMEOUT_S = 5.0
_QUIET_S = 0.1  # the robot has exited and the loop is stopped by then: what is still on its way is on loopback
#: What orders a message on the wire; a run's summary leaves it out (issue 13).
_WIRE_FIELDS = {"schema_version", "seq", "source"}


class Harness(Protocol):
    """What plays CP1's test harness on the run's bus: the robot's lockstep gate and the source of perturbations.

    :class:`PerturbationDriver` (a spec's schedule) is one; ``arcus serve-cp1`` passes its own (an external
    harness's REST requests), and ``arcus rerun`` one that re-applies what a recording holds.
    """

    release_sent: asyncio.Event  # set at each lockstep release
    applied: list[Perturbed]  # every perturbation applied or refused, as published on perturb/applied

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Follow the run until cancelled; set ``ready`` once subscribed."""


#: Builds the harness on the run's harness session; the flag says whether it gates the robot (lockstep).
HarnessFactory = Callable[[ZenohBus, bool], Harness]


def new_run_id() -> str:
    """Return a fresh run id: UTC time and a short random suffix."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + uuid.uuid4().hex[:6]


@dataclass
class RunSummary:
    """What a run came to."""

    run_id: str
    outcome: str
    reason: str
    tasks: list[dict[str, Any]]
    final_charge_mwh: float
    sim_seconds: float
    wall_seconds: float
    recording: str
    messages_recorded: int = 0
    level: str = "a"
    adaptations: list[dict[str, Any]] = field(default_factory=list)
    perturbations: list[dict[str, Any]] = field(default_factory=list)
    #: Wall seconds of the run's phases (a metric, never an input): ``startup`` (sessions, the robot process, the
    #: reset) up to the mission's start, ``mission`` (= ``wall_seconds``), ``finish`` (stopping, the recording closed).
    phases_wall_s: dict[str, float] = field(default_factory=dict)
    recording_error: str = ""  # why the recording stopped before the end (disk full); "" when it is whole

    @property
    def ratio(self) -> float:
        """Sim seconds per wall second."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def to_json(self) -> dict[str, Any]:
        """Return the machine-readable summary."""
        return {
            "run_id": self.run_id,
            "outcome": self.outcome,
            "reason": self.reason,
            "tasks": self.tasks,
            "tasks_reached": sum(1 for t in self.tasks if t["reached_at"] is not None),
            "final_charge_mwh": round(self.final_charge_mwh, 3),
            "sim_seconds": round(self.sim_seconds, 3),
            "wall_seconds": round(self.wall_seconds, 3),
            "sim_wall_ratio": round(self.ratio, 2),
            "recording": self.recording,
            "messages_recorded": self.messages_recorded,
            "level": self.level,
            "adaptations": self.adaptations,
            "perturbations": self.perturbations,
            "phases_wall_s": {k: round(v, 3) for k, v in self.phases_wall_s.items()},
        }

    def render(self) -> str:
        """Return the one-screen text summary."""
        reached = sum(1 for t in self.tasks if t["reached_at"] is not None)
        lines = [
            f"run        {self.run_id} (level {self.level})",
            f"outcome    {self.outcome}" + (f" ({self.reason})" if self.reason else ""),
            f"tasks      {reached}/{len(self.tasks)} reached",
        ]
        for i, task in enumerate(self.tasks, 1):
            when = f"t = {task['reached_at']:8.1f} s" if task["reached_at"] is not None else "not reached"
            lines.append(f"  {i}. {task['target']:<5} {when}")
        for p in self.perturbations:
            if p["kind"] == "battery":
                what = f"{p['charge_mwh']:.0f} mWh" if p["charge_mwh"] is not None else ""
            else:
                what = f"({p['x']:.1f}, {p['y']:.1f})" if p["x"] is not None else ""
            result = "applied" if p["ok"] else f"not applied: {p['cause']} {p['message']}".rstrip()
            lines.append(f"perturbed  t = {p['sim_time']:8.1f} s  {p['label']:<9} {what} {result}")
        for a in self.adaptations:
            wall = f", {a['reaction_wall_s'] * 1000:.0f} ms wall" if a["reaction_wall_s"] is not None else ""
            plan = f", planned in {a['planning_wall_s'] * 1000:.1f} ms" if a["planning_wall_s"] is not None else ""
            lines.append(
                f"adapted    t = {a['sim_time']:8.1f} s  {a['trigger']:<15} {a['outcome']}"
                f" (reaction {a['reaction_sim_s']:.2f} sim s{wall}{plan}; {a['reconfigurations']} reconfigurations)"
            )
        lines += [
            f"charge     {self.final_charge_mwh:.0f} mWh at the end",
            f"time       {self.sim_seconds:.1f} sim s in {self.wall_seconds:.1f} wall s ({self.ratio:.0f}x real time)",
            f"recording  {self.recording} ({self.messages_recorded} messages)",
        ]
        return "\n".join(lines)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("arcus", "eclipse-zenoh", "pybullet", "mcap", "pydantic"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[dist] = metadata.version(dist)
    return out


def robot_args(
    settings: ArcusSettings, run_id: str, endpoint: str, env: EnvMap, credentials: Path | None = None
) -> list[str]:
    """Return the arguments of ``python -m arcus.robot_sim`` (``arcus sim``) for this run, in this run's world.

    ``credentials`` is the path of the robot's own credentials file (never the password itself: arguments can be
    seen by other users).
    """
    return [
        "--run",
        run_id,
        "--robot",
        settings.robot,
        "--connect",
        endpoint,
        "--settings-json",
        settings.model_dump_json(),
        "--parent-pid",
        str(os.getpid()),
        "--map-json",
        json.dumps(env.to_json()),
        *(["--credentials", str(credentials)] if credentials is not None else []),
    ]


async def _wait_alive(bus: ZenohBus, component: str, process: RobotProcess | RobotInProcess | None) -> None:
    async with bus.watch_alive(bus.keys.alive(component)) as changes:
        await wait_up(changes, process, f"the {component} process", _ROBOT_START_TIMEOUT_S)  # its exit noticed at once


async def _stop_process(process: RobotProcess) -> None:
    if process.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(signal.SIGTERM)
        try:
            await asyncio.wait_for(process.wait(), _STOP_TIMEOUT_S)
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                process.kill()
            await process.wait()


def _recorder(
    path: Path,
    *,
    run_id: str,
    spec: MissionSpec,
    env: EnvMap,
    truth: Truth,
    settings: ArcusSettings,
    seed: int,
    observers: Sequence[RecordObserver] = (),
    metadata: dict[str, str] | None = None,
) -> McapRecorder:
    return McapRecorder(
        path,
        metadata={
            **(metadata or {}),
            "run_id": run_id,
            "robot": settings.robot,
            "seed": str(seed),
            "scenario": "cp1",
            "schema_version": str(SCHEMA_VERSION),
            "timing": settings.timing.mode,
            "spec": json.dumps(spec.to_json()),
            "versions": json.dumps(_versions()),
            "settings": settings.model_dump_json(),
        },
        attachments=[
            Attachment("spec.json", "application/json", json.dumps(spec.to_json(), indent=2).encode()),
            Attachment("map.json", "application/json", json.dumps(env.to_json(), indent=1).encode()),
            Attachment("power_model.json", "application/json", json.dumps(truth.power.to_json()).encode()),
            Attachment("speed_model.json", "application/json", json.dumps(truth.speed.to_json()).encode()),
        ],
        chunk_size=settings.recorder.chunk_size,
        observers=observers,
    )


def reset_for(spec: MissionSpec, env: EnvMap, truth: Truth) -> Reset:
    """The harness's placing of the robot: at the start, facing the first leg, full, default configuration."""
    first_leg = env.shortest_path(spec.start, spec.targets[0]) or [spec.start, spec.targets[0]]
    start_wp = env.waypoints[spec.start]
    return Reset(
        sim_time=0.0,
        x=start_wp.x,
        y=start_wp.y,
        yaw=env.heading(first_leg[0], first_leg[1]),
        config=DEFAULT_CONFIG,
        power_model=truth.power.to_json(),
        speed_model=truth.speed.to_json(),
    )


async def _drive(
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
        await asyncio.wait_for(driver.release_sent.wait(), _ROBOT_START_TIMEOUT_S)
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
        async with asyncio.timeout(_STOP_TIMEOUT_S):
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


async def run_mission(
    spec: MissionSpec,
    env: EnvMap,
    truth: Truth,
    settings: ArcusSettings,
    *,
    front: list[FrontEntry] | None = None,
    learning: LearningState | None = None,
    run_id: str | None = None,
    out_dir: str | Path | None = None,
    seed: int = 0,
    attach: ZenohSettings | None = None,
    observers: Sequence[RecordObserver] = (),
    harness_factory: HarnessFactory | None = None,
    before_start: Callable[[], Awaitable[None]] | None = None,
    metadata: dict[str, str] | None = None,
    robot: RobotPlacement = "process",
) -> RunSummary:
    """Run one mission end to end and return its summary. Bad input must be rejected before calling this.

    By default this starts everything: a recorder session listening on a free loopback port (the run's hub, on which
    the daemon's components run too), and the robot process connected to it. With ``attach``, it starts only the
    recorder and the harness, joining a daemon and a robot already running under ``run_id``.

    ``harness_factory`` replaces the spec's perturbation schedule (:class:`PerturbationDriver`) with another source of
    perturbations; ``before_start`` is awaited once the robot is placed, before the mission starts. ``metadata`` is
    added to the recording's (a campaign's learning key, say). ``robot`` says where the robot runs
    (:data:`RobotPlacement`); every placement gives the same decisions and recording, logs aside.
    """
    entered = time.monotonic()
    run_id = run_id or new_run_id()
    if attach is not None:  # the daemon and robot were started by hand: they step freely
        settings = settings.model_copy(update={"timing": settings.timing.model_copy(update={"mode": "free"})})
    keys = Keys(run_id, settings.robot)
    path = Path(out_dir or settings.recorder.directory) / f"{run_id}.mcap"
    recorder = _recorder(
        path,
        run_id=run_id,
        spec=spec,
        env=env,
        truth=truth,
        settings=settings,
        seed=seed,
        observers=observers,
        metadata=metadata,
    )
    schedule = schedule_of(spec) if spec.level != "a" else []
    endpoint = free_endpoint()
    credentials = RunCredentials.new(keys)  # the run's bus admits only the sessions this run starts
    process: RobotProcess | None = None
    in_process: RobotInProcess | None = None
    loop_task: asyncio.Task[None] | None = None
    relay_task: asyncio.Task[None] | None = None
    with recorder:
        async with contextlib.AsyncExitStack() as stack:
            hub = attach or hub_settings(credentials, [endpoint])
            harness = await stack.enter_async_context(ZenohBus(keys, hub))
            recording_ready = asyncio.Event()
            record_task = asyncio.create_task(record_run(harness, recorder, recording_ready))
            await recording_ready.wait()
            gates = attach is None and settings.timing.mode == "lockstep"
            driver: Harness = (
                PerturbationDriver(harness, env, schedule, lockstep=gates)
                if harness_factory is None
                else harness_factory(harness, gates)
            )
            driver_ready = asyncio.Event()
            driver_task = asyncio.create_task(driver.run(driver_ready))
            await driver_ready.wait()
            reports: list[PerturbReport] = []
            reports_ready = asyncio.Event()
            reports_task = asyncio.create_task(_collect_reports(harness, reports, reports_ready))
            await reports_ready.wait()
            try:
                if attach is None:
                    # The daemon's loop runs on the hub's own session: it is this process's code, as the recorder
                    # and the harness are, and the hub is the run's trust root (``arcus daemon`` is its run's hub
                    # too). A robot message then reaches the loop, the recorder and the harness in one delivery, and
                    # the loop's outputs reach the recorder and the harness without a trip through the network stack.
                    daemon = harness
                    private = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="arcus-")))  # 0700
                    robot_credentials = credentials.only("robot").write(private / "robot.credentials")
                    loop_ready = asyncio.Event()
                    loop_task = asyncio.create_task(run_loop(daemon, env, settings, loop_ready, clock=SystemClock()))
                    if robot == "in-process":
                        in_process = start_in_process(daemon, env, settings)
                    else:
                        robot_log = stack.enter_context(path.with_suffix(".robot.log").open("wb"))
                        process = await start_robot(
                            robot_args(settings, run_id, endpoint, env, robot_credentials), keep_spare=robot == "spare"
                        )
                        # Its output, to the end: each line beside the recording, its log events into the run's.
                        relay_task = asyncio.create_task(relay_logs(process.output, robot_log, component=ROBOT))
                    await asyncio.wait_for(loop_ready.wait(), _ROBOT_START_TIMEOUT_S)
                start = MissionStart(sim_time=0.0, spec=spec.to_json(), front=front or [], learning=learning)
                lockstep = attach is None and settings.timing.mode == "lockstep"
                done, missing, wall = await _drive(
                    harness,
                    start,
                    reset_for(spec, env, truth),
                    process or in_process,
                    driver=driver,
                    lockstep=lockstep,
                    before_start=before_start,
                )
            except ChildExited as exc:  # the robot died while starting: say what it said, at once
                if in_process is not None:
                    raise SimulatorError(f"the robot failed while starting: {in_process.error}") from None
                if relay_task is not None:
                    await asyncio.wait({relay_task}, timeout=_STOP_TIMEOUT_S)
                raise failure_of(exc, path.with_suffix(".robot.log")) from None
            except asyncio.CancelledError:
                if loop_task is not None:  # interrupted: the loop stops first, so it records no robot_lost
                    loop_task.cancel()
                raise
            finally:
                finishing = time.monotonic()
                if process is not None:
                    await _stop_process(process)
                if in_process is not None:
                    await in_process.stop()
                if relay_task is not None:  # the robot's last lines, up to the end of its output
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(relay_task, _STOP_TIMEOUT_S)
                if process is not None:
                    process.close()
                if loop_task is not None:
                    loop_task.cancel()
                    with contextlib.suppress(asyncio.CancelledError, Exception):
                        await asyncio.wait_for(loop_task, _STOP_TIMEOUT_S)
                driver_task.cancel()
                await asyncio.gather(driver_task, return_exceptions=True)
                await _quiesce(recorder)
                reports_task.cancel()
                await asyncio.gather(reports_task, return_exceptions=True)
                record_task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await record_task
    finish_wall = time.monotonic() - finishing
    if done is None:
        raise SimulatorError(missing or "the mission ended without an outcome")
    total = time.monotonic() - entered
    return RunSummary(
        run_id=run_id,
        outcome=done.outcome,
        reason=done.reason,
        tasks=[t.model_dump() for t in done.tasks],
        final_charge_mwh=done.charge_mwh,
        sim_seconds=done.sim_time,
        wall_seconds=wall,
        recording=str(path),
        messages_recorded=recorder.count,
        level=spec.level,
        adaptations=[a.model_dump(exclude=_WIRE_FIELDS) for a in done.adaptations],
        perturbations=_perturbations(driver.applied, reports),
        phases_wall_s={"startup": total - wall - finish_wall, "mission": wall, "finish": finish_wall},
        recording_error=recorder.failure,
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
                async with asyncio.timeout(_STOP_TIMEOUT_S):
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


async def _collect_reports(bus: ZenohBus, reports: list[PerturbReport], ready: asyncio.Event) -> None:
    """Keep the robot's perturbation reports (``perturb/report``) until cancelled."""
    async with bus.subscribe(bus.keys.key("perturb", "report")) as inbox:
        ready.set()
        async for sample in inbox:
            with contextlib.suppress(InputError):  # the recording keeps what cannot be read
                reports.append(decode(PerturbReport, sample.payload, sample.key))


def _perturbations(applied: Sequence[Any], reports: Sequence[PerturbReport]) -> list[dict[str, Any]]:
    """The run's perturbations: the harness's own records, and the robot's reports of anyone else's, in sim time."""
    out = [{**p.model_dump(exclude=_WIRE_FIELDS), "requester": "harness"} for p in applied]
    for r in reports:
        if r.requester == "harness":
            continue  # the harness's own are above, with the severity and leg they were applied for
        entry = r.model_dump(exclude=_WIRE_FIELDS | {"effect"})
        out.append({**entry, "label": f"{r.requester}:{r.effect}", "ratio": None, "leg": None})
    return sorted(out, key=lambda p: p["sim_time"])


async def _quiesce(recorder: McapRecorder) -> None:
    """Wait until no sample has arrived for a moment, so the recording holds the run's last messages."""
    last = -1
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(_STOP_TIMEOUT_S):
            while recorder.count != last:
                last = recorder.count
                await asyncio.sleep(_QUIET_S)
