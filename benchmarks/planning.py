"""Planning time: native vs Storm on the paper's controlled experiment, and the CP1 1000 x 6 check.

The paper's grid: configurations {10, 20, 50, 100, 200, 500, 1000} x reconfigurations {1, 2, 3, 4, 6} on its
5-location map, plan l1 -> l5. Configurations are synthetic and seeded (``synthetic_front``): speeds spread over
[0.3, 1.0] m/s, energy per metre rising with speed, so every one is on the Pareto front. Both planners solve the
same problem on the same battery grid (``--quantum`` mWh); Storm runs in a subprocess killed after ``--storm-cap``
seconds. Storm's time is model building plus checking (parsing the program included), native's is the whole call.

Then the CP1 check: 1,000 configurations x 6 reconfigurations, a seeded 10-target mission on CP1's map, native
only, on the continuous charge.

Writes ``benchmarks/out/planning.csv`` and ``benchmarks/out/planning.png`` and prints the table::

    .venv/bin/python benchmarks/planning.py [--storm-cap 60] [--quantum 1] [--configs 10,20] [--reconfs 1,2]
"""

from __future__ import annotations

import argparse
import csv
import json
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from arcus.runtime.clock import SystemClock
from arcus.runtime.domain.cp1 import default_map
from arcus.runtime.domain.envmap import load_map
from arcus.runtime.planning.native import plan_native
from arcus.runtime.planning.problem import FrontConfig, OperationsView, PlanningProblem, PowerView, build_problem

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
PAPER_MAP = ROOT / "tests" / "unit" / "planning" / "data" / "paper_map.json"
CONFIGS = (10, 20, 50, 100, 200, 500, 1000)
RECONFS = (1, 2, 3, 4, 6)
#: Start charge of the paper experiment: 400 mWh above the floor, too little to run l1 -> l5 at top speed.
PAPER_CHARGE = 3255.0 + 400.0
#: The CP1 check's start charges (mWh) and front seeds.
CP1_CHARGES = (32560.0, 20000.0, 12000.0, 8000.0, 4000.0)
CP1_SEEDS = (2019, 1, 2)


def synthetic_front(n: int, seed: int = 2019) -> list[FrontConfig]:
    """``n`` seeded configurations, all Pareto-optimal in (energy per metre, time per metre)."""
    rng = random.Random(seed)
    speeds = sorted(rng.uniform(0.3, 1.0) for _ in range(n))
    per_metre = sorted(rng.uniform(30.0, 80.0) for _ in range(n))  # J per metre, rising with speed
    return [FrontConfig(i, e * v, v, i) for i, (v, e) in enumerate(zip(speeds, per_metre, strict=True))]


def paper_problem(n: int, k: int, quantum: float) -> PlanningProblem:
    """The paper's experiment: l1 -> l5 on its map, ``n`` configurations, at most ``k`` reconfigurations."""
    return build_problem(
        load_map(PAPER_MAP),
        synthetic_front(n),
        "l1",
        ["l5"],
        PAPER_CHARGE,
        reconfs=k,
        operations=OperationsView(0.3, 5.0, 69.9555),
        power=PowerView(32560.0, 3255.0, quantum),
    )


def cp1_mission(seed: int = 3) -> list[str]:
    """A seeded 10-target mission on CP1's map (no target repeats the one before it)."""
    rng = random.Random(seed)
    nodes = sorted(default_map().waypoints)
    out: list[str] = []
    here = "l1"
    while len(out) < 10:
        nxt = rng.choice(nodes)
        if nxt != here:
            out.append(nxt)
            here = nxt
    return out


def time_native(
    problem: PlanningProblem, repeat: int = 3, limit: float | None = None
) -> tuple[float, float, dict[str, float]]:
    """Return (median seconds, plan time, stats) of the native planner (stats["bounded"] when it hit ``limit``)."""
    runs = []
    plan = None
    for _ in range(repeat):
        started = time.perf_counter()
        plan = plan_native(problem, time_limit_s=limit, clock=SystemClock())
        runs.append(time.perf_counter() - started)
    assert plan is not None
    return statistics.median(runs), plan.time_s, plan.stats


def storm_worker(n: int, k: int, quantum: float) -> None:
    """Solve one grid point with Storm and print a JSON line (run in a subprocess)."""
    from arcus.runtime.planning.storm_backend import plan_storm

    problem = paper_problem(n, k, quantum)
    started = time.perf_counter()
    plan = plan_storm(problem, clock=SystemClock())
    total = time.perf_counter() - started
    print(json.dumps({"seconds": total, "value": plan.stats.get("storm_value"), "states": plan.stats.get("states"),
                      "build_s": plan.stats.get("build_s"), "check_s": plan.stats.get("check_s")}))  # fmt: skip


def time_storm(n: int, k: int, quantum: float, cap: float) -> dict[str, Any]:
    """Run :func:`storm_worker` in a subprocess; ``{"timeout": True}`` when it passes ``cap`` seconds."""
    cmd = [sys.executable, __file__, "--storm-worker", f"{n},{k},{quantum}"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=cap, check=False, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"timeout": True}
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"}
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> int:
    """Run the grid and the CP1 check; print, and write the CSV and PNG."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--storm-cap", type=float, default=60.0, help="seconds per Storm point (default 60)")
    parser.add_argument("--quantum", type=float, default=1.0, help="battery grid, mWh (default 1)")
    parser.add_argument("--configs", default=",".join(map(str, CONFIGS)))
    parser.add_argument("--reconfs", default=",".join(map(str, RECONFS)))
    parser.add_argument("--cp1-only", action="store_true", help="run only the CP1 check (nothing written)")
    parser.add_argument("--storm-worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.storm_worker:
        n, k, q = args.storm_worker.split(",")
        storm_worker(int(n), int(k), float(q))
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    print(f"Paper grid: l1 -> l5, start {PAPER_CHARGE:g} mWh, floor 3255, battery grid {args.quantum:g} mWh, "
          f"Storm cap {args.storm_cap:g} s")  # fmt: skip
    header = (
        f"{'configs':>7} {'K':>2} {'native ms':>10} {'Storm s':>9} {'speed-up':>9} {'states':>9} "
        f"{'optimum s':>10} agree"
    )
    if not args.cp1_only:
        print(header)
        print("-" * len(header))
    for k in [] if args.cp1_only else [int(x) for x in args.reconfs.split(",")]:
        timed_out = False
        for n in (int(x) for x in args.configs.split(",")):
            problem = paper_problem(n, k, args.quantum)
            native_s, native_value, _ = time_native(problem)
            storm: dict[str, Any] = (
                {"timeout": True, "skipped": True} if timed_out else time_storm(n, k, args.quantum, args.storm_cap)
            )
            row: dict[str, Any] = {"configs": n, "reconfs": k, "native_s": native_s, "native_value": native_value}
            if "seconds" in storm:
                row |= {"storm_s": storm["seconds"], "storm_value": storm["value"], "states": storm["states"]}
                row["agree"] = abs(storm["value"] - native_value) <= 1e-6 * max(1.0, native_value)
                row["speedup"] = storm["seconds"] / native_s
                storm_text = f"{storm['seconds']:9.2f}"
                speed = f"{row['speedup']:8.0f}x"
                states = f"{storm['states']:9d}"
                agree = "yes" if row["agree"] else "NO"
            else:
                timed_out = timed_out or bool(storm.get("timeout"))
                row["storm_s"] = None
                storm_text = (
                    f">{args.storm_cap:7.0f}*"
                    if storm.get("skipped")
                    else (f">{args.storm_cap:8.0f}" if storm.get("timeout") else "   error")
                )
                speed, states, agree = f"{'-':>9}", f"{'-':>9}", storm.get("error", "-")
            rows.append(row)
            print(f"{n:7d} {k:2d} {native_s * 1000:10.2f} {storm_text} {speed} {states} {native_value:10.4f} {agree}")
    if not args.cp1_only:
        print("* not run: a smaller front already passed the cap at this K")
    targets = cp1_mission()
    cp1_rows = []
    print(f"\nCP1 check: 1000 configurations x 6 reconfigurations, targets {' '.join(targets)}, from l1")
    for seed in CP1_SEEDS:
        for charge in CP1_CHARGES:
            p = build_problem(default_map(), synthetic_front(1000, seed), "l1", targets, charge, reconfs=6)
            seconds, value, stats = time_native(p, repeat=3, limit=30.0)
            verdict = "bounded at 30 s: best so far" if stats.get("bounded") else "optimal"
            verdict += ", under 1 s" if seconds < 1 else ", OVER 1 s"
            print(f"  front seed {seed:4d}, start charge {charge:7.0f} mWh: native {seconds * 1000:8.1f} ms, "
                  f"plan {value:8.2f} s, {int(stats['expansions'])} labels expanded ({verdict})")  # fmt: skip
            cp1_rows.append({"configs": 1000, "reconfs": 6, "charge": charge, "native_s": seconds,
                             "native_value": value})  # fmt: skip
    if args.cp1_only:
        return 0
    with (OUT / "planning.csv").open("w", newline="") as fh:
        fields = ["experiment", "configs", "reconfs", "charge", "native_s", "native_value", "storm_s", "storm_value"]
        writer = csv.DictWriter(fh, fieldnames=[*fields, "states", "speedup", "agree"])
        writer.writeheader()
        for row in rows:
            writer.writerow({"experiment": "paper", "charge": PAPER_CHARGE} | row)
        for row in cp1_rows:
            writer.writerow({"experiment": "cp1"} | row)
    plot(rows, args.storm_cap)
    print(f"\nwrote {OUT / 'planning.csv'} and {OUT / 'planning.png'}")
    return 0


def plot(rows: list[dict[str, Any]], cap: float) -> None:
    """Planning time against configurations, one line per K, native solid and Storm dashed (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k in sorted({r["reconfs"] for r in rows}):
        mine = [r for r in rows if r["reconfs"] == k]
        line = ax.plot([r["configs"] for r in mine], [r["native_s"] for r in mine], "-o", label=f"native K={k}")
        storm = [r for r in mine if r["storm_s"] is not None]
        ax.plot([r["configs"] for r in storm], [r["storm_s"] for r in storm], "--s", color=line[0].get_color(),
                label=f"Storm K={k}")  # fmt: skip
    ax.axhline(cap, color="grey", linewidth=0.8, linestyle=":")
    ax.set(xscale="log", yscale="log", xlabel="configurations on the front", ylabel="planning time (s)",
           title="Planning time, paper map l1 -> l5")  # fmt: skip
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(OUT / "planning.png", dpi=120)


if __name__ == "__main__":
    sys.exit(main())
