"""``arcus component NAME[,NAME...]``: loop components in a process of their own (docs/architecture.md).

It joins a daemon started without it (``arcus daemon --without planner``) or a run that starts it itself
(``arcus run --apart planner``); on a secured run it logs in with its own credentials file
(``planner.credentials``), whose identity is granted exactly the component's keys.
"""

from __future__ import annotations

import argparse
from typing import Any

from arcus.runtime.cli.options import (
    command_settings,
    joined_run,
    network_args,
    orphaned,
    run_main_task,
    zenoh_settings,
)

__all__ = ["APART_CHOICES", "GROUPS", "apart_names", "register"]

#: The components that can run apart (``arcus.runtime.loop.dataflow.APART``, named here without importing the loop):
#: the probes, the gauges, the model manager, the analysis (its analyzers), the planner and the executor.
PROBES = ("battery_probe", "location_probe", "ig_probe", "scan_probe")
GAUGES = ("battery_gauge", "location_gauge", "ig_gauge", "obstacle_gauge")
APART_CHOICES = (*PROBES, *GAUGES, "model_manager", "analysis", "planner", "executor")
#: Names for several at once (``analyzers``: the analysis, which holds them).
GROUPS = {"probes": PROBES, "gauges": GAUGES, "analyzers": ("analysis",)}


def apart_names(text: str | None, flag: str) -> frozenset[str]:
    """The components a comma-separated ``--apart``/``--without`` names (``probes``, ``gauges``: all four).

    Raises:
        InputError: a name that is not a component that can run apart (exit 2, one line).
    """
    from arcus.runtime.errors import InputError

    if not text:
        return frozenset()
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in APART_CHOICES and n not in GROUPS]
    if unknown or not names:
        choices = ", ".join((*APART_CHOICES, *GROUPS))
        said = ", ".join(unknown) + (" is not a component" if len(unknown) == 1 else " are not components")
        said = said if unknown else "names no component"
        raise InputError("arguments", flag, f"{said}; only {choices} can run apart")
    return frozenset(m for n in names for m in GROUPS.get(n, (n,)))


def register(sub: Any) -> None:
    """Add ``arcus component``."""
    p = sub.add_parser(
        "component",
        help="one of the loop's components (a probe, a gauge, the model manager, the analysis, the "
        "planner, the executor) in a process of its own",
    )
    p.add_argument(
        "names",
        nargs="?",
        metavar="NAME[,NAME...]",
        help=f"the component to run ({', '.join(APART_CHOICES)}), or several in this one process (probes, "
        "gauges: all four)",
    )
    p.add_argument("--components", metavar="NAMES", help="the same as NAME[,NAME...] (one or the other)")
    network_args(p, run_help="the run id of the daemon to join (required)")
    p.add_argument(
        "--credentials",
        metavar="FILE|DIR",
        help="join a secured run: the component's NAME.credentials, or the daemon's folder (each of several "
        "components logs in with its own file from it; default $ARCUS_CREDENTIALS)",
    )
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--settings-json", help=argparse.SUPPRESS)
    p.add_argument("--map-json", help=argparse.SUPPRESS)
    p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    p.set_defaults(handler=_component)


def _named(args: argparse.Namespace) -> frozenset[str]:
    """The components to run, from NAME or --components.

    Raises:
        InputError: neither or both given, or a name that cannot run apart (exit 2, one line).
    """
    from arcus.runtime.errors import InputError

    if bool(args.names) == bool(args.components):
        raise InputError("arguments", "NAME", "name the components once: NAME[,NAME...] or --components NAMES")
    return apart_names(args.names, "NAME") if args.names else apart_names(args.components, "--components")


def _networks(args: argparse.Namespace, settings: Any, names: list[str]) -> list[Any]:
    """One session's settings per component: each its own identity on a secured run; one open session otherwise.

    Raises:
        InputError: several components and a credentials file (one identity) rather than the daemon's folder.
    """
    from pathlib import Path

    from arcus.runtime.cli.options import credentials_path
    from arcus.runtime.errors import InputError

    given = credentials_path(args)
    if given is None:
        return [zenoh_settings(args, settings, client=True)]
    if Path(given).is_dir():
        folder = Path(given)
        return [
            zenoh_settings(args, settings, client=True, identity=n, credentials=str(folder / f"{n}.credentials"))
            for n in names
        ]
    if len(names) > 1:
        raise InputError("arguments", "--credentials", "several components: give the daemon's credentials folder")
    return [zenoh_settings(args, settings, client=True, identity=names[0])]


def _component(args: argparse.Namespace) -> int:
    import asyncio
    import contextlib

    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.clock import SystemClock
    from arcus.runtime.logs import configure_logging
    from arcus.runtime.loop.member import run_component

    names = sorted(_named(args))
    settings = command_settings(args)
    configure_logging(relay=bool(args.settings_json))  # started by a run, which relays its events
    env, keys = joined_run(args, settings)
    networks = _networks(args, settings, names)

    async def main() -> None:
        async with contextlib.AsyncExitStack() as stack:
            buses = [await stack.enter_async_context(ZenohBus(keys, n)) for n in networks]
            ready = {name: asyncio.Event() for name in names}
            components = {
                asyncio.create_task(
                    run_component(buses[i % len(buses)], name, env, settings, ready[name], clock=SystemClock())
                )
                for i, name in enumerate(names)
            }
            up = asyncio.create_task(asyncio.wait([asyncio.create_task(e.wait()) for e in ready.values()]))
            waits = set(components)
            if args.parent_pid:
                waits.add(asyncio.create_task(orphaned(args.parent_pid)))
            await asyncio.wait({*components, up}, return_when=asyncio.FIRST_COMPLETED)
            if all(e.is_set() for e in ready.values()):
                print(f"arcus component {','.join(names)}: run {keys.run_id}, robot {keys.robot}", flush=True)
            await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            for task in (*waits, up):
                task.cancel()
            for task in components:
                with contextlib.suppress(asyncio.CancelledError):
                    await task  # a component's failure is raised here, after the others stop

    run_main_task(main())
    return 0
