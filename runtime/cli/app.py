"""The composition root: the only module that builds adapters (Zenoh sessions, the robot process, the recorder).

``run_mission`` is what ``arcus run`` does: it opens a recorder session that listens on a free loopback port, starts
the robot process and the daemon connected to it, places the robot, starts the mission, waits for its outcome and
stops everything it started, in reverse order, each step under a deadline.

While a mission runs, the harness watches the daemon's liveliness token as well as the robot's: if the daemon goes
(killed, crashed, or the attached run's hub gone), the run ends ``other-outcome`` with that reason, from the last
progress it saw, and the recording is finished as on any other end. The summary lists every perturbation: the
harness's own, and those the robot reports (``perturb/report``) having answered for anyone else (``arcus perturb``).

The harness's side of a run (placing the robot, starting the mission, waiting for its end) is in ``drive.py``, the
summary in ``summary.py``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import platform
import signal
import tempfile
import time
import uuid
from collections.abc import Awaitable, Callable, Coroutine, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Literal

import structlog

from arcus.recordings.mcap_recorder import Attachment, McapRecorder, RecordObserver
from arcus.recordings.record import record_run
from arcus.recordings.view import ViewDeriver
from arcus.robot_sim import COMPONENT as ROBOT
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint, hub_settings
from arcus.runtime.cli.component_process import child_args, component_args, start_component
from arcus.runtime.cli.drive import (
    ROBOT_START_TIMEOUT_S,
    STOP_TIMEOUT_S,
    Harness,
    collect_reports,
    drive,
    stall_bound,
)
from arcus.runtime.cli.robot_process import RobotInProcess, RobotProcess, start_in_process, start_robot
from arcus.runtime.cli.startup import ChildExited, failure_of
from arcus.runtime.cli.summary import WIRE_FIELDS, RunSummary, perturbations_of
from arcus.runtime.clock import SystemClock
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.errors import ArcusError, SimulatorError
from arcus.runtime.harness.driver import Perturbation, PerturbationDriver, schedule_of
from arcus.runtime.harness.levels import LevelInputs, Truth
from arcus.runtime.logs import relay_logs
from arcus.runtime.loop.live import run_loop
from arcus.runtime.messages import (
    SCHEMA_VERSION,
    FrontEntry,
    Keys,
    LearningState,
    MissionDone,
    MissionStart,
    PerturbReport,
    Reset,
)
from arcus.runtime.settings import ArcusSettings

__all__ = [
    "Harness",
    "HarnessFactory",
    "RobotPlacement",
    "RunSummary",
    "Started",
    "new_run_id",
    "recorder_for",
    "reset_for",
    "run_at_level",
    "run_mission",
    "start_loop_and_robot",
    "started_task",
    "stop_harness",
    "stop_started",
    "summary_of",
]

#: Where a run's robot runs: its own process (``arcus run``), its own process from a spare left by the last run (a
#: worker's runs, one after another), or in this process on the hub's session (a campaign's; ``runtime/robot_process``).
RobotPlacement = Literal["process", "spare", "in-process"]

log = structlog.get_logger(component="app")

_QUIET_S = 0.1  # the robot has exited and the loop is stopped by then: what is still on its way is on loopback


#: Builds the harness on the run's harness session; the flag says whether it gates the robot (lockstep).
HarnessFactory = Callable[[ZenohBus, bool], Harness]


def new_run_id() -> str:
    """Return a fresh run id: UTC time and a short random suffix."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + uuid.uuid4().hex[:6]


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("arcus", "eclipse-zenoh", "pybullet", "mcap", "pydantic"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[dist] = metadata.version(dist)
    return out


def robot_args(
    settings: ArcusSettings, run_id: str, endpoint: str, env: EnvMap, credentials: Path | None = None
) -> list[str]:
    """Return the arguments of ``python -m arcus.robot_sim`` (``arcus sim``) for this run (:func:`child_args`)."""
    return child_args(settings, run_id, endpoint, env, credentials)


async def _stop_process(process: RobotProcess | asyncio.subprocess.Process) -> None:
    if process.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(signal.SIGTERM)
            process.send_signal(signal.SIGCONT)  # a stopped child (SIGSTOP, a stalled run) takes its SIGTERM now
        try:
            await asyncio.wait_for(process.wait(), STOP_TIMEOUT_S)
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                process.kill()
            await process.wait()


def recorder_for(
    path: Path,
    run_id: str,
    spec: MissionSpec,
    env: EnvMap,
    truth: Truth,
    *,
    settings: ArcusSettings,
    seed: int,
    observers: Sequence[RecordObserver] = (),
    metadata: dict[str, str] | None = None,
    views: bool | ViewDeriver = True,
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
        views=views,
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
    apart: frozenset[str] = frozenset(),
) -> RunSummary:
    """Run one mission end to end and return its summary. Bad input must be rejected before calling this.

    By default this starts everything: a recorder session listening on a free loopback port (the run's hub, on which
    the daemon's components run too), and the robot process connected to it. With ``attach``, it starts only the
    recorder and the harness, joining a daemon and a robot already running under ``run_id``.

    ``harness_factory`` replaces the spec's perturbation schedule (:class:`PerturbationDriver`) with another source of
    perturbations; ``before_start`` is awaited once the robot is placed, before the mission starts. ``metadata`` is
    added to the recording's (a campaign's learning key, say). ``robot`` says where the robot runs, ``apart`` which
    components run in processes of their own: every placement gives the same decisions and recording, logs aside.
    """
    entered = time.monotonic()
    run_id = run_id or new_run_id()
    if attach is not None:  # the daemon and robot were started by hand: they step freely
        settings = settings.model_copy(update={"timing": settings.timing.model_copy(update={"mode": "free"})})
    keys = Keys(run_id, settings.robot)
    path = Path(out_dir or settings.recorder.directory) / f"{run_id}.mcap"
    recorder = recorder_for(
        path, run_id, spec, env, truth, settings=settings, seed=seed, observers=observers, metadata=metadata
    )
    schedule = schedule_of(spec) if spec.level != "a" else []
    endpoint = free_endpoint()
    credentials = RunCredentials.new(keys)  # the run's bus admits only the sessions this run starts
    with recorder:
        async with contextlib.AsyncExitStack() as stack:
            started = Started(stack, path, apart=apart)
            hub = attach or hub_settings(credentials, [endpoint])
            harness = await stack.enter_async_context(ZenohBus(keys, hub))
            record_task = await started_task(lambda ready: record_run(harness, recorder, ready))
            gates = attach is None and settings.timing.mode == "lockstep"
            driver = _harness(harness, env, schedule, gates, harness_factory)
            driver_task = await started_task(driver.run)
            reports: list[PerturbReport] = []
            reports_task = await started_task(lambda ready: collect_reports(harness, reports, ready))
            try:
                if attach is None:
                    await start_loop_and_robot(
                        started, harness, env, settings, robot=robot, endpoint=endpoint, credentials=credentials
                    )
                start = MissionStart(sim_time=0.0, spec=spec.to_json(), front=front or [], learning=learning)
                done, missing, wall = await drive(
                    harness, start, reset_for(spec, env, truth), started.robot, driver=driver, lockstep=gates,
                    before_start=before_start, stall_wall_s=stall_bound(settings),
                )  # fmt: skip
            except ChildExited as exc:  # the robot died while starting: say what it said, at once
                raise await _start_failure(exc, started) from None
            except asyncio.CancelledError:
                if started.loop_task is not None:  # interrupted: the loop stops first, so it records no robot_lost
                    started.loop_task.cancel()
                raise
            finally:
                finishing = time.monotonic()
                await stop_started(started)
                await stop_harness([driver_task], [reports_task], record_task, recorder)
    finish_wall = time.monotonic() - finishing
    if done is None:
        raise SimulatorError(missing or "the mission ended without an outcome")
    phases = {"startup": time.monotonic() - entered - wall - finish_wall, "mission": wall, "finish": finish_wall}
    return summary_of(
        run_id, spec, path, recorder, done, phases=phases, perturbations=perturbations_of(driver.applied, reports)
    )


async def run_at_level(
    spec: MissionSpec, env: EnvMap, given: LevelInputs, settings: ArcusSettings, **options: Any
) -> RunSummary:
    """:func:`run_mission` given what the spec's level gives the runtime (``level_inputs``): the truth the robot
    follows, the front and the offline learning. ``options`` are run_mission's other keywords."""
    return await run_mission(spec, env, given.truth, settings, front=given.front, learning=given.learning, **options)


@dataclass
class Started:
    """What a run started beside the harness's sessions (``None``: not started), to stop in reverse order."""

    stack: contextlib.AsyncExitStack  # closes the robot's log and credentials with the run's sessions
    recording: Path  # the robot's log goes beside it
    process: RobotProcess | None = None
    in_process: RobotInProcess | None = None
    loop_task: asyncio.Task[None] | None = None
    relay_task: asyncio.Task[None] | None = None
    apart: frozenset[str] = frozenset()  # the components to run in processes of their own
    components: list[asyncio.subprocess.Process] = field(default_factory=list)  # their processes, once started

    @property
    def robot(self) -> RobotProcess | RobotInProcess | None:
        """The robot, wherever it runs."""
        return self.process or self.in_process

    @property
    def robot_log(self) -> Path:
        """Where a robot process's output goes, line by line: beside the recording."""
        return self.recording.with_suffix(".robot.log")


async def started_task(run: Callable[[asyncio.Event], Coroutine[Any, Any, None]]) -> asyncio.Task[None]:
    """``run(ready)`` as a task, once it has set ``ready`` (it is subscribed)."""
    ready = asyncio.Event()
    task = asyncio.create_task(run(ready))
    await ready.wait()
    return task


def _harness(
    bus: ZenohBus, env: EnvMap, schedule: list[Perturbation], gates: bool, harness_factory: HarnessFactory | None
) -> Harness:
    """The run's harness: the spec's perturbation ``schedule``, or what ``harness_factory`` builds."""
    if harness_factory is not None:
        return harness_factory(bus, gates)
    return PerturbationDriver(bus, env, schedule, lockstep=gates)


async def start_loop_and_robot(
    started: Started,
    hub: ZenohBus,
    env: EnvMap,
    settings: ArcusSettings,
    *,
    robot: RobotPlacement,
    endpoint: str,
    credentials: RunCredentials,
    identity: str = "robot",
) -> None:
    """Start the daemon's loop on the hub's session and the robot where ``robot`` says (a process logs in as
    ``identity``: ``robot@bot2`` in a fleet); return once the loop is up.

    The daemon's loop runs on the hub's own session: it is this process's code, as the recorder and the harness are,
    and the hub is the run's trust root (``arcus daemon`` is its run's hub too). A robot message then reaches the
    loop, the recorder and the harness in one delivery, and the loop's outputs reach the recorder and the harness
    without a trip through the network stack.
    """
    stack = started.stack
    private = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="arcus-")))  # 0700
    robot_credentials = credentials.only(identity).write(private / "robot.credentials")
    loop_ready = asyncio.Event()
    loop = run_loop(hub, env, settings, loop_ready, clock=SystemClock(), apart=started.apart)
    started.loop_task = asyncio.create_task(loop)
    if robot == "in-process":
        started.in_process = start_in_process(hub, env, settings)
    else:
        robot_log = stack.enter_context(started.robot_log.open("wb"))
        args = robot_args(settings, hub.keys.run_id, endpoint, env, robot_credentials)
        started.process = await start_robot(args, keep_spare=robot == "spare")
        # Its output, to the end: each line beside the recording, its log events into the run's.
        started.relay_task = asyncio.create_task(relay_logs(started.process.output, robot_log, component=ROBOT))
    await asyncio.wait_for(loop_ready.wait(), ROBOT_START_TIMEOUT_S)
    for name in sorted(started.apart):  # once the loop answers model/snapshot, which a component starts from
        own = credentials.only(name).write(private / f"{name}.credentials")
        log_file = stack.enter_context(started.recording.with_suffix(f".{name}.log").open("wb"))
        args = component_args(name, settings, hub.keys.run_id, endpoint, env=env, credentials=own)
        started.components.append(await start_component(hub, name, args, log_file))


async def _start_failure(exc: ChildExited, started: Started) -> ArcusError:
    """What to raise when the robot died while starting: what it said."""
    if started.in_process is not None:
        return SimulatorError(f"the robot failed while starting: {started.in_process.error}")
    if started.relay_task is not None:
        await asyncio.wait({started.relay_task}, timeout=STOP_TIMEOUT_S)
    return failure_of(exc, started.robot_log)


async def stop_started(started: Started) -> None:
    """Stop the robot, relay its last lines (up to the end of its output), the components apart, then the loop."""
    if started.process is not None:
        await _stop_process(started.process)
    for component in started.components:
        await _stop_process(component)
    if started.in_process is not None:
        await started.in_process.stop()
    if started.relay_task is not None:  # the robot's last lines, up to the end of its output
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(started.relay_task, STOP_TIMEOUT_S)
    if started.process is not None:
        started.process.close()
    if started.loop_task is not None:
        started.loop_task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await asyncio.wait_for(started.loop_task, STOP_TIMEOUT_S)


async def stop_harness(
    drivers: Sequence[asyncio.Task[None]],
    reports: Sequence[asyncio.Task[None]],
    record_task: asyncio.Task[None],
    recorder: McapRecorder,
) -> None:
    """Stop the harness (a fleet's: every robot's), and the recording once no sample has come for a moment (so it
    holds the run's last ones)."""
    for task in drivers:
        task.cancel()
    await asyncio.gather(*drivers, return_exceptions=True)
    await _quiesce(recorder)
    for task in reports:
        task.cancel()
    await asyncio.gather(*reports, return_exceptions=True)
    record_task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await record_task


def summary_of(
    run_id: str,
    spec: MissionSpec,
    recording: Path,
    recorder: McapRecorder,
    done: MissionDone,
    *,
    phases: dict[str, float],
    perturbations: list[dict[str, Any]],
) -> RunSummary:
    return RunSummary(
        run_id=run_id,
        outcome=done.outcome,
        reason=done.reason,
        tasks=[t.model_dump() for t in done.tasks],
        final_charge_mwh=done.charge_mwh,
        sim_seconds=done.sim_time,
        wall_seconds=phases["mission"],
        recording=str(recording),
        messages_recorded=recorder.count,
        level=spec.level,
        adaptations=[a.model_dump(exclude=WIRE_FIELDS) for a in done.adaptations],
        perturbations=perturbations,
        phases_wall_s=phases,
        recording_error=recorder.failure,
    )


async def _quiesce(recorder: McapRecorder) -> None:
    """Wait until no sample has arrived for a moment, so the recording holds the run's last messages."""
    last = -1
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(STOP_TIMEOUT_S):
            while recorder.count != last:
                last = recorder.count
                await asyncio.sleep(_QUIET_S)
