"""Sim seconds per wall second over a whole default mission (issue 2's target: at least 50x).

Runs the default CP1 mission (l1 -> l2 l4 l2 l5 l8, power model 0) end to end as ``arcus run`` does: robot
process with PyBullet, daemon, recorder, all over Zenoh. Wall time is from mission start to its outcome.

    python benchmarks/sim_speed.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile

from arcus.runtime.cli.app import run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.harness.levels import truth_of
from arcus.runtime.logs import configure_logging
from arcus.runtime.progress import track
from arcus.runtime.settings import ArcusSettings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    configure_logging(quiet=True)
    spec, env = cp1.default_spec(), cp1.default_map()
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for k in track(range(args.repeats), "sim speed: default missions"):
            summary = asyncio.run(
                run_mission(spec, env, truth_of(spec), ArcusSettings(), run_id=f"speed{k}", out_dir=out)
            )
            reached = sum(1 for t in summary.tasks if t["reached_at"] is not None)
            rows.append((k + 1, summary.outcome, reached, summary.sim_seconds, summary.wall_seconds, summary.ratio))
    print("| run | outcome | tasks | sim s | wall s | sim/wall |")
    print("|---:|---|---:|---:|---:|---:|")
    for run, outcome, reached, sim, wall, ratio in rows:
        print(f"| {run} | {outcome} | {reached}/5 | {sim:.1f} | {wall:.2f} | {ratio:.0f}x |")
    ratios = sorted(r[5] for r in rows)
    print(f"\nmedian {ratios[len(ratios) // 2]:.0f}x real time (target: >= 50x)")


if __name__ == "__main__":
    main()
