"""``arcus serve-cp1``: serve CP1's test-adapter API to a CP1 test harness (``docs/cp1-adapter.md``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any
from urllib.parse import urlsplit

from arcus.runtime.cli.argtypes import finite_float
from arcus.runtime.errors import InputError

__all__ = ["register"]


_HELP = "serve CP1's test-adapter REST API to a CP1 test harness, run its test and record it"
_DESCRIPTION = (
    "Serve CP1's test-adapter API (cp1-ta.yaml) on --port, post /ready to the harness at --th "
    "(cp1-th.yaml), run the test it configures (learning at levels c and d), report statuses, then /done. "
    "Exit 0 once /done was delivered, 1 on a fault (after /error), 2 on bad input or a harness that never "
    "answered /ready."
)
_RTF_HELP = "sim seconds per wall second while serving (default 1: real time; 0: as fast as it can)"


def register(sub: Any) -> None:
    """Add ``serve-cp1`` to the ``arcus`` parser."""
    p = sub.add_parser("serve-cp1", help=_HELP, description=_DESCRIPTION)
    p.add_argument("--th", default="http://127.0.0.1:8081", help="the harness's URL (default http://127.0.0.1:8081)")
    p.add_argument("--port", type=int, default=5000, help="port to serve the test adapter on (default 5000; 0: free)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this machine only)")
    p.add_argument("--rtf", type=finite_float, default=1.0, help=_RTF_HELP)
    p.add_argument(
        "--level",
        choices=["a", "b", "c", "d"],
        help="run at this level whatever the harness's /ready says (default: the harness's)",
    )
    p.add_argument(
        "--ready-timeout",
        type=finite_float,
        default=120.0,
        metavar="S",
        help="wall seconds to keep posting /ready before giving up with exit 2 (default 120)",
    )
    p.add_argument(
        "--max-connections",
        type=int,
        default=64,
        metavar="N",
        help="connections open at once (default 64); one more evicts the one waiting longest without a request",
    )
    p.add_argument(
        "--idle-timeout",
        type=finite_float,
        default=10.0,
        metavar="S",
        help="wall seconds a connection may wait without sending a whole request head (default 10)",
    )
    p.add_argument(
        "--max-body",
        type=int,
        default=64 * 1024,
        metavar="BYTES",
        help="largest request body taken (default 65536; CP1's largest is under 100 bytes)",
    )
    p.add_argument("--config", help="arcus.toml settings file")
    p.add_argument("--map", help="map file (default: CP1's map)")
    p.add_argument("--out", help="folder for the recording (default: runs/)")
    p.add_argument("--seed", type=int, default=0, help="seed recorded with the run (and the learner's)")
    p.set_defaults(handler=_serve)


def _check_url(url: str) -> None:
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise InputError("arguments", "--th", f"{url!r} is not an http:// URL of the harness")


def _serve(args: argparse.Namespace) -> int:
    from arcus.runtime.cli.options import command_map, run_main_task
    from arcus.runtime.settings import load_settings

    _check_url(args.th)
    if not 0 <= args.port <= 65535:
        raise InputError("arguments", "--port", f"{args.port} is not a port number")
    if not args.rtf >= 0:
        raise InputError("arguments", "--rtf", "must be 0 (no cap) or more")
    if not args.ready_timeout > 0:
        raise InputError("arguments", "--ready-timeout", "must be more than 0 seconds")
    if args.max_connections < 1:
        raise InputError("arguments", "--max-connections", "must be 1 or more")
    if not args.idle_timeout > 0:
        raise InputError("arguments", "--idle-timeout", "must be more than 0 seconds")
    if args.max_body < 1:
        raise InputError("arguments", "--max-body", "must be 1 byte or more")
    settings = load_settings(args.config)
    settings = settings.model_copy(
        update={
            "sim": settings.sim.model_copy(update={"real_time_factor": args.rtf}),
            "timing": settings.timing.model_copy(update={"mode": "lockstep"}),
        }
    )
    env = command_map(args.map)

    from arcus.runtime.cp1ta.client import HarnessUnreachable
    from arcus.runtime.cp1ta.guard import Limits
    from arcus.runtime.cp1ta.serve import ServeOptions, serve_cp1
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    options = ServeOptions(
        th_url=args.th,
        port=args.port,
        host=args.host,
        level=args.level,
        ready_timeout_s=args.ready_timeout,
        seed=args.seed,
        out_dir=args.out,
        limits=Limits(
            max_connections=args.max_connections, idle_timeout_s=args.idle_timeout, max_body_bytes=args.max_body
        ),
    )
    try:
        result = run_main_task(serve_cp1(options, settings, env))
    except HarnessUnreachable as exc:
        print(f"arcus: {exc}", file=sys.stderr)
        return 2
    if result is None:
        print("arcus: serve-cp1 interrupted", file=sys.stderr)
        return 130
    print(result.line, file=sys.stdout if result.code == 0 else sys.stderr)
    return int(result.code)
