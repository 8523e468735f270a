"""The spine's subcommands: ``run``, ``daemon``, ``sim``, ``regress``, ``rerun``, ``replay`` (``info``, ``cat`` and
``layout`` are in ``arcus.recordings.cli``)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from arcus.runtime.cli.argtypes import finite_float, tcp_port
from arcus.runtime.errors import InputError

if TYPE_CHECKING:
    import asyncio

__all__ = ["command_map", "command_settings", "cut_note", "read_arcus", "register", "run_main_task"]


_LIVE_HELP = (
    "also serve the run to Foxglove on ws://127.0.0.1:PORT (default 8765; needs arcus[live]); "
    "arcus run --live paces the sim at real time unless --rtf is given"
)


def register(sub: Any) -> None:
    """Add the spine's subcommands to the ``arcus`` parser."""
    p = sub.add_parser("run", help="run a mission: robot process, daemon and recorder; print its summary")
    p.add_argument("spec", nargs="?", help="CP1/RoboTest spec (default: CP1's sample mission)")
    p.add_argument("--config", help="arcus.toml settings file")
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--out", help="folder for the recording (default: runs/)")
    p.add_argument("--run-id", help="run id (default: time and a random suffix)")
    p.add_argument("--seed", type=int, default=0, help="seed recorded with the run")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--rtf", type=finite_float, help="cap the sim at RTF x real time (default: as fast as it can; with --live, 1)"
    )
    p.add_argument(
        "--level",
        choices=["a", "b", "c", "d"],
        help="a: no perturbations, reactive; b: perturbations, reactive; c: perturbations, adaptive; "
        "d: c with online re-learning (default: the spec's)",
    )
    p.add_argument(
        "--attach",
        metavar="RUN",
        help="start nothing: join the daemon and robot already running under run id RUN (see arcus daemon/sim)",
    )
    p.add_argument(
        "--connect", action="append", help="with --attach: Zenoh endpoint of the daemon (tls/HOST:PORT: another host)"
    )
    p.add_argument(
        "--credentials",
        metavar="FILE",
        help="with --attach: the secured daemon's harness.credentials (default $ARCUS_CREDENTIALS)",
    )
    p.add_argument("--insecure", action="store_true", help=_INSECURE_HELP)
    p.add_argument("--live", nargs="?", type=tcp_port, const=8765, metavar="PORT", help=_LIVE_HELP)
    p.set_defaults(handler=_run)

    p = sub.add_parser("daemon", help="the runtime alone, waiting for a robot and a mission over Zenoh")
    _network_args(p)
    p.add_argument(
        "--credentials",
        metavar="DIR",
        help="secure the run: make the run's certificate authority and a new private folder DIR holding one "
        "credentials bundle per member (robot.credentials for arcus sim, harness.credentials for arcus run --attach, "
        "perturber.credentials for arcus perturb) and admit only sessions holding them (on tls/ endpoints by "
        "mutual TLS); removed when the daemon exits",
    )
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--live", nargs="?", type=tcp_port, const=8765, metavar="PORT", help=_LIVE_HELP)
    p.add_argument(
        "--timing",
        choices=["free", "lockstep"],
        default="free",
        help="free (default): decide as messages come; lockstep: with arcus sim --timing lockstep and a harness",
    )
    p.set_defaults(handler=_daemon)

    p = sub.add_parser("sim", help="the robot process alone")
    _network_args(p)
    p.add_argument(
        "--credentials", metavar="FILE", help="join a secured run with its credentials (default $ARCUS_CREDENTIALS)"
    )
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--settings-json", help=argparse.SUPPRESS)
    p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    p.add_argument("--map-json", help=argparse.SUPPRESS)
    p.add_argument("--rtf", type=finite_float, help="cap the sim at RTF x real time (default: as fast as it can)")
    p.add_argument(
        "--timing",
        choices=["free", "lockstep"],
        default="free",
        help="free (default): step freely, for perturbing by hand; lockstep: wait at each tick for the daemon "
        "(arcus daemon --timing lockstep)",
    )
    p.set_defaults(handler=_sim)

    p = sub.add_parser(
        "regress",
        help="replay a recording's inputs through the loop (no robot) and diff every decision; "
        "exit 3 on a difference, 4 if the file is cut short",
    )
    p.add_argument("recording", help="an arcus run recording (.mcap)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "--tolerance", type=finite_float, default=0.0, help="relative tolerance on floats (default 0: exact)"
    )
    p.set_defaults(handler=_regress)

    p = sub.add_parser(
        "rerun",
        help="re-execute a recorded run with the robot (spec, seed, settings, models from the file) in lockstep "
        "and diff the new run against the old; exit 3 on a difference",
    )
    p.add_argument("recording", help="an arcus run recording (.mcap)")
    p.add_argument("--out", help="folder for the new recording (default: runs/)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument(
        "--tolerance",
        type=finite_float,
        default=0.0,
        help="relative tolerance on floats, decisions and telemetry (default 0: exact, for the same machine)",
    )
    p.set_defaults(handler=_rerun)

    p = sub.add_parser(
        "replay",
        help="re-publish a recording onto the bus, with controls: space pauses, -> steps, up/down change the rate",
    )
    p.add_argument("recording", help="an MCAP file written by arcus run")
    _network_args(p, run_help="run id to publish under (default: the recorded run id with -replay)")
    p.add_argument("--rate", type=finite_float, default=1.0, help="speed-up over recorded sim timing; 0 = flat out")
    p.add_argument("--start", type=finite_float, default=0.0, help="sim second to start from")
    p.add_argument("--until", type=finite_float, help="sim second to stop at")
    p.add_argument(
        "--topics",
        action="append",
        metavar="GLOB",
        help="glob over the topics to replay: keys ('*/sim/*') or the file's ('/sim/*'); repeat to add more "
        "(default: every topic)",
    )
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.add_argument(
        "--paused",
        action="store_true",
        help="start paused: space or Enter on a terminal, or a resume on the bus (replay/control), starts it",
    )
    p.add_argument("--same-run", action="store_true", help="publish under the recorded run id")
    p.set_defaults(handler=_replay)


_INSECURE_HELP = (
    "allow an open session beyond loopback (with zenoh.allow_remote and no credentials): anyone who reaches it can "
    "drive the robot"
)


def _network_args(p: argparse.ArgumentParser, *, run_help: str = "") -> None:
    p.add_argument("--config", help="arcus.toml settings file")
    p.add_argument("--run", help=run_help or "run id (daemon: default a new one; others: required to join it)")
    p.add_argument("--robot", help="robot id (default from settings: bot)")
    p.add_argument(
        "--listen", action="append", help="Zenoh endpoint to listen on (repeatable; tls/HOST:PORT: mutual TLS)"
    )
    p.add_argument(
        "--connect", action="append", help="Zenoh endpoint to connect to (repeatable; tls/HOST:PORT: mutual TLS)"
    )
    p.add_argument("--insecure", action="store_true", help=_INSECURE_HELP)


def _credentials_path(args: argparse.Namespace) -> str | None:
    """The credentials file named by ``--credentials`` or ``$ARCUS_CREDENTIALS``, if any."""
    from arcus.runtime.bus.security import CREDENTIALS_ENV

    return getattr(args, "credentials", None) or os.environ.get(CREDENTIALS_ENV) or None


def command_settings(args: argparse.Namespace) -> Any:
    """A command's settings: ``--settings-json`` (a robot started by a run) or ``--config``'s file, ``--rtf`` applied.

    Raises:
        InputError: a setting that does not validate, or a negative ``--rtf`` (exit 2, one line).
    """
    from arcus.runtime.settings import ArcusSettings, load_settings

    if getattr(args, "settings_json", None):
        from pydantic import ValidationError

        try:
            settings = ArcusSettings.model_validate_json(args.settings_json)
        except ValidationError as exc:  # one line naming the setting: the parent prints it as the robot's refusal
            first = exc.errors()[0]
            raise InputError("--settings-json", ".".join(str(p) for p in first["loc"]), first["msg"]) from None
    else:
        settings = load_settings(args.config)
    rtf = getattr(args, "rtf", None)
    if rtf is not None:
        if rtf < 0:
            raise InputError("arguments", "--rtf", "must be 0 (no cap) or more")
        settings = settings.model_copy(update={"sim": settings.sim.model_copy(update={"real_time_factor": rtf})})
    return settings


def command_map(path: str | None) -> Any:
    """The map a command's ``--map`` names, or CP1's when it names none."""
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.envmap import load_map

    return load_map(Path(path)) if path else cp1.default_map()


def _zenoh(args: argparse.Namespace, settings: Any, *, client: bool, identity: str = "") -> Any:
    """The session's settings; with ``identity`` and a credentials file, a member of a secured run."""
    from arcus.runtime.bus.security import RunCredentials
    from arcus.runtime.bus.zenoh_bus import ZenohSettings, member_settings

    listen = args.listen if args.listen is not None else ([] if client else settings.zenoh.listen)
    connect = (
        args.connect if args.connect is not None else (settings.zenoh.listen if client else settings.zenoh.connect)
    )
    path = _credentials_path(args) if identity else None
    if path is None:
        insecure = bool(getattr(args, "insecure", False)) or settings.zenoh.insecure
        return ZenohSettings(
            listen=listen, connect=connect, allow_remote=settings.zenoh.allow_remote, insecure=insecure
        )
    return member_settings(RunCredentials.read(path), identity, connect)


def _keys(args: argparse.Namespace, settings: Any, *, required: bool) -> Any:
    from arcus.runtime.cli.app import new_run_id
    from arcus.runtime.messages import Keys

    if required and not args.run:
        raise InputError("arguments", "--run", "give the run id of the daemon to join")
    return Keys(args.run or new_run_id(), args.robot or settings.robot)


def run_main_task(coro: Any) -> Any:
    """Run ``coro`` as the main task; SIGTERM and SIGINT cancel it, so cleanup runs.

    Both are handled here rather than left to Python's SIGINT handling: a process started in the background by a
    non-interactive shell inherits SIGINT ignored, and ``kill -INT`` must still stop a run cleanly.
    """
    import asyncio
    import signal

    async def wrapper() -> Any:
        task = asyncio.current_task()
        assert task is not None
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGTERM, signal.SIGINT):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(signum, task.cancel)
        return await coro

    try:
        return asyncio.run(wrapper())
    except (asyncio.CancelledError, KeyboardInterrupt):  # SIGTERM, SIGINT: cleanup has run
        return None


def _run(args: argparse.Namespace) -> int:
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.spec import load_spec
    from arcus.runtime.harness.driver import schedule_of
    from arcus.runtime.harness.levels import level_inputs

    if args.live is not None and args.rtf is None:
        args.rtf = 1.0  # a run watched live goes at the robot's own pace, not over before a viewer is open
    settings = command_settings(args)
    env = command_map(args.map)
    source = args.spec or "default spec"
    spec = load_spec(args.spec) if args.spec else cp1.default_spec()
    if args.level:
        spec = dataclasses.replace(spec, level=args.level)
    spec.check_against(env, source)
    schedule_of(spec, source)  # refuse a malformed perturbation list before starting anything
    given = level_inputs(spec, args.seed, source)
    # Only now, with the input known good, load the adapters (PyBullet, Zenoh, MCAP) and start anything.
    from arcus.runtime.cli.app import run_mission
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    attach = None
    if args.attach:
        from arcus.runtime.bus.zenoh_bus import ZenohSettings

        connect = args.connect or settings.zenoh.listen
        credentials = _credentials_path(args)
        if credentials:  # a secured daemon (arcus daemon --credentials): join as the harness
            from arcus.runtime.bus.security import RunCredentials
            from arcus.runtime.bus.zenoh_bus import member_settings

            attach = member_settings(RunCredentials.read(credentials), "harness", connect)
        else:
            insecure = args.insecure or settings.zenoh.insecure
            attach = ZenohSettings(connect=connect, allow_remote=settings.zenoh.allow_remote, insecure=insecure)
        attach.check()
    run_id = args.attach or args.run_id
    observers = _observers(args)
    summary = run_main_task(
        run_mission(
            spec,
            env,
            given.truth,
            settings,
            front=given.front,
            learning=given.learning,
            run_id=run_id,
            out_dir=args.out,
            seed=args.seed,
            attach=attach,
            observers=observers,
        )
    )
    if summary is None:
        print("arcus: run interrupted; the recording was finished", file=sys.stderr)
        return 130
    print(json.dumps(summary.to_json(), indent=2) if args.json else summary.render())
    if summary.recording_error:  # the disk filled up (or turned read-only) during the run: the mission went on
        print(f"arcus: {summary.recording_error}; the recording is readable up to there", file=sys.stderr)
        return 1
    return 0


def _observers(args: argparse.Namespace) -> list[Any]:
    """What watches the run besides the recording: the live view (--live), a status line on a terminal."""
    observers: list[Any] = []
    if args.live is not None:
        from arcus.runtime.bus.endpoints import check_port_free

        check_port_free([f"tcp/127.0.0.1:{args.live}"], "--live")
        from arcus.recordings.live import FoxgloveLiveView
        from arcus.runtime.errors import RecordingError

        live = FoxgloveLiveView(args.live)
        try:
            live.open()  # now, so a port in use is refused before anything starts; the recorder finds it open
        except RecordingError as exc:
            raise InputError("--live", "", str(exc)) from None
        observers.append(live)
        print(
            f"arcus: live view on ws://127.0.0.1:{live.port} (Foxglove: Open connection, Foxglove WebSocket; "
            "layout: arcus layout -o arcus-layout.json, then Layouts, Import from file)",
            file=sys.stderr,
        )
    if sys.stderr.isatty():
        from arcus.recordings.status import RunStatusLine

        observers.append(RunStatusLine(sys.stderr))
    return observers


def _daemon(args: argparse.Namespace) -> int:
    import asyncio

    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.clock import SystemClock
    from arcus.runtime.logs import bind_log_context, configure_logging
    from arcus.runtime.loop.dataflow import run_loop

    settings = command_settings(args)
    settings = settings.model_copy(update={"timing": settings.timing.model_copy(update={"mode": args.timing})})
    configure_logging()
    env = command_map(args.map)
    keys = _keys(args, settings, required=False)
    bind_log_context(run=keys.run_id, robot=keys.robot)
    if args.live is not None:
        from arcus.runtime.bus.endpoints import check_port_free

        check_port_free([f"tcp/127.0.0.1:{args.live}"], "--live")
    network, files = _daemon_network(args, settings, keys)
    first = f"arcus daemon: run {keys.run_id}, robot {keys.robot}, listening on {list(network.listen)}"
    if files:
        given = ", ".join(f"{path} for {command}" for path, command in files)
        first += f", credentials in {args.credentials} ({given})"
        until = network.credentials.valid_until()
        if network.tls and until is not None:
            first += f", mutual TLS (this run's authority, certificates valid until {until:%Y-%m-%d %H:%M} UTC)"
    else:
        from arcus.runtime.bus.zenoh_bus import on_loopback

        local = all(on_loopback(e) for e in network.listen)
        who = "any process on this host" if local else "anyone who reaches it (--insecure)"
        first += f": OPEN, {who} can drive the robot ({_OPEN_HINT})"
        import structlog

        structlog.get_logger(component="daemon").warning("daemon_open", run=keys.run_id, hint=_OPEN_HINT)

    refusals = None
    if network.tls:  # a TLS link the hub refuses (no certificate, another run's) is logged, rate-limited
        import structlog

        from arcus.runtime.bus.ratelimit import RejectionLog
        from arcus.runtime.bus.zenoh_bus import relay_link_refusals

        refusals = RejectionLog(structlog.get_logger(component="hub"), "link_refused")
        where = ",".join(network.listen)
        relay_link_refusals(lambda reason: refusals.rejected(where, reason, reason))

    async def main() -> None:
        async with ZenohBus(keys, network) as bus:
            live = await _start_live(bus, args.live) if args.live is not None else None
            try:
                ready = asyncio.Event()
                task = asyncio.create_task(run_loop(bus, env, settings, ready, clock=SystemClock()))
                await ready.wait()
                print(first, flush=True)
                await task
            finally:
                if live is not None:
                    live.cancel()
                    await asyncio.wait({live}, timeout=5.0)

    try:
        run_main_task(main())
    finally:
        if refusals is not None:
            refusals.flush()  # the counts of refused links not yet logged
        if files:  # the run's passwords die with its hub: leave none behind
            from arcus.runtime.bus.security import remove_member_files

            remove_member_files(Path(args.credentials))
    return 0


_OPEN_HINT = "give --credentials DIR to admit only the run's own sessions"


def _daemon_network(args: argparse.Namespace, settings: Any, keys: Any) -> tuple[Any, list[tuple[str, str]]]:
    """The daemon's session settings, and with ``--credentials DIR`` the member files it wrote: (path, command).

    Everything is checked before a file is written: the endpoints (a port beyond 65535, one already taken: exit 2).
    """
    from arcus.runtime.bus.endpoints import check_endpoint, check_port_free

    network = _zenoh(args, settings, client=False)
    if args.credentials:  # the hub's checks (TLS needs credentials, loopback otherwise) come once they are made
        for endpoint in network.listen:
            check_endpoint(endpoint, "--listen")
    else:
        network.check()
    check_port_free(network.listen, "--listen")
    if not args.credentials:
        return network, []
    from arcus.runtime.bus.security import COMMAND_OF, RunCredentials
    from arcus.runtime.bus.zenoh_bus import hub_settings, is_tls

    # The daemon is the hub: every password stays in this process, and the run's authority (its CA's key dropped
    # once the certificates are issued) names the hosts the hub listens on, which members check.
    hosts = [check_endpoint(e, "--listen")[1] for e in network.listen if is_tls(e)]
    lifetime_s = settings.zenoh.certificate_lifetime_h * 3600.0
    credentials = RunCredentials.new(keys).with_authority(lifetime_s=lifetime_s, hub_hosts=hosts)
    network = hub_settings(credentials, network.listen)
    network.check()
    written = credentials.only(*COMMAND_OF).write_members(args.credentials)
    return network, [(str(path), COMMAND_OF[identity]) for identity, path in written.items()]


async def _start_live(bus: Any, port: int) -> asyncio.Task[None]:
    """The daemon's live view, in its own task so the loop never waits on a viewer."""
    import asyncio

    from arcus.recordings.live import FoxgloveLiveView, feed_live

    ready = asyncio.Event()
    task = asyncio.create_task(feed_live(bus, FoxgloveLiveView(port), ready))
    waiting = asyncio.create_task(ready.wait())
    await asyncio.wait({task, waiting}, return_when=asyncio.FIRST_COMPLETED)
    waiting.cancel()
    if task.done():
        from arcus.runtime.errors import RecordingError

        try:
            task.result()  # it failed before serving (the port is taken): raise that
        except RecordingError as exc:
            raise InputError("--live", "", str(exc)) from None
    print(f"arcus daemon: live view on ws://127.0.0.1:{port}", flush=True)
    return task


def _sim(args: argparse.Namespace) -> int:
    import asyncio

    from arcus.robot_sim.process import serve_robot
    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.logs import bind_log_context, configure_logging

    settings = command_settings(args)
    configure_logging(relay=bool(args.settings_json))  # started by a run, which relays its events (arcus.runtime.logs)
    if args.map_json:
        from arcus.runtime.domain.envmap import parse_map

        env = parse_map(json.loads(args.map_json), "--map-json")
    else:
        env = command_map(args.map)
    keys = _keys(args, settings, required=True)
    bind_log_context(run=keys.run_id, robot=keys.robot)
    network = _zenoh(args, settings, client=True, identity="robot")

    async def orphaned(parent: int) -> None:
        """Return once the process that started us is gone (then getppid() changes)."""
        while os.getppid() == parent:  # noqa: ASYNC110 - the OS offers no event for a parent's death
            await asyncio.sleep(0.5)

    async def main() -> None:
        async with ZenohBus(keys, network) as bus:
            timing = settings.timing if args.settings_json else None
            if not args.settings_json and args.timing == "lockstep":  # by hand: no harness gates, the daemon does
                timing = settings.timing.model_copy(update={"mode": "lockstep", "release_on": "consumed"})
            robot = asyncio.create_task(serve_robot(bus, env, settings.sim, timing=timing))
            if args.parent_pid:
                watch = asyncio.create_task(orphaned(args.parent_pid))
                await asyncio.wait({robot, watch}, return_when=asyncio.FIRST_COMPLETED)
                robot.cancel()
                watch.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await robot

    run_main_task(main())
    return 0


#: Exit codes of regress and rerun: a decision differs; the recording was cut short (what it holds was compared).
EXIT_DIFFERENT = 3
EXIT_CUT_SHORT = 4


def read_arcus(path: str) -> Any:
    """Read an Arcus recording, of any schema version (a damaged one as far as it goes).

    Raises:
        InputError: not MCAP, or no arcus metadata (exit 2, one line).
    """
    from arcus.recordings.mcap_recorder import read_recording
    from arcus.recordings.regress import arcus_metadata
    from arcus.runtime.errors import RecordingError

    try:
        recording = read_recording(path)
    except RecordingError as exc:
        raise InputError(path, "", str(exc)) from None
    with _damage_explains(recording, path):
        arcus_metadata(recording, path)
    return recording


@contextlib.contextmanager
def _damage_explains(recording: Any, path: str) -> Any:
    """Within: a recording that is damaged and fails a check is damaged (exit 4), not bad input (exit 2)."""
    from arcus.runtime.errors import DamagedRecording

    try:
        yield
    except (InputError, ValueError, KeyError) as exc:
        if recording.damage:
            raise DamagedRecording(f"{cut_note(recording, path)}; then: {_one_line(exc)}") from None
        if isinstance(exc, InputError):
            raise
        # What Arcus wrote does not parse: damage no CRC could show (a file without the data-section CRC).
        why = "its CRCs pass"
        if recording.data_crc is False:
            why = "it carries no data-section CRC (recorded before issue 22)"
        raise DamagedRecording(f"{path} is damaged: {_one_line(exc)} ({why})") from None


def _one_line(exc: BaseException) -> str:
    from pydantic import ValidationError

    if isinstance(exc, ValidationError):
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        return f"{where + ': ' if where else ''}{first['msg']}"
    return " ".join(str(exc).split())[:300]


def _open_run(path: str) -> tuple[Any, Any, Any]:
    """Read an arcus run recording of this schema version: (recording, map, settings).

    Raises:
        InputError: not MCAP, no arcus metadata, another schema version, no map (exit 2, one line).
    """
    from arcus.recordings.regress import check_version
    from arcus.runtime.domain.envmap import parse_map
    from arcus.runtime.settings import ArcusSettings

    recording = read_arcus(path)
    with _damage_explains(recording, path):
        check_version(recording, path)
        if "map.json" not in recording.attachments:
            raise InputError(path, "attachments", "no map.json: not an arcus run recording")
        env = parse_map(json.loads(recording.attachments["map.json"]), f"{path}: map.json")
        settings = ArcusSettings.model_validate_json(recording.metadata["arcus"].get("settings", "{}"))
    return recording, env, settings


_UNCHECKED = (
    "note: this recording carries no data-section CRC (recorded before issue 22): its chunks passed their CRCs, but "
    "damage to its metadata (settings, spec) cannot be ruled out"
)


def cut_note(recording: Any, path: str) -> str:
    """One line saying where a damaged or cut recording stops being readable."""
    times = [m.log_time_ns for m in recording.messages]
    end = max(times) / 1e9 if times else 0.0
    if recording.damage:
        first = recording.damage[0].render()
        more = f" and {len(recording.damage) - 1} more damaged parts" if len(recording.damage) > 1 else ""
        return f"{path} is damaged: {first}{more}; what it holds was used, up to sim {end:.1f} s"
    return f"{path} is cut short: it stops at sim {end:.1f} s (the rest is missing or damaged)"


def _regress(args: argparse.Namespace) -> int:
    from arcus.recordings.regress import regress

    if args.tolerance < 0:
        raise InputError("arguments", "--tolerance", "must be 0 (exact) or more")
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    recording, env, settings = _open_run(args.recording)
    with _damage_explains(recording, args.recording):
        report = regress(recording, env, settings, tolerance=args.tolerance)
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        for key, count in report.compared.items():
            print(f"{count:>7}  {key}")
        if report.cut_at_s is not None:
            print(cut_note(recording, args.recording))
        print(report.difference.render() if report.difference else "reproduced every recorded decision")
    if recording.damage:  # a difference in a damaged file is no evidence against the loop
        if report.difference is not None:
            print(f"{cut_note(recording, args.recording)}: the difference may come from the damage", file=sys.stderr)
        return EXIT_CUT_SHORT
    if report.difference is not None:
        if recording.data_crc is False:
            print(_UNCHECKED, file=sys.stderr)
        return EXIT_DIFFERENT
    return EXIT_CUT_SHORT if report.cut_at_s is not None else 0


def _rerun(args: argparse.Namespace) -> int:
    from arcus.runtime.cli.rerun import rerun
    from arcus.runtime.logs import configure_logging

    if args.tolerance < 0:
        raise InputError("arguments", "--tolerance", "must be 0 (exact) or more")
    recording, env, settings = _open_run(args.recording)
    if not recording.complete:
        print(cut_note(recording, args.recording), file=sys.stderr)
    if recording.metadata["arcus"].get("timing", "lockstep") != "lockstep":
        print(f"{args.recording} was recorded in free timing: a lockstep rerun may decide otherwise", file=sys.stderr)
    configure_logging(quiet=True)
    with _damage_explains(recording, args.recording):
        result = run_main_task(rerun(recording, env, settings, out_dir=args.out, tolerance=args.tolerance))
    if result is None:
        print("arcus: rerun interrupted", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print(result.render())
    if recording.damage:  # a difference in a damaged file is no evidence against the loop
        if not result.ok:
            print(f"{cut_note(recording, args.recording)}: the difference may come from the damage", file=sys.stderr)
        return EXIT_CUT_SHORT
    if not result.ok:
        if recording.data_crc is False:
            print(_UNCHECKED, file=sys.stderr)
        return EXIT_DIFFERENT
    return EXIT_CUT_SHORT if not recording.complete else 0


#: How long ``replay --same-run`` looks for a session of the run that would receive it.
_SAME_RUN_WAIT_S = 3.0
_NOBODY = (
    "no session of run {run} subscribes to it: a secured run's hub admits no replay (re-publishing the robot's and the "
    "daemon's keys would be forging them), and no open session of that run is listening; replay under a run id of "
    "its own (without --same-run)"
)


def _replay(args: argparse.Namespace) -> int:
    import asyncio

    from arcus.recordings.playback import CONTROL_KEY, KeyboardControls, PlaybackControl, control_handler
    from arcus.recordings.replay import ReplayOptions, check_plan, plan_replay, replay
    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.messages import Keys

    if args.rate < 0:
        raise InputError("arguments", "--rate", "must be 0 (flat out) or more")
    settings = command_settings(args)
    recording = read_arcus(args.recording)
    topics = tuple(args.topics or ("*",))
    options = ReplayOptions(args.rate, args.start, args.until, topics, args.loop, args.same_run)
    old_run = recording.metadata.get("arcus", {}).get("run_id", "replay")
    keys = Keys(old_run if args.same_run else (args.run or f"{old_run}-replay"), args.robot or settings.robot)
    plan = plan_replay(recording, options, None if args.same_run else keys)
    check_plan(recording, options, plan, args.recording)
    network = _zenoh(args, settings, client=True)
    control = PlaybackControl(args.rate, paused=args.paused)
    control.load([t for t, _, _ in plan])  # so the first status query already says how many
    terminal = sys.stderr.isatty() and sys.stdin.isatty()

    async def main() -> int:
        async with (
            ZenohBus(keys, network) as bus,
            bus.serve(bus.keys.key(*CONTROL_KEY), control_handler(control)),  # type: ignore[arg-type]
        ):
            print(
                f"replaying {len(plan)} messages under run {keys.run_id}; control: {bus.keys.key(*CONTROL_KEY)}"
                + (" (paused)" if args.paused else ""),
                file=sys.stderr,
                flush=True,
            )
            await asyncio.sleep(0.5)  # let subscribers on the network see this session
            if args.same_run and not await bus.has_subscribers(keys.key("sim", "clock"), _SAME_RUN_WAIT_S):
                raise InputError("--same-run", "", _NOBODY.format(run=keys.run_id))
            with contextlib.ExitStack() as stack:
                progress = None
                if terminal:
                    stack.enter_context(KeyboardControls(control))
                    progress = stack.enter_context(_progress_line(control))
                elif args.paused and not sys.stdin.closed:
                    loop = asyncio.get_running_loop()

                    def resume_on_input() -> None:
                        loop.remove_reader(sys.stdin)
                        control.resume()

                    with contextlib.suppress(OSError, ValueError, NotImplementedError):
                        loop.add_reader(sys.stdin, resume_on_input)
                sent = await replay(plan, bus.publish_raw, options, control=control, on_progress=progress)
            await asyncio.sleep(0.2)
            return sent

    sent = run_main_task(main())
    print(f"replayed {sent or control.sent} messages under run {keys.run_id}")
    if not recording.complete:
        print(cut_note(recording, args.recording), file=sys.stderr)
        return EXIT_CUT_SHORT
    return 0


@contextlib.contextmanager
def _progress_line(control: Any) -> Any:
    """On a terminal: the replay's progress line (rich's live display), redrawn a few times a second."""
    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    with Live(Text(control.render()), console=Console(stderr=True), refresh_per_second=5, transient=False) as live:
        yield lambda c: live.update(Text(c.render()))
        live.update(Text(control.render()))
