"""Issue 28's numbers: what a run costs next to the physics it paces, measured on this machine at this moment.

    python benchmarks/speed.py [--missions 3] [--robots process,in-process] [--count 8] [--levels a,b,c,d]
                               [--jobs 2] [--campaign-robot in-process] [--compare-jobs] [--compare-robot]
                               [--skip-campaign] [--out DIR]

Prints one table per part, every figure beside the **physics limit**: PyBullet stepping the Husky alone in DIRECT mode
on the default map at the settings' step (0.02 s), its wheels driven from Python every fifth step, as fast as it goes
(``physics_limit``). It is measured before and after each part, so a loaded machine shows in both.

- **Default mission** (CP1's sample, level a, lockstep, as ``arcus run`` does, with the robot in a process of its own
  and, in turn, in the run's process as a campaign runs it: ``--robots``): sim/wall and its ratio to the limit,
  wall seconds split into start-up (sessions, robot process, reset), mission and finish (stopping, the recording
  closed), CPU seconds of the runtime's process and of the robot's, messages per sim second.
- **Campaign** (``arcus harness generate --count N``, run as ``arcus harness run`` does, on a local Dask cluster of
  ``--jobs`` workers): wall time, worker-seconds per run split into learning, start-up, mission and finish, per level,
  and the projection for RoboTest's size (945 tests x a-d) on this machine. ``--compare-jobs`` runs the same campaign
  on one worker too, reports the speed-up and checks that the rows are identical (wall times aside);
  ``--compare-robot`` runs it with each run's robot in a process of its own too, and compares the same way.

Targets (issue 28): default mission >= 150x real time; 945 tests x a-d in <= 60 min with --jobs 2 (<= 1.9 worker-s per
run); --jobs 2 >= 1.8x faster than --jobs 1.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import resource
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ROBOTEST_RUNS = 945 * 4


def physics_limit(seconds: float = 1.5) -> float:
    """Sim seconds per wall second of PyBullet stepping the Husky alone (wheels set every fifth step)."""
    from arcus.robot_sim.pybullet_world import PyBulletWorld
    from arcus.runtime.domain import cp1
    from arcus.runtime.settings import ArcusSettings

    settings = ArcusSettings().sim
    env = cp1.default_map()
    world = PyBulletWorld(env, settings.time_step_s, walls=settings.walls)
    try:
        start = env.waypoints["l1"]
        world.place(start.x, start.y, 0.0)
        steps, began = 0, time.perf_counter()
        while True:
            for i in range(250):
                if i % 5 == 0:
                    world.drive(0.6, 0.05 * ((steps // 250) % 3 - 1))
                world.step()
            steps += 250
            elapsed = time.perf_counter() - began
            if elapsed >= seconds:
                return steps * settings.time_step_s / elapsed
    finally:
        world.close()


def engine_alone(recording: str) -> float:
    """Sim seconds per wall second of the robot's engine alone on the default mission's first graph (as
    ``recording`` holds it), placed as the harness places it: PyBullet, the controller and its telemetry, no bus, no
    loop (the ceiling of any lockstep run of that graph)."""
    from arcus.recordings.mcap_recorder import read_recording
    from arcus.recordings.regress import messages_of
    from arcus.robot_sim.engine import SimEngine
    from arcus.robot_sim.pybullet_world import PyBulletWorld
    from arcus.runtime.cli.app import reset_for
    from arcus.runtime.domain import cp1
    from arcus.runtime.harness.levels import truth_of
    from arcus.runtime.messages import RunGraph
    from arcus.runtime.settings import ArcusSettings

    settings = ArcusSettings().sim
    graph = next(m for _, m in messages_of(read_recording(recording)) if isinstance(m, RunGraph))
    spec, env = cp1.default_spec(), cp1.default_map()
    reset = reset_for(spec, env, truth_of(spec))
    world = PyBulletWorld(env, settings.time_step_s, walls=settings.walls)
    try:
        engine = SimEngine(world, env, settings)
        engine.reset(reset)
        engine.run_graph(graph)
        began = time.perf_counter()
        while engine.running:
            engine.step()
        return engine.sim_time / (time.perf_counter() - began)
    finally:
        world.close()


def _cpu() -> tuple[float, float]:
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, children.ru_utime + children.ru_stime


def missions(repeats: int, robots: list[str]) -> list[dict[str, Any]]:
    """Run the default mission ``repeats`` times with the robot in each of ``robots`` in turn; a dict per run."""
    from arcus.runtime.cli.app import run_mission
    from arcus.runtime.domain import cp1
    from arcus.runtime.harness.levels import truth_of
    from arcus.runtime.settings import ArcusSettings

    spec, env = cp1.default_spec(), cp1.default_map()
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for k, robot in [(k, robot) for k in range(repeats) for robot in robots]:
            limit_before = physics_limit()
            cpu0 = _cpu()
            began = time.perf_counter()
            summary = asyncio.run(
                run_mission(
                    spec, env, truth_of(spec), ArcusSettings(), run_id=f"speed{k}-{robot}", out_dir=out, robot=robot
                )
            )
            total = time.perf_counter() - began
            cpu1 = _cpu()
            limit = (limit_before + physics_limit()) / 2
            phases = getattr(summary, "phases_wall_s", {}) or {}
            rows.append(
                {
                    "robot": robot,
                    "outcome": summary.outcome,
                    "sim_s": summary.sim_seconds,
                    "ratio": summary.ratio,
                    "limit": limit,
                    "total_s": total,
                    "startup_s": phases.get("startup", float("nan")),
                    "mission_s": summary.wall_seconds,
                    "finish_s": phases.get("finish", float("nan")),
                    "cpu_runtime_s": cpu1[0] - cpu0[0],
                    "cpu_robot_s": cpu1[1] - cpu0[1],
                    "messages": summary.messages_recorded,
                    "engine": engine_alone(summary.recording),
                }
            )
    return rows


def print_missions(rows: list[dict[str, Any]]) -> None:
    print("\n## Default mission (level a, lockstep)\n")
    print(
        "| run | robot | outcome | sim s | sim/wall | physics limit | of limit | start-up s | mission s | finish s "
        "| CPU runtime s | CPU robot s | msgs/sim s | engine alone | of engine |"
    )
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n, r in enumerate(rows, 1):
        print(
            f"| {n} | {r['robot']} | {r['outcome']} | {r['sim_s']:.1f} | {r['ratio']:.0f}x | {r['limit']:.0f}x "
            f"| {r['ratio'] / r['limit']:.0%} | {r['startup_s']:.2f} | {r['mission_s']:.2f} | {r['finish_s']:.2f} "
            f"| {r['cpu_runtime_s']:.2f} | {r['cpu_robot_s']:.2f} | {r['messages'] / r['sim_s']:.1f} "
            f"| {r['engine']:.0f}x | {r['ratio'] / r['engine']:.0%} |"
        )
    print("\n(CPU runtime includes the robot's when it runs in the run's process)")
    for robot in dict.fromkeys(r["robot"] for r in rows):
        mine = [r for r in rows if r["robot"] == robot]
        ratio = statistics.median(r["ratio"] for r in mine)
        limit = statistics.median(r["limit"] for r in mine)
        print(
            f"robot {robot}: median {ratio:.0f}x real time; physics limit {limit:.0f}x "
            f"({ratio / limit:.0%} of it; target >= 150x)"
        )


def campaign(count: int, seed: int, levels: list[str], jobs: int, out: Path, *, robot: str) -> dict[str, Any]:
    """Generate ``count`` specs and run them at ``levels`` on ``jobs`` workers into ``out``, each run's robot where
    ``robot`` says; return the figures."""
    from arcus.runtime.evaluation.campaign import run_campaign
    from arcus.runtime.evaluation.generate import generate, write_specs
    from arcus.runtime.evaluation.results import read_rows

    specs = out / "specs"
    if not specs.exists():
        write_specs(generate(count, seed, "mixed"), specs)
    limit_before = physics_limit()
    began = time.perf_counter()
    run_campaign(specs, out / "results", levels, jobs=jobs, seed=0, robot=robot)
    wall = time.perf_counter() - began
    limit = (limit_before + physics_limit()) / 2
    rows = read_rows(out / "results")
    return {"wall_s": wall, "limit": limit, "rows": rows, "jobs": jobs, "robot": robot}


def _phase(row: Any, name: str) -> float:
    phases = getattr(row, "phases_wall_s", None) or {}
    return float(phases.get(name, float("nan")))


def print_campaign(result: dict[str, Any], levels: list[str]) -> None:
    rows, jobs, wall = result["rows"], result["jobs"], result["wall_s"]
    ok = [r for r in rows if r.status == "ok"]
    print(
        f"\n## Campaign: {len(rows)} runs ({len(ok)} ok) on {jobs} worker(s), robot {result['robot']}, "
        f"physics limit {result['limit']:.0f}x\n"
    )
    print(
        "| level | runs | sim s / run | worker-s / run | learning | start-up | mission | finish | sim/wall in mission |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for level in [*levels, "all"]:
        mine = [r for r in ok if level in ("all", r.level)]
        if not mine:
            continue

        def mean(values: list[float]) -> float:
            return statistics.mean(values) if values else float("nan")

        sim = mean([r.sim_seconds for r in mine])
        per_run = mean([r.wall_seconds for r in mine])
        mission = mean([_phase(r, "mission") for r in mine])
        print(
            f"| {level} | {len(mine)} | {sim:.0f} | {per_run:.2f} | {mean([_phase(r, 'learning') for r in mine]):.2f} "
            f"| {mean([_phase(r, 'startup') for r in mine]):.2f} | {mission:.2f} "
            f"| {mean([_phase(r, 'finish') for r in mine]):.2f} | {sim / mission:.0f}x |"
        )
    worker_s = wall * jobs / max(1, len(rows))
    print(
        f"\ncampaign wall {wall:.0f} s for {len(rows)} runs: {wall * jobs:.0f} worker-s, "
        f"{worker_s:.2f} worker-s per run (wall x jobs / runs; target <= 1.9); "
        f"RoboTest's size ({ROBOTEST_RUNS} runs) on {jobs} worker(s): "
        f"{ROBOTEST_RUNS * worker_s / jobs / 60:.0f} min (target <= 60)"
    )


def _decisions(row: Any) -> str:
    return json.dumps(row.decided(), sort_keys=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--missions", type=int, default=3, help="default missions to run per robot placement (0: none)")
    p.add_argument("--robots", default="process,in-process", help="the default mission's robot placements, in turn")
    p.add_argument("--count", type=int, default=8, help="tests in the generated campaign")
    p.add_argument("--seed", type=int, default=7, help="the generator's seed")
    p.add_argument("--levels", default="a,b,c,d")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--campaign-robot", default="in-process", choices=("in-process", "process"))
    p.add_argument("--compare-jobs", action="store_true", help="also run the campaign on 1 worker and compare rows")
    p.add_argument(
        "--compare-robot", action="store_true", help="also run the campaign with robot processes and compare rows"
    )
    p.add_argument("--skip-campaign", action="store_true")
    p.add_argument("--out", type=Path, help="keep the campaigns here (default: a temporary directory)")
    args = p.parse_args()

    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    levels = [x.strip() for x in args.levels.split(",") if x.strip()]
    print(f"physics limit now: {physics_limit():.0f}x real time")
    if args.missions:
        print_missions(missions(args.missions, [x.strip() for x in args.robots.split(",") if x.strip()]))
    if args.skip_campaign:
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        base = args.out or Path(tmp)
        main_run = campaign(
            args.count, args.seed, levels, args.jobs, base / f"jobs{args.jobs}", robot=args.campaign_robot
        )
        print_campaign(main_run, levels)
        if args.compare_robot:
            other = "process" if args.campaign_robot == "in-process" else "in-process"
            apart = campaign(args.count, args.seed, levels, args.jobs, base / f"jobs{args.jobs}-{other}", robot=other)
            print_campaign(apart, levels)
            same = sorted(map(_decisions, apart["rows"])) == sorted(map(_decisions, main_run["rows"]))
            print(
                f"\nrobot {args.campaign_robot} vs {other}: {apart['wall_s'] / main_run['wall_s']:.2f}x faster; "
                f"rows identical (wall times aside): {'yes' if same else 'NO'}"
            )
        if args.compare_jobs:
            one = campaign(args.count, args.seed, levels, 1, base / "jobs1", robot=args.campaign_robot)
            print_campaign(one, levels)
            same = sorted(map(_decisions, one["rows"])) == sorted(map(_decisions, main_run["rows"]))
            print(
                f"\n--jobs {args.jobs} vs --jobs 1: {one['wall_s'] / main_run['wall_s']:.2f}x faster (target >= 1.8x); "
                f"rows identical (wall times aside): {'yes' if same else 'NO'}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
