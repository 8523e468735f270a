"""The spine's subcommands: ``run``, ``daemon``, ``sim``, ``regress``, ``rerun``, ``replay`` (``info``, ``cat`` and
``layout`` are in ``arcus.recordings.cli``). ``regress``, ``rerun`` and ``replay`` live in ``recording_commands.py``,
what the commands share (settings, map, network arguments, the main task) in ``options.py``."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from arcus.runtime.cli.argtypes import finite_float, tcp_port
from arcus.runtime.cli.component_command import apart_names
from arcus.runtime.cli.options import (
    INSECURE_HELP,
    LIVE_HELP,
    checked_spec,
    command_keys,
    command_map,
    command_settings,
    credentials_path,
    finish_run,
    joined_run,
    network_args,
    open_live_view,
    orphaned,
    run_main_task,
    zenoh_settings,
)
from arcus.runtime.cli.recording_commands import add_regress, add_replay, add_rerun
from arcus.runtime.errors import InputError

if TYPE_CHECKING:
    import asyncio

__all__ = ["apart_channels", "command_map", "command_settings", "register", "run_main_task"]


def register(sub: Any) -> None:
    """Add the spine's subcommands to the ``arcus`` parser."""
    _add_run(sub)
    _add_daemon(sub)
    _add_sim(sub)
    add_regress(sub)
    add_rerun(sub)
    add_replay(sub)


def _add_run(sub: Any) -> None:
    p = sub.add_parser("run", help="run a mission: robot process, daemon and recorder; print its summary")
    p.add_argument(
        "spec",
        nargs="*",
        metavar="SPEC",
        help="CP1/RoboTest spec (default: CP1's sample mission); several: a fleet, a robot per spec (bot1, bot2, ...)",
    )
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
    p.add_argument("--insecure", action="store_true", help=INSECURE_HELP)
    p.add_argument("--live", nargs="?", type=tcp_port, const=8765, metavar="PORT", help=LIVE_HELP)
    p.add_argument(
        "--apart",
        metavar="NAMES",
        help="run these components (comma-separated: a probe or gauge by name, probes, gauges, model_manager, "
        "analysis, planner, executor) in processes of their own, joined over the bus: the same decisions",
    )
    p.add_argument(
        "--no-share",
        action="store_true",
        help="a fleet: each robot's loop keeps what it finds to itself (fleet.share = false), for comparison",
    )
    p.set_defaults(handler=_run)


def _add_daemon(sub: Any) -> None:
    p = sub.add_parser("daemon", help="the runtime alone, waiting for a robot and a mission over Zenoh")
    network_args(p)
    p.add_argument(
        "--credentials",
        metavar="DIR",
        help="secure the run: make the run's certificate authority and a new private folder DIR holding one "
        "credentials bundle per member (robot.credentials for arcus sim, harness.credentials for arcus run --attach, "
        "perturber.credentials for arcus perturb) and admit only sessions holding them (on tls/ endpoints by "
        "mutual TLS); removed when the daemon exits",
    )
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--live", nargs="?", type=tcp_port, const=8765, metavar="PORT", help=LIVE_HELP)
    p.add_argument(
        "--timing",
        choices=["free", "lockstep"],
        default="free",
        help="free (default): decide as messages come; lockstep: with arcus sim --timing lockstep and a harness",
    )
    p.add_argument(
        "--without",
        metavar="NAMES",
        help="leave these components (as --apart of arcus run names them) to arcus component NAME; no mission "
        "starts while one is missing",
    )
    p.set_defaults(handler=_daemon)


def _add_sim(sub: Any) -> None:
    p = sub.add_parser("sim", help="the robot process alone")
    network_args(p)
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


def _run(args: argparse.Namespace) -> int:
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.spec import load_spec
    from arcus.runtime.harness.levels import level_inputs

    if args.live is not None and args.rtf is None:
        args.rtf = 1.0  # a run watched live goes at the robot's own pace, not over before a viewer is open
    settings = command_settings(args)
    env = command_map(args.map)
    if len(args.spec) > 1:
        from arcus.runtime.cli.fleet import fleet_command

        return fleet_command(args, settings, env)
    source = args.spec[0] if args.spec else "default spec"
    spec = checked_spec(load_spec(source) if args.spec else cp1.default_spec(), source, env, args.level)
    apart = apart_names(args.apart, "--apart")
    if apart and args.attach:
        raise InputError("arguments", "--apart", "with --attach the daemon's components are started by hand")
    given = level_inputs(spec, args.seed, source)
    # Only now, with the input known good, load the adapters (PyBullet, Zenoh, MCAP) and start anything.
    from arcus.runtime.cli.app import run_at_level
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    attach = None
    if args.attach:
        from arcus.runtime.bus.zenoh_bus import ZenohSettings

        connect = args.connect or settings.zenoh.listen
        credentials = credentials_path(args)
        if credentials:  # a secured daemon (arcus daemon --credentials): join as the harness
            from arcus.runtime.bus.security import RunCredentials
            from arcus.runtime.bus.zenoh_bus import member_settings

            attach = member_settings(RunCredentials.read(credentials), "harness", connect)
        else:
            insecure = args.insecure or settings.zenoh.insecure
            attach = ZenohSettings(connect=connect, allow_remote=settings.zenoh.allow_remote, insecure=insecure)
        attach.check()
    run_id = args.attach or args.run_id
    observers = _observers(args, apart)
    summary = run_main_task(
        run_at_level(
            spec,
            env,
            given,
            settings,
            run_id=run_id,
            out_dir=args.out,
            seed=args.seed,
            attach=attach,
            observers=observers,
            apart=apart,
        )
    )
    return finish_run(summary, args.json)


def apart_channels(apart: frozenset[str]) -> dict[str, str]:
    """The channels a run with the components ``apart`` writes (topic: schema): one robot's, and each component's
    frontier and, for one taking turns, the loop's turns."""
    from arcus.recordings.live import RUN_CHANNELS
    from arcus.runtime.loop.apart import frontier_key
    from arcus.runtime.loop.parts import TURNED, turn_key
    from arcus.runtime.messages import Frontier, Turn

    channels = dict(RUN_CHANNELS)
    for name in sorted(apart):
        channels[f"/{frontier_key(name)}"] = Frontier.SCHEMA
        if name in TURNED:
            channels[f"/{turn_key(name)}"] = Turn.SCHEMA
    return channels


def _observers(args: argparse.Namespace, apart: frozenset[str]) -> list[Any]:
    """What watches the run besides the recording: the live view (--live; with the channels of the components
    ``apart`` too), a status line on a terminal."""
    observers: list[Any] = []
    if args.live is not None:
        live = open_live_view(args.live, apart_channels(apart) if apart else None)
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
    from arcus.runtime.loop.live import run_loop

    settings = command_settings(args)
    settings = settings.model_copy(update={"timing": settings.timing.model_copy(update={"mode": args.timing})})
    without = apart_names(args.without, "--without")
    configure_logging()
    env = command_map(args.map)
    keys = command_keys(args, settings, required=False)
    bind_log_context(run=keys.run_id, robot=keys.robot)
    if args.live is not None:
        from arcus.runtime.bus.endpoints import check_port_free

        check_port_free([f"tcp/127.0.0.1:{args.live}"], "--live")
    network, files = _daemon_network(args, settings, keys)
    first = f"arcus daemon: run {keys.run_id}, robot {keys.robot}, listening on {list(network.listen)}"
    if files:
        components = f"{args.credentials}/<name>.credentials for arcus component <name>, one per component"
        given = [f"{path} for {command}" for path, command in files]
        first += f", credentials in {args.credentials} ({', '.join([*given, components])})"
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
                loop = run_loop(bus, env, settings, ready, clock=SystemClock(), apart=without)
                task = asyncio.create_task(loop)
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
    """The daemon's session settings, and with ``--credentials DIR`` the member files it wrote (path, command), the
    components' aside (one rule names theirs).

    Everything is checked before a file is written: the endpoints (a port beyond 65535, one already taken: exit 2).
    """
    from arcus.runtime.bus.endpoints import check_endpoint, check_port_free

    network = zenoh_settings(args, settings, client=False)
    if args.credentials:  # the hub's checks (TLS needs credentials, loopback otherwise) come once they are made
        for endpoint in network.listen:
            check_endpoint(endpoint, "--listen")
    else:
        network.check()
    check_port_free(network.listen, "--listen")
    if not args.credentials:
        return network, []
    from arcus.runtime.bus.security import COMMAND_OF, COMPONENTS, RunCredentials
    from arcus.runtime.bus.zenoh_bus import hub_settings, is_tls

    # The daemon is the hub: every password stays in this process, and the run's authority (its CA's key dropped
    # once the certificates are issued) names the hosts the hub listens on, which members check.
    hosts = [check_endpoint(e, "--listen")[1] for e in network.listen if is_tls(e)]
    lifetime_s = settings.zenoh.certificate_lifetime_h * 3600.0
    credentials = RunCredentials.new(keys).with_authority(lifetime_s=lifetime_s, hub_hosts=hosts)
    network = hub_settings(credentials, network.listen)
    network.check()
    written = credentials.only(*COMMAND_OF).write_members(args.credentials)
    members = [(str(path), COMMAND_OF[i]) for i, path in written.items() if i not in COMPONENTS]  # one rule for those
    return network, members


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
    from arcus.runtime.logs import configure_logging

    settings = command_settings(args)
    configure_logging(relay=bool(args.settings_json))  # started by a run, which relays its events (arcus.runtime.logs)
    env, keys = joined_run(args, settings)
    network = zenoh_settings(args, settings, client=True, identity="robot")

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
