"""``arcus plan``: plan a mission over a Pareto front, print the plan, or emit it as a PRISM model.

Heavy imports (numpy, stormpy) happen inside the handler so ``arcus --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_STORM_QUANTUM", "register"]

#: Battery discretisation (mWh) used for the PRISM model and Storm when ``--quantum`` is not given.
DEFAULT_STORM_QUANTUM = 100.0


def register(sub: Any) -> None:
    """Add the ``plan`` subcommand."""
    p = sub.add_parser(
        "plan",
        help="plan a mission over the Pareto front (native, Storm or reactive)",
        description="Find the time-optimal, battery-safe plan for visiting targets in order.",
    )
    p.add_argument("--map", help="map file (CP1 form); default: CP1's map")
    p.add_argument("--configs", required=True, help='front file: {"configurations": [...]}')
    p.add_argument("--start", required=True, help="start waypoint")
    p.add_argument("--targets", required=True, help="targets in order, comma-separated")
    p.add_argument("--charge", required=True, type=float, help="start charge, mWh")
    p.add_argument("--heading", type=float, default=0.0, help="start heading, rad (default 0)")
    p.add_argument(
        "--start-config",
        dest="config",
        type=int,
        default=None,
        help="start configuration's front id (default 0); --config means a settings file in every other command",
    )
    p.add_argument("--reconfs", type=int, default=1, help="at most this many reconfigurations (default 1)")
    p.add_argument("--floor", type=float, default=3255.0, help="charge floor, mWh (default 3255)")
    p.add_argument("--capacity", type=float, default=32560.0, help="battery capacity, mWh (default 32560)")
    p.add_argument("--charge-rate", type=float, default=69.9555, help="charging rate, mWh/s (default 69.9555)")
    p.add_argument("--omega", type=float, default=0.3, help="turning rate, rad/s (default 0.3)")
    p.add_argument("--reconf-time", type=float, default=5.0, help="seconds per reconfiguration (default 5)")
    p.add_argument("--blocked", default="", help="blocked edges, e.g. l2-l3,l5-l6")
    p.add_argument(
        "--quantum",
        type=float,
        default=None,
        help=f"battery grid, mWh (native default: none; Storm, --emit-prism: {DEFAULT_STORM_QUANTUM:g})",
    )
    p.add_argument(
        "--backend",
        choices=("native", "storm", "reactive"),
        default="native",
        help="native: Arcus's exact planner (default); storm: the PRISM model solved by Storm (arcus[storm]); "
        "reactive: go to the nearest station and charge",
    )
    p.add_argument("--time-limit", type=float, default=None, help="planning-time bound, s (native)")
    p.add_argument("--max-expansions", type=int, default=None, help="expansion bound (native; deterministic)")
    p.add_argument("--emit-prism", metavar="FILE", help="also write the problem as a PRISM MDP to FILE")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.set_defaults(handler=run)


def _edges(text: str) -> tuple[tuple[str, str], ...]:
    from arcus.runtime.errors import InputError

    out = []
    for part in filter(None, (x.strip() for x in text.split(","))):
        ends = part.split("-")
        if len(ends) != 2 or not all(ends):
            raise InputError("--blocked", part, "expected an edge as A-B")
        out.append((ends[0], ends[1]))
    return tuple(out)


def run(args: argparse.Namespace) -> int:
    """Handle ``arcus plan``; return the exit code (0 also when the mission is infeasible)."""
    from arcus.runtime.clock import SystemClock
    from arcus.runtime.domain.cp1 import default_map
    from arcus.runtime.domain.envmap import load_map
    from arcus.runtime.errors import InputError
    from arcus.runtime.planning.native import plan_native
    from arcus.runtime.planning.plan import plan_to_json
    from arcus.runtime.planning.problem import OperationsView, PowerView, build_problem, load_front
    from arcus.runtime.planning.reactive import plan_reactive

    env = load_map(args.map) if args.map else default_map()
    front = load_front(args.configs)
    targets = [t.strip() for t in args.targets.split(",") if t.strip()]
    if not targets:
        raise InputError("--targets", "", "no targets given")
    for name in ("charge", "heading", "floor", "capacity", "charge_rate", "omega", "reconf_time"):
        if not math.isfinite(getattr(args, name)):
            raise InputError(f"--{name.replace('_', '-')}", "", "expected a finite number")
    quantum = args.quantum
    if quantum is None:
        quantum = DEFAULT_STORM_QUANTUM if (args.backend == "storm" or args.emit_prism) else 0.0
    if args.backend == "storm" and quantum <= 0:
        raise InputError("--quantum", "", "the Storm backend needs a battery quantum > 0 mWh")
    problem = build_problem(
        env,
        front,
        args.start,
        targets,
        args.charge,
        heading=args.heading,
        config=args.config,
        reconfs=args.reconfs,
        blocked=_edges(args.blocked),
        operations=OperationsView(args.omega, args.reconf_time, args.charge_rate),
        power=PowerView(args.capacity, args.floor, quantum),
    )
    if args.emit_prism:
        from arcus.runtime.planning.prism import emit_prism

        try:
            Path(args.emit_prism).write_text(emit_prism(problem).text)
        except OSError as exc:
            raise InputError(args.emit_prism, "", f"cannot write: {exc.strerror}") from exc
        print(f"wrote {args.emit_prism} (battery quantum {quantum:g} mWh)", file=sys.stderr)
    clock = SystemClock()  # planning time, for the person reading the plan
    if args.backend == "storm":
        import importlib.util

        if importlib.util.find_spec("stormpy") is None:
            raise InputError("--backend", "storm", "needs stormpy, which is optional: pip install 'arcus[storm]'")
        from arcus.runtime.planning.storm_backend import plan_storm

        plan = plan_storm(problem, clock=clock)
    elif args.backend == "reactive":
        plan = plan_reactive(problem, clock)
    else:
        plan = plan_native(problem, max_expansions=args.max_expansions, time_limit_s=args.time_limit, clock=clock)
    data = plan_to_json(problem, plan)
    if args.json:
        print(json.dumps(data, indent=2, allow_nan=False, default=str))
    else:
        print(_text(data, problem.quantum))
    return 0


def _text(data: dict[str, Any], quantum: float) -> str:
    flags = [data["backend"]]
    if data["optimal"]:
        flags.append("optimal" + (f" on a {quantum:g} mWh battery grid" if quantum > 0 else ""))
    if data["bounded"]:
        flags.append(f"planning bound hit: {data['fallback'].replace('_', ' ')}")
    ms = data["planning_time_s"] * 1000
    if data["status"] != "ok":
        return f"plan: infeasible ({', '.join(flags)}; planning {ms:.1f} ms)\n  reason: {data['reason']}"
    lines = [
        f"plan: ok ({', '.join(flags)})  time {data['time_s']:.2f} s  energy {data['energy_mwh']:.1f} mWh  "
        f"final charge {data['final_charge_mwh']:.1f} mWh  planning {ms:.1f} ms"
    ]
    for k, leg in enumerate(data["legs"], start=1):
        configs = ", ".join(str(c) for c in leg["configs"])
        lines.append(
            f"  leg {k} -> {leg['target']}: path {' '.join(leg['path'])}; config {configs}; "
            f"{leg['time_s']:.2f} s, {leg['energy_mwh']:.1f} mWh"
        )
        lines.extend(
            f"      charge at {c['at']}: {c['from_mwh']:.1f} -> {c['to_mwh']:.1f} mWh ({c['duration_s']:.1f} s)"
            for c in leg["charges"]
        )
    lines.append("instructions:")
    lines.append(data["graph"])
    return "\n".join(lines)
