"""``arcus component NAME``: one of the loop's components in a process of its own (docs/architecture.md).

It joins a daemon started without it (``arcus daemon --without planner``) or a run that starts it itself
(``arcus run --apart planner``); on a secured run it logs in with its own credentials file
(``planner.credentials``), whose identity is granted exactly the component's keys.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

from arcus.runtime.cli.options import (
    command_keys,
    command_map,
    command_settings,
    network_args,
    run_main_task,
    zenoh_settings,
)

__all__ = ["APART_CHOICES", "apart_names", "register"]

#: The components that can run apart (``arcus.runtime.loop.dataflow.APART``, named here without importing the loop):
#: the planner, the analysis (its analyzers) and the model manager.
APART_CHOICES = ("planner", "analysis", "model_manager")


def apart_names(text: str | None, flag: str) -> frozenset[str]:
    """The components a comma-separated ``--apart``/``--without`` names.

    Raises:
        InputError: a name that is not a component that can run apart (exit 2, one line).
    """
    from arcus.runtime.errors import InputError

    if not text:
        return frozenset()
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in APART_CHOICES]
    if unknown or not names:
        raise InputError("arguments", flag, f"{unknown or text!r}: only {', '.join(APART_CHOICES)} can run apart")
    return frozenset(names)


def register(sub: Any) -> None:
    """Add ``arcus component``."""
    p = sub.add_parser(
        "component", help="one of the loop's components (planner, analysis, model_manager) in a process of its own"
    )
    p.add_argument("name", choices=APART_CHOICES, help="the component to run")
    network_args(p, run_help="the run id of the daemon to join (required)")
    p.add_argument(
        "--credentials",
        metavar="FILE",
        help="join a secured run with the component's credentials (NAME.credentials; default $ARCUS_CREDENTIALS)",
    )
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--settings-json", help=argparse.SUPPRESS)
    p.add_argument("--map-json", help=argparse.SUPPRESS)
    p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    p.set_defaults(handler=_component)


def _component(args: argparse.Namespace) -> int:
    import asyncio
    import contextlib

    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.clock import SystemClock
    from arcus.runtime.logs import bind_log_context, configure_logging
    from arcus.runtime.loop.apart import run_component

    settings = command_settings(args)
    configure_logging(relay=bool(args.settings_json))  # started by a run, which relays its events
    if args.map_json:
        from arcus.runtime.domain.envmap import parse_map

        env = parse_map(json.loads(args.map_json), "--map-json")
    else:
        env = command_map(args.map)
    keys = command_keys(args, settings, required=True)
    bind_log_context(run=keys.run_id, robot=keys.robot)
    network = zenoh_settings(args, settings, client=True, identity=args.name)

    async def orphaned(parent: int) -> None:
        """Return once the process that started us is gone (then getppid() changes)."""
        while os.getppid() == parent:  # noqa: ASYNC110 - the OS offers no event for a parent's death
            await asyncio.sleep(0.5)

    async def main() -> None:
        async with ZenohBus(keys, network) as bus:
            ready = asyncio.Event()
            run = run_component(bus, args.name, env, settings, ready, clock=SystemClock())
            component = asyncio.create_task(run)
            waits = {component}
            if args.parent_pid:
                waits.add(asyncio.create_task(orphaned(args.parent_pid)))
            up = asyncio.create_task(ready.wait())
            await asyncio.wait({component, up}, return_when=asyncio.FIRST_COMPLETED)
            if ready.is_set():
                print(f"arcus component {args.name}: run {keys.run_id}, robot {keys.robot}", flush=True)
            await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            for task in (*waits, up):
                task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await component

    run_main_task(main())
    return 0
