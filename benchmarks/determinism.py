"""Determinism and the cost of lockstep (issue 11).

Part 1: five RoboTest-form specs with obstacles and battery drops (``benchmarks/specs/``: CP1's own
``c_M71_B100_1T_EasyP`` and four of ours, 1 to 8 targets, easy to hard), each at levels b, c and d, run
``--repeats`` times in lockstep exactly as ``arcus run SPEC --level X`` runs them (robot process, daemon, harness and
recorder over Zenoh). For each (spec, level): whether every repeat's decision channels (everything the loop's
components, the daemon and the harness published) are identical to the first's, and the first difference if not.
Target: 100 %.

Part 2: sim/wall ratio of the default mission, lockstep and free side by side in one run (target: lockstep at
least 50x real time).

    python benchmarks/determinism.py [--repeats 3] [--specs NAME ...] [--speed-repeats 3] [--robot process]

``--robot in-process`` runs part 1 with the robot in the run's own process, as a campaign runs it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import tempfile
from pathlib import Path

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.regress import decisions, diff, messages_of
from arcus.runtime.cli.app import RobotPlacement, RunSummary, run_at_level, run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import level_inputs, truth_of
from arcus.runtime.logs import configure_logging
from arcus.runtime.progress import progress
from arcus.runtime.settings import ArcusSettings

SPECS = Path(__file__).parent / "specs"
SEED = 0


def run_spec(
    raw: dict, level: str, out: str, run_id: str, settings: ArcusSettings, *, robot: RobotPlacement = "process"
) -> RunSummary:
    raw = json.loads(json.dumps(raw))
    raw["test_configuration"]["level"] = level
    spec = parse_spec(raw)
    given = level_inputs(spec, SEED)
    return asyncio.run(
        run_at_level(
            spec,
            cp1.default_map(),
            given,
            settings,
            run_id=run_id,
            out_dir=out,
            seed=SEED,
            robot=robot,
        )
    )


def determinism(names: list[str], repeats: int, robot: RobotPlacement = "process") -> None:
    paths = sorted(SPECS.glob("*.json"))
    if names:
        paths = [p for p in paths if p.stem in names]
    rows = []
    pairs = [(path, level) for path in paths for level in ("b", "c", "d")]
    with tempfile.TemporaryDirectory() as out, progress("determinism: (spec, level) pairs", total=len(pairs)) as shown:
        for path, level in pairs:
            raw = json.loads(path.read_text())
            runs = [
                run_spec(raw, level, out, f"det-{path.stem}-{level}-{k}", ArcusSettings(), robot=robot)
                for k in range(repeats)
            ]
            streams = [decisions(messages_of(read_recording(r.recording))) for r in runs]
            first = "-"
            identical = True
            for other in streams[1:]:
                _, difference = diff(streams[0], other)
                if difference is not None:
                    identical = False
                    first = f"{difference.key} at {difference.sim_time:.1f} s ({difference.fields[0]['field']})"
                    break
            reached = sum(1 for t in runs[0].tasks if t["reached_at"] is not None)
            applied = sum(1 for p in runs[0].perturbations if p["ok"])
            rows.append(
                (
                    path.stem,
                    level,
                    runs[0].outcome,
                    f"{reached}/{len(runs[0].tasks)}",
                    applied,
                    len(streams[0]),
                    identical,
                    first,
                )
            )
            shown.advance(note=f"{path.stem} {level}: {'identical' if identical else 'DIFFERENT ' + first}")
    print()
    print("| spec | level | outcome | tasks | perturbations | decisions | repeats identical | first difference |")
    print("|---|---|---|---:|---:|---:|---|---|")
    for stem, level, outcome, tasks, applied, count, identical, first in rows:
        same = "yes" if identical else "no"
        print(f"| {stem} | {level} | {outcome} | {tasks} | {applied} | {count} | {same} | {first} |")
    share = 100.0 * sum(1 for r in rows if r[6]) / len(rows) if rows else 0.0
    print(f"\n{share:.0f} % of (spec, level) pairs identical over {repeats} repeats (target: 100 %)")


def speed(repeats: int) -> None:
    spec, env = cp1.default_spec(), cp1.default_map()
    ratios: dict[str, list[float]] = {"lockstep": [], "free": []}
    runs = [(k, mode) for k in range(repeats) for mode in ("lockstep", "free")]
    with tempfile.TemporaryDirectory() as out, progress("determinism: speed runs", total=len(runs)) as shown:
        for k, mode in runs:
            base = ArcusSettings()
            settings = base.model_copy(update={"timing": base.timing.model_copy(update={"mode": mode})})
            summary = asyncio.run(
                run_mission(spec, env, truth_of(spec), settings, run_id=f"speed-{mode}-{k}", out_dir=out)
            )
            ratios[mode].append(summary.ratio)
            shown.advance(note=f"{mode} {summary.ratio:.0f}x")
    tick = ArcusSettings().timing.tick_s
    print(f"\n| timing | runs | sim/wall median | min | max |  (default mission, 350 sim s; lockstep tick {tick} s)")
    print("|---|---:|---:|---:|---:|")
    for mode, values in ratios.items():
        middle = statistics.median(values)
        print(f"| {mode} | {len(values)} | {middle:.0f}x | {min(values):.0f}x | {max(values):.0f}x |")
    print(f"\nlockstep median {statistics.median(ratios['lockstep']):.0f}x real time (target: >= 50x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="runs per (spec, level); 0 skips part 1")
    parser.add_argument("--specs", nargs="*", default=[], help="spec names in benchmarks/specs (default: all)")
    parser.add_argument("--speed-repeats", type=int, default=3, help="default missions per timing; 0 skips part 2")
    parser.add_argument("--robot", choices=("process", "in-process"), default="process", help="part 1's robot")
    args = parser.parse_args()
    configure_logging(quiet=True)
    if args.repeats > 0:
        determinism(args.specs, args.repeats, args.robot)
    if args.speed_repeats > 0:
        speed(args.speed_repeats)


if __name__ == "__main__":
    main()
