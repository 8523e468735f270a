"""Starting a component apart for a run (``arcus run --apart``): ``python -m arcus component NAME``, up once its
liveliness token is seen."""

from __future__ import annotations

import asyncio
import json
import os
import sys
from pathlib import Path
from typing import IO

from arcus.runtime.bus.zenoh_bus import ZenohBus
from arcus.runtime.cli.drive import ROBOT_START_TIMEOUT_S
from arcus.runtime.cli.startup import ChildExited, failure_of, wait_up
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.settings import ArcusSettings

__all__ = ["child_args", "component_args", "start_component"]


def child_args(
    settings: ArcusSettings, run_id: str, endpoint: str, env: EnvMap, credentials: Path | None = None
) -> list[str]:
    """The arguments a process the run starts is given to join it, in this run's world: the run, the robot, the
    hub's endpoint, the settings, this process's pid (it exits when we do), the map and the path of its own
    credentials file (never a password: arguments can be seen by other users)."""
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


def component_args(
    name: str, settings: ArcusSettings, run_id: str, endpoint: str, *, env: EnvMap, credentials: Path
) -> list[str]:
    """The arguments of ``arcus component NAME`` for this run."""
    return ["component", name, *child_args(settings, run_id, endpoint, env, credentials)]


async def start_component(hub: ZenohBus, name: str, args: list[str], log: IO[bytes]) -> asyncio.subprocess.Process:
    """Start ``arcus component NAME`` (its output into ``log``); return once it holds its liveliness token.

    Raises:
        ArcusError: it exited first (with what it said) or did not come up in time.
    """
    process = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "arcus", *args, stdout=log, stderr=asyncio.subprocess.STDOUT
    )
    try:
        async with hub.watch_alive(hub.keys.alive(name)) as changes:
            await wait_up(changes, process, f"the {name} process", ROBOT_START_TIMEOUT_S)
    except ChildExited as exc:
        log.flush()
        raise failure_of(exc, Path(log.name) if isinstance(log.name, str) else None) from None
    except BaseException:
        if process.returncode is None:
            process.kill()
            await process.wait()
        raise
    return process
