"""A fleet in one run (``arcus run A.json B.json ...``): one robot per spec, each with its own loop, on one hub.

``run_fleet`` is :func:`~arcus.runtime.cli.app.run_mission` for several robots (docs/fleet.md): one recorder and
one hub session listening on a free loopback port; per robot (``bot1``, ``bot2``, ...) a robot process of its own
that logs in as that robot's identity (``robot@bot2``: it may publish ``bot2``'s telemetry and nothing of the
others'), a loop of its own (probes to executor, its own model, planner and learning) and a harness of its own
(the spec's perturbations), each on the hub's session under its robot's keys (``ZenohBus.for_robot``). The fleet
keeps one tick (:class:`~arcus.runtime.harness.follower.FleetGate`), one world in agreement
(:class:`~arcus.runtime.harness.driver.FleetWorld`) and, with ``fleet.share``, one knowledge of blocked edges (the
loops' fleet facts, ``arcus/<run>/fleet/blocked``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from structlog.contextvars import bind_contextvars, bound_contextvars

from arcus.recordings.mcap_recorder import McapRecorder, RecordObserver
from arcus.recordings.record import record_run
from arcus.recordings.view import ViewDeriver
from arcus.runtime.bus.security import RunCredentials, fleet_identity
from arcus.runtime.bus.zenoh_bus import ZenohBus, free_endpoint, hub_settings
from arcus.runtime.cli.app import (
    Started,
    new_run_id,
    recorder_for,
    reset_for,
    start_loop_and_robot,
    started_task,
    stop_harness,
    stop_started,
    summary_of,
)
from arcus.runtime.cli.drive import collect_reports, drive, stall_bound
from arcus.runtime.cli.summary import RunSummary, perturbations_of
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.errors import SimulatorError
from arcus.runtime.harness.driver import FleetWorld, PerturbationDriver, schedule_of
from arcus.runtime.harness.follower import FleetGate
from arcus.runtime.harness.levels import LevelInputs
from arcus.runtime.loop.parts import FLEET_KEY
from arcus.runtime.messages import FleetFact, Keys, MissionStart, PerturbReport
from arcus.runtime.settings import ArcusSettings

__all__ = ["FleetSummary", "fleet_channels", "fleet_command", "fleet_ids", "run_fleet"]


def fleet_channels(robots: Sequence[str]) -> dict[str, str]:
    """The channels a fleet's live view advertises at once: each robot's (``/bot2/sim/pose``) and the fleet's."""
    from arcus.recordings.live import RUN_CHANNELS

    channels = {f"/{robot}{topic}": schema for robot in robots for topic, schema in RUN_CHANNELS.items()}
    return {**channels, f"/{FLEET_KEY}": FleetFact.SCHEMA}


def fleet_ids(count: int) -> tuple[str, ...]:
    """The robots of a fleet of ``count``: ``bot1``, ``bot2``, ..."""
    return tuple(f"bot{n}" for n in range(1, count + 1))


@dataclass
class FleetSummary:
    """One block per robot and the fleet's line."""

    run_id: str
    recording: str
    robots: dict[str, RunSummary]
    share: bool
    wall_seconds: float
    messages_recorded: int
    recording_error: str = ""
    phases_wall_s: dict[str, float] = field(default_factory=dict)

    @property
    def at_goal(self) -> int:
        """How many robots ended at-goal."""
        return sum(1 for s in self.robots.values() if s.outcome == "at-goal")

    def totals(self) -> dict[str, Any]:
        """The fleet's figures: robots, at-goal, tasks reached of all, its last sim second, wall seconds."""
        tasks = [t for s in self.robots.values() for t in s.tasks]
        return {
            "robots": len(self.robots),
            "at_goal": self.at_goal,
            "tasks_reached": sum(1 for t in tasks if t["reached_at"] is not None),
            "tasks": len(tasks),
            "sim_seconds": max((s.sim_seconds for s in self.robots.values()), default=0.0),
            "wall_seconds": self.wall_seconds,
        }

    def to_json(self) -> dict[str, Any]:
        """The summary as JSON (``--json``): the fleet's figures and each robot's summary."""
        return {
            "run_id": self.run_id,
            "recording": self.recording,
            "share": self.share,
            "robots": {r: s.to_json() for r, s in self.robots.items()},
            "fleet": self.totals(),
            "messages_recorded": self.messages_recorded,
            "phases_wall_s": self.phases_wall_s,
        }

    def render(self) -> str:
        """The summary for a person: a block per robot, then the fleet's line."""
        blocks = [f"== {robot}\n{summary.render()}" for robot, summary in self.robots.items()]
        fleet = self.totals()
        line = (
            f"fleet      {fleet['at_goal']} of {fleet['robots']} robots at-goal, {fleet['tasks_reached']} of "
            f"{fleet['tasks']} tasks, done at {fleet['sim_seconds']:.1f} sim s in {self.wall_seconds:.1f} wall s "
            f"(sharing {'on' if self.share else 'off'})"
        )
        line += f"\nrecording  {self.recording} ({self.messages_recorded} messages)"
        return "\n\n".join([*blocks, line])


@dataclass
class _Member:
    """One robot of the fleet and what runs for it."""

    robot: str
    spec: MissionSpec
    given: LevelInputs
    bus: ZenohBus
    started: Started
    driver: PerturbationDriver
    reports: list[PerturbReport] = field(default_factory=list)
    tasks: list[asyncio.Task[None]] = field(default_factory=list)  # its harness's driver, then its reports


async def run_fleet(
    specs: list[MissionSpec],
    env: EnvMap,
    givens: list[LevelInputs],
    settings: ArcusSettings,
    *,
    run_id: str | None = None,
    out_dir: str | Path | None = None,
    seed: int = 0,
    observers: Sequence[RecordObserver] = (),
) -> FleetSummary:
    """Run one mission per spec, each on a robot of its own, in one lockstep run; return the fleet's summary.

    ``observers`` watch the recording as it is written (the live view, :func:`fleet_channels`)."""
    entered = time.monotonic()
    run_id = run_id or new_run_id()
    robots = fleet_ids(len(specs))
    fleet = settings.fleet.model_copy(update={"members": list(robots)})
    settings = settings.model_copy(update={"robot": robots[0], "fleet": fleet})
    settings = settings.model_copy(update={"timing": settings.timing.model_copy(update={"mode": "lockstep"})})
    keys = Keys(run_id, robots[0])
    path = Path(out_dir or settings.recorder.directory) / f"{run_id}.mcap"
    recorder = _recorder(path, run_id, specs, givens, env=env, settings=settings, seed=seed, observers=observers)
    endpoint = free_endpoint()
    credentials = RunCredentials.new(keys, fleet=robots)
    gate, world = FleetGate(list(robots)), FleetWorld()
    with recorder:
        async with contextlib.AsyncExitStack() as stack:
            hub = await stack.enter_async_context(ZenohBus(keys, hub_settings(credentials, [endpoint])))
            record_task = await started_task(lambda ready: record_run(hub, recorder, ready))
            members: list[_Member] = []
            try:
                for robot, spec, given in zip(robots, specs, givens, strict=True):
                    with bound_contextvars(robot=robot):  # what its tasks log names its robot
                        member = await _join(stack, hub, robot, spec, given, env=env, path=path, gate=gate, world=world)
                        members.append(member)
                        sim = settings.sim.model_copy(update={"frame_prefix": f"{robot}/"})
                        own = settings.model_copy(update={"robot": robot, "sim": sim})
                        identity = fleet_identity("robot", robot)
                        await start_loop_and_robot(
                            member.started, member.bus, env, own, robot="process", endpoint=endpoint,
                            credentials=credentials, identity=identity,
                        )  # fmt: skip
                mission_started = time.monotonic()
                done = await asyncio.gather(*(_drive(m, env, gate, stall_bound(settings)) for m in members))
                wall = time.monotonic() - mission_started
            finally:
                finishing = time.monotonic()
                for member in members:
                    await stop_started(member.started)
                drivers, reports = [m.tasks[0] for m in members], [m.tasks[1] for m in members]
                await stop_harness(drivers, reports, record_task, recorder)
    finish = time.monotonic() - finishing
    phases = {"startup": time.monotonic() - entered - wall - finish, "mission": wall, "finish": finish}
    summaries = {}
    for member, (ended, missing) in zip(members, done, strict=True):
        if ended is None:
            raise SimulatorError(f"{member.robot}: {missing or 'the mission ended without an outcome'}")
        applied = perturbations_of(member.driver.applied, member.reports)
        summaries[member.robot] = summary_of(
            run_id, member.spec, path, recorder, ended, phases=phases, perturbations=applied
        )
    return FleetSummary(
        run_id=run_id,
        recording=str(path),
        robots=summaries,
        share=settings.fleet.share,
        wall_seconds=wall,
        messages_recorded=recorder.count,
        recording_error=recorder.failure,
        phases_wall_s=phases,
    )


def _recorder(
    path: Path,
    run_id: str,
    specs: list[MissionSpec],
    givens: list[LevelInputs],
    *,
    env: EnvMap,
    settings: ArcusSettings,
    seed: int,
    observers: Sequence[RecordObserver],
) -> McapRecorder:
    """The fleet's one recorder: every robot's specs in its metadata, each robot its own frame (bot2/base_link)."""
    robots = settings.fleet.members
    specs_json = {r: s.to_json() for r, s in zip(robots, specs, strict=True)}
    metadata = {"robots": json.dumps(list(robots)), "specs": json.dumps(specs_json)}
    return recorder_for(
        path,
        run_id,
        specs[0],
        env,
        givens[0].truth,
        settings=settings,
        seed=seed,
        metadata=metadata,
        views=ViewDeriver(fleet=True),
        observers=observers,
    )


async def _join(
    stack: contextlib.AsyncExitStack,
    hub: ZenohBus,
    robot: str,
    spec: MissionSpec,
    given: LevelInputs,
    *,
    env: EnvMap,
    path: Path,
    gate: FleetGate,
    world: FleetWorld,
) -> _Member:
    """One robot's harness on the hub's session under its keys (its robot and loop are started after)."""
    bus = hub.for_robot(robot)
    schedule = schedule_of(spec) if spec.level != "a" else []
    driver = PerturbationDriver(bus, env, schedule, lockstep=True, gate=gate, world=world)
    started = Started(stack, path.with_name(f"{path.stem}.{robot}.mcap"))  # its robot's log: <run>.<robot>.robot.log
    member = _Member(robot, spec, given, bus, started, driver)
    member.tasks = [
        await started_task(driver.run),
        await started_task(lambda ready: collect_reports(bus, member.reports, ready)),
    ]
    return member


async def _drive(member: _Member, env: EnvMap, gate: FleetGate, stall_wall_s: float) -> tuple[Any, str]:
    """Place one robot, start its mission, wait for its end; it leaves the fleet's tick then, whatever happened."""
    bind_contextvars(robot=member.robot)  # this task's log lines name its robot
    given = member.given
    start = MissionStart(sim_time=0.0, spec=member.spec.to_json(), front=given.front or [], learning=given.learning)
    reset = reset_for(member.spec, env, given.truth)
    try:
        done, missing, _wall = await drive(
            member.bus,
            start,
            reset,
            member.started.robot,
            driver=member.driver,
            lockstep=True,
            stall_wall_s=stall_wall_s,
        )
    finally:
        await gate.leave(member.robot)
    return done, missing


def fleet_command(args: Any, settings: ArcusSettings, env: EnvMap) -> int:
    """``arcus run A.json B.json ...``: check every spec first (one line naming the bad one, exit 2), then run."""
    from arcus.runtime.cli.options import checked_spec, finish_run, run_main_task
    from arcus.runtime.domain.spec import load_spec
    from arcus.runtime.errors import InputError
    from arcus.runtime.harness.levels import level_inputs
    from arcus.runtime.logs import configure_logging

    for flag, given in (("--attach", args.attach), ("--apart", args.apart)):
        if given:
            raise InputError("arguments", flag, "not with several specs (a fleet) yet")
    specs, givens = [], []
    for source in args.spec:
        spec = checked_spec(load_spec(source), source, env, args.level)
        specs.append(spec)
        givens.append(level_inputs(spec, args.seed, source))
    if args.no_share:
        settings = settings.model_copy(update={"fleet": settings.fleet.model_copy(update={"share": False})})
    observers = _live(args.live, fleet_ids(len(specs))) if args.live is not None else []
    configure_logging(quiet=True)
    fleet = run_fleet(
        specs, env, givens, settings, run_id=args.run_id, out_dir=args.out, seed=args.seed, observers=observers
    )
    return finish_run(run_main_task(fleet), args.json)


def _live(port: int, robots: Sequence[str]) -> list[Any]:
    """The fleet's live view on ``port``, opened now (a port in use is refused before anything starts)."""
    import sys

    from arcus.runtime.cli.options import open_live_view

    live = open_live_view(port, fleet_channels(robots))
    print(
        f"arcus: live view of {len(robots)} robots on ws://127.0.0.1:{live.port} (Foxglove: Open connection; "
        f"layout: arcus layout --robots {','.join(robots)} -o fleet-layout.json, then Layouts, Import from file)",
        file=sys.stderr,
    )
    return [live]
