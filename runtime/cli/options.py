"""What the spine's commands share: their network arguments, settings, map, run keys, and the main task.

``arcus run``, ``daemon``, ``sim`` and ``replay`` (``commands.py``, ``recording_commands.py``) and ``arcus serve-cp1``
read their settings and map the same way, join a run's bus from the same arguments (``--listen``, ``--connect``,
``--credentials``, ``--insecure``) and run their work as one main task that SIGINT and SIGTERM cancel, so cleanup runs.
Heavy modules (pydantic, zenoh, asyncio) are imported inside the functions, so registering a command costs nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path
from typing import Any

from arcus.runtime.errors import InputError

__all__ = [
    "INSECURE_HELP",
    "LIVE_HELP",
    "checked_spec",
    "command_keys",
    "command_map",
    "command_settings",
    "credentials_path",
    "finish_run",
    "joined_run",
    "network_args",
    "open_live_view",
    "orphaned",
    "run_main_task",
    "zenoh_settings",
]

LIVE_HELP = (
    "also serve the run to Foxglove on ws://127.0.0.1:PORT (default 8765; needs arcus[live]); "
    "arcus run --live paces the sim at real time unless --rtf is given"
)

INSECURE_HELP = (
    "allow an open session beyond loopback (with zenoh.allow_remote and no credentials): anyone who reaches it can "
    "drive the robot"
)


def network_args(p: argparse.ArgumentParser, *, run_help: str = "") -> None:
    """Add the arguments that say which run's bus to join, and how (``--run``, ``--listen``, ``--connect``)."""
    p.add_argument("--config", help="arcus.toml settings file")
    p.add_argument("--run", help=run_help or "run id (daemon: default a new one; others: required to join it)")
    p.add_argument("--robot", help="robot id (default from settings: bot)")
    p.add_argument(
        "--listen", action="append", help="Zenoh endpoint to listen on (repeatable; tls/HOST:PORT: mutual TLS)"
    )
    p.add_argument(
        "--connect", action="append", help="Zenoh endpoint to connect to (repeatable; tls/HOST:PORT: mutual TLS)"
    )
    p.add_argument("--insecure", action="store_true", help=INSECURE_HELP)


def credentials_path(args: argparse.Namespace) -> str | None:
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


def zenoh_settings(
    args: argparse.Namespace, settings: Any, *, client: bool, identity: str = "", credentials: str | None = None
) -> Any:
    """The session's settings; with ``identity`` and a credentials file (``credentials``, else ``--credentials``
    or ``$ARCUS_CREDENTIALS``), a member of a secured run."""
    from arcus.runtime.bus.security import RunCredentials
    from arcus.runtime.bus.zenoh_bus import ZenohSettings, member_settings

    listen = args.listen if args.listen is not None else ([] if client else settings.zenoh.listen)
    connect = (
        args.connect if args.connect is not None else (settings.zenoh.listen if client else settings.zenoh.connect)
    )
    path = (credentials or credentials_path(args)) if identity else None
    if path is None:
        insecure = bool(getattr(args, "insecure", False)) or settings.zenoh.insecure
        return ZenohSettings(
            listen=listen, connect=connect, allow_remote=settings.zenoh.allow_remote, insecure=insecure
        )
    held = RunCredentials.read(path)
    own = [i for i in held.passwords if i.partition("@")[0] == identity]
    if identity not in held.passwords and len(own) == 1:  # one robot's of a fleet: robot@bot2
        identity = own[0]
    return member_settings(held, identity, connect)


def command_keys(args: argparse.Namespace, settings: Any, *, required: bool) -> Any:
    """The run's keys: ``--run`` (``required``: to join a run; else a new run id) and ``--robot``."""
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


def joined_run(args: argparse.Namespace, settings: Any) -> tuple[Any, Any]:
    """A process that joins a run (``arcus sim``, ``arcus component``): its map (``--map-json``, handed down by the
    run that started it, else ``--map``) and the run's keys (``--run`` required), bound to its log lines."""
    import json

    from arcus.runtime.logs import bind_log_context

    if args.map_json:
        from arcus.runtime.domain.envmap import parse_map

        env = parse_map(json.loads(args.map_json), "--map-json")
    else:
        env = command_map(args.map)
    keys = command_keys(args, settings, required=True)
    bind_log_context(run=keys.run_id, robot=keys.robot)
    return env, keys


async def orphaned(parent: int) -> None:
    """Return once the process that started us is gone (then getppid() changes)."""
    import asyncio

    while os.getppid() == parent:  # noqa: ASYNC110 - the OS offers no event for a parent's death
        await asyncio.sleep(0.5)


def open_live_view(port: int, advertise: dict[str, str] | None = None) -> Any:
    """The live view on ``port`` (``--live``), opened now: a port in use is refused (exit 2, one line) before anything
    starts, and the recorder finds it open. ``advertise``: the channels it advertises at once (default: one robot's)."""
    from arcus.recordings.live import FoxgloveLiveView
    from arcus.runtime.bus.endpoints import check_port_free
    from arcus.runtime.errors import RecordingError

    check_port_free([f"tcp/127.0.0.1:{port}"], "--live")
    live = FoxgloveLiveView(port, advertise=advertise)
    try:
        live.open()
    except RecordingError as exc:
        raise InputError("--live", "", str(exc)) from None
    return live


def checked_spec(spec: Any, source: str, env: Any, level: str | None) -> Any:
    """``spec`` at ``level`` (if given), checked against the map and its perturbation list parsed: what ``arcus run``
    refuses with one line before anything starts (one spec or each of a fleet's)."""
    import dataclasses

    from arcus.runtime.harness.driver import schedule_of

    if level:
        spec = dataclasses.replace(spec, level=level)
    spec.check_against(env, source)
    schedule_of(spec, source)  # a malformed perturbation list, before starting anything
    return spec


def finish_run(summary: Any, as_json: bool) -> int:
    """Print a run's summary (``--json``: as JSON) and return its exit code: 130 interrupted (``summary`` None), 1
    when the recording could not be written whole (the disk filled up during the run: the mission went on), else 0."""
    import json
    import sys

    if summary is None:
        print("arcus: run interrupted; the recording was finished", file=sys.stderr)
        return 130
    print(json.dumps(summary.to_json(), indent=2) if as_json else summary.render())
    if summary.recording_error:
        print(f"arcus: {summary.recording_error}; the recording is readable up to there", file=sys.stderr)
        return 1
    return 0
