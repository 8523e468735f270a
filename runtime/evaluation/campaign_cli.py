"""``arcus harness run``'s arguments, registered without importing the campaign (its result models, asyncio, Dask):
the handler imports :mod:`arcus.runtime.evaluation.campaign` when it runs (``benchmarks/startup.py``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from arcus.runtime.cli.argtypes import finite_float, tcp_port
from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.campaign_bound import RUN_TIMEOUT_S

__all__ = ["register"]


def register(kinds: Any) -> None:
    """Add ``arcus harness run``."""
    p = kinds.add_parser(
        "run",
        help="run every test of a spec directory at each level, recorded, on a Dask cluster (resumable)",
        description="Run every (test, level) pair of SPECS headless in lockstep; rows go to OUT/results.jsonl, "
        "recordings to OUT/recordings/. Pairs already in OUT are skipped.",
    )
    p.add_argument("specs", metavar="SPECS", help="a directory of RoboTest-form specs (or one spec file)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="the results directory (created if missing)")
    p.add_argument(
        "--levels", default="a,b,c,d,o", help="comma-separated levels from a, b, c, d, o (default: all five)"
    )
    p.add_argument("--jobs", type=int, default=2, help="worker processes of the local cluster (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--seed", type=int, default=0, help="the learning seed of levels c and d (default 0)")
    p.add_argument("--config", help="arcus.toml settings file for every run")
    p.add_argument("--retry-errors", action="store_true", help="run again the pairs that ended as errors")
    p.add_argument(
        "--robot",
        choices=("in-process", "process"),
        default="in-process",
        help="where each run's robot runs: in the worker's process on the run's hub session (default: one core per "
        "run), or in a robot process of its own, as arcus run does; the rows are the same",
    )
    p.add_argument(
        "--run-timeout",
        type=finite_float,
        default=RUN_TIMEOUT_S,
        metavar="SECONDS",
        help=f"the wall seconds one run may take (default {RUN_TIMEOUT_S:g}): past them its worker writes every "
        "thread's stack under OUT/hung/ and ends, and the run is given to a fresh worker once; twice over, it is an "
        "error row",
    )
    p.add_argument("--json", action="store_true", help="print the campaign's counts as JSON at the end")
    p.add_argument(
        "--dashboard",
        nargs="?",
        const=8787,
        type=tcp_port,
        metavar="PORT",
        help="serve the local cluster's Dask dashboard on http://127.0.0.1:PORT (default 8787) and print its link "
        "(needs arcus[dashboard]); with --scheduler, print the scheduler's",
    )
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from arcus.runtime.cli.commands import command_settings
    from arcus.runtime.evaluation.campaign import run_campaign
    from arcus.runtime.evaluation.campaign_plan import parse_levels
    from arcus.runtime.evaluation.campaign_progress import CampaignProgress

    levels = parse_levels(args.levels)
    if args.jobs < 1:
        raise InputError("arguments", "--jobs", "must be 1 or more")
    if args.run_timeout <= 0:
        raise InputError("arguments", "--run-timeout", f"must be more than 0 seconds, got {args.run_timeout:g}")
    settings = command_settings(args)
    with CampaignProgress() as progress:
        counts = run_campaign(
            Path(args.specs),
            Path(args.out),
            levels,
            jobs=args.jobs,
            scheduler=args.scheduler,
            seed=args.seed,
            settings_json=settings.model_dump_json(),
            retry_errors=args.retry_errors,
            progress=progress,
            dashboard=args.dashboard,
            on_dashboard=lambda link: print(f"dashboard  {link or 'none (the scheduler serves none)'}", flush=True),
            robot=args.robot,
            bound_s=args.run_timeout,
        )
    if args.json:
        print(json.dumps(counts.to_json(), indent=2))
    else:
        outcomes = ", ".join(f"{n} {k}" for k, n in sorted(counts.outcomes.items())) or "nothing left to run"
        print(f"campaign   {counts.done} of {counts.total} runs ({outcomes})")
        print(f"results    {Path(args.out) / 'results.jsonl'}")
    return 0
