"""Issue 15's numbers: a generated campaign run as Lincoln Lab ran it, its wall time and its verdicts.

    python benchmarks/harness.py [--count 50] [--seed 7] [--kinds mixed] [--levels a,b,c,d,o] [--jobs 2] [--out DIR]

Generates ``--count`` RoboTest-form specs (``arcus harness generate``), runs every (test, level) in lockstep on a
local Dask cluster of ``--jobs`` workers (``arcus harness run``; resumable: an ``--out`` that holds part of the
campaign goes on from there), then prints:

- wall time: the campaign's, per run, per triple (a, b, c) and the projection for 100 triples (target <= 30 min);
- quality: of valid tests, pass / degraded / fail for c and for d (targets: pass >= 90 %, fail <= 2 %), the tests
  where c (or d) reached fewer tasks than b (target: none), the invalid rate and why;
- plan quality: c's and d's sim time over o's on tests both finish, per budget, median and worst (target: median
  within 5 % at budgets >= 50);
- the floor (issue 29): the level c and d runs that ended "no plan keeps the charge at or above the floor", split by
  whether the planner found no station to reach (its reason then says "no rescue") or gave up while one was
  reachable (target: none).

The campaign's rows stay in ``--out`` (default ``benchmarks/out/harness``), so ``arcus harness report`` can draw them.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from arcus.runtime.evaluation.campaign import run_campaign
from arcus.runtime.evaluation.campaign_plan import parse_levels
from arcus.runtime.evaluation.campaign_progress import CampaignProgress
from arcus.runtime.evaluation.generate import generate, write_specs
from arcus.runtime.evaluation.results import read_rows
from arcus.runtime.evaluation.verdicts import judge, plan_quality, summarise

ROOT = Path(__file__).resolve().parents[1]

TRIPLE = ("a", "b", "c")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--count", type=int, default=50)
    p.add_argument("--seed", type=int, default=7, help="the generator's seed")
    p.add_argument("--kinds", default="mixed", help="mixed, obstacle or battery")
    p.add_argument("--levels", default="a,b,c,d,o")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--learning-seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "harness")
    args = p.parse_args()
    levels = parse_levels(args.levels)
    specs = args.out / "specs"
    if not specs.exists():
        write_specs(generate(args.count, args.seed, args.kinds), specs)
    results = args.out / "results"
    started = time.monotonic()
    with CampaignProgress() as progress:
        counts = run_campaign(specs, results, levels, jobs=args.jobs, seed=args.learning_seed, progress=progress)
    elapsed = time.monotonic() - started
    rows = read_rows(results)
    _wall(rows, counts.done, elapsed, args.jobs)
    _quality(rows)
    _plan_quality(rows)
    _floor(rows)
    return 0


def _wall(rows: list, ran: int, elapsed: float, jobs: int) -> None:
    print("\n## Wall time")
    ok = [r for r in rows if r.status == "ok"]
    per_run = statistics.mean(r.wall_seconds for r in ok) if ok else 0.0
    print(f"this invocation: {ran} runs in {elapsed:.0f} s on {jobs} workers")
    print(f"all rows: {len(rows)} runs, {per_run:.1f} wall s per run on average (each run's own, learning included)")
    tests = {r.test for r in rows}
    triples = [t for t in tests if all(any(r.test == t and r.level == x for r in ok) for x in TRIPLE)]
    if triples:
        per_triple = sum(r.wall_seconds for r in ok if r.test in triples and r.level in TRIPLE) / len(triples)
        projected = 100 * per_triple / jobs
        print(
            f"per triple (a, b, c): {per_triple:.1f} s of run time; 100 triples on {jobs} workers: "
            f"{projected / 60:.1f} min (target <= 30 min)"
        )


def _quality(rows: list) -> None:
    verdicts = judge(rows)
    summary = summarise(verdicts, rows)
    print("\n## Verdicts")
    valid = summary.validity["valid"]
    print(f"tests {summary.tests}: valid {valid}, invalid {summary.validity['invalid']}, error "
          f"{summary.validity['error']}, missing {summary.validity['missing']}")  # fmt: skip
    for reason, n in summary.invalid_reasons.items():
        print(f"  invalid: {reason} ({n})")
    for e in summary.errors:
        print(f"  error: {e['test']} {e['level']}: {e['cause']}")
    print(f"\n{'system':<7}{'kind':<10}{'judged':>7}{'pass %':>8}{'degr. %':>9}{'fail %':>8}   time pass/degr./fail")
    for level, kinds in summary.systems.items():
        for kind, tally in kinds.items():
            if not tally.judged:
                continue
            t = tally.time
            print(
                f"{level:<7}{kind:<10}{tally.judged:>7}{tally.percent('pass'):>8.1f}{tally.percent('degraded'):>9.1f}"
                f"{tally.percent('fail'):>8.1f}   {t['pass']}/{t['degraded']}/{t['fail']}"
            )
    print("paper (obstacles):      73.0     18.0     9.0")
    for level in ("c", "d"):
        worse = [
            v.test
            for v in verdicts
            if v.validity == "valid" and level in v.tasks and "b" in v.tasks and v.tasks[level] < v.tasks["b"]
        ]
        judged = sum(1 for v in verdicts if v.validity == "valid" and level in v.tasks)
        if judged:
            print(f"{level} reached fewer tasks than b on {len(worse)} of {judged} valid tests {worse or ''}")
    for v in verdicts:
        if v.validity == "valid" and any(s.verdict in ("degraded", "fail") for s in v.systems.values()):
            marks = ", ".join(f"{s.level} {s.verdict} {s.reason}".strip() for s in v.systems.values())
            print(f"  {v.test}: {marks}")


def _plan_quality(rows: list) -> None:
    quality = plan_quality(rows)
    if not quality:
        return
    print("\n## Plan quality: sim time over o's (tests both finish)")
    print(f"{'system':<7}{'budget':>7}{'tests':>7}{'median':>9}{'worst':>9}{'energy med.':>13}")
    for level, per_budget in quality.items():
        for q in per_budget:
            energy = f"{q.energy_median:.3f}" if q.energy_median is not None else "-"
            print(f"{level:<7}{q.budget:>7}{q.tests:>7}{q.time_median:>9.3f}{q.time_worst:>9.3f}{energy:>13}")


def _floor(rows: list) -> None:
    adaptive = [r for r in rows if r.status == "ok" and r.level in ("c", "d")]
    gave_up = [r for r in adaptive if "no plan keeps the charge" in r.reason]
    unreachable = [r for r in gave_up if "no rescue" in r.reason]
    reachable = [r for r in gave_up if "no rescue" not in r.reason]
    rescues = sum(1 for r in adaptive for a in r.adaptations if a.get("rescue"))
    print("\n## The floor: level c and d runs")
    print(f"runs {len(adaptive)}, rescues planned {rescues}")
    print(f"ended 'no plan keeps the charge at or above the floor': {len(gave_up)}")
    print(f"  no station reachable (no rescue): {len(unreachable)}")
    print(f"  a station reachable (target 0): {len(reachable)} {[f'{r.test} {r.level}' for r in reachable] or ''}")


if __name__ == "__main__":
    raise SystemExit(main())
