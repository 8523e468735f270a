"""Arcus's learners on six real measured systems, the way DeepPerf (ICSE 2019) measured itself.

For each system of ``shared/reference/perf_datasets`` and each of DeepPerf's sample sizes, ``--reps`` random
samples (uniform over the measured rows, seeds from ``--first-seed`` on; DeepPerf used 30); each learner fits the
sample and is scored by the mean relative error (MRE, %) on every other measured configuration. Prints the mean
MRE per learner beside DeepPerf's published mean, writes ``benchmarks/out/learning_realsystems.csv``.

    .venv/bin/python benchmarks/learning_realsystems.py [--reps 30] [--first-seed 100] [--systems x264,SQL] [--jobs 2]

The ensemble's design was chosen on exploratory runs with seeds 0-9; the published table uses seeds 100-129
(``--first-seed 100``), samples it was not tuned on.
"""

from __future__ import annotations

import argparse
import csv
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from runtime.learning.learners import learner
from runtime.learning.metrics import mre
from runtime.learning.oracle import PerfTable, load_table
from runtime.learning.sampling import sample
from runtime.learning.threads import single_threaded

OUT = Path(__file__).resolve().parent / "out"
PERF = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / "perf_datasets"
#: Slowest first, so two workers finish together.
SYSTEMS = ("SQL", "BDBC", "x264", "LLVM", "BDBJ", "Apache")
LEARNERS = ("ensemble", "sparse", "stepwise", "cart")


def _published(system: str) -> list[tuple[int, float, float]]:
    rows = []
    for line in (PERF / f"deepperf_mre_{system}.csv").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        n, mean, margin = (float(v) for v in line.split(","))
        rows.append((int(n), mean, margin))
    return rows


def _cell(args: tuple[str, int, str, int, int]) -> dict[str, object]:
    system, size, name, first, reps = args
    table: PerfTable = load_table(PERF / f"{system}.csv")
    errors, seconds = [], []
    for rep in range(first, first + reps):
        configs = sample("uniform", len(table.options), size, rep, table.configs)
        # The extremes the sampler puts first are kept: they are two of the size, like any other row.
        rows = np.searchsorted(table.configs, configs)
        with single_threaded():
            started = time.perf_counter()
            model = learner(name).fit(configs, table.values[rows], table.options, rep)
            seconds.append(time.perf_counter() - started)
        test = np.setdiff1d(np.arange(len(table.configs)), rows)
        errors.append(mre(table.values[test], model.predict(table.configs[test])))
    return {
        "system": system,
        "size": size,
        "learner": name,
        "mre_mean": float(np.mean(errors)),
        "mre_ci95": float(1.96 * np.std(errors, ddof=1) / np.sqrt(reps)) if reps > 1 else 0.0,
        "seconds_mean": float(np.mean(seconds)),
        "seconds_max": float(np.max(seconds)),
    }


def main() -> None:
    """Run the comparison and write its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=30)
    parser.add_argument("--first-seed", type=int, default=100, help="samples use seeds from here on (default 100)")
    parser.add_argument("--systems", help="comma-separated (default all six)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if not PERF.is_dir():
        raise SystemExit(f"needs the perf datasets at {PERF}")
    systems = args.systems.split(",") if args.systems else list(SYSTEMS)
    published = {s: _published(s) for s in systems}
    # The ensemble on the widest systems first, so the workers finish together.
    cells = [(s, n, k, args.first_seed, args.reps) for k in LEARNERS for s in systems for n, _, _ in published[s]]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(_cell, cells))
    for row in rows:
        ref = {n: (m, e) for n, m, e in published[str(row["system"])]}[int(str(row["size"]))]
        row["deepperf_mre"], row["deepperf_ci95"] = ref
    OUT.mkdir(exist_ok=True)
    with (OUT / "learning_realsystems.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    seeds = f"seeds {args.first_seed}-{args.first_seed + args.reps - 1}"
    print(f"MRE % (mean of {args.reps} samples, {seeds}; lower is better); * marks at or below DeepPerf's mean")
    print(f"{'system':<7} {'n':>4} {'DeepPerf':>9} " + " ".join(f"{n:>9}" for n in LEARNERS))
    wins = 0
    for system in systems:
        for n, mean, _ in published[system]:
            cells_here = {
                str(r["learner"]): float(str(r["mre_mean"])) for r in rows if r["system"] == system and r["size"] == n
            }
            shown = " ".join(f"{cells_here[k]:>8.2f}{'*' if cells_here[k] <= mean else ' '}" for k in LEARNERS)
            print(f"{system:<7} {n:>4} {mean:>9.2f} {shown}")
            wins += cells_here[LEARNERS[0]] <= mean
    total = sum(len(published[s]) for s in systems)
    print(f"{LEARNERS[0]} (the default for tables) at or below DeepPerf: {wins} of {total} sizes")
    for name in LEARNERS:
        secs = [float(str(r["seconds_mean"])) for r in rows if r["learner"] == name]
        most = max(float(str(r["seconds_max"])) for r in rows if r["learner"] == name)
        print(f"{name}: {np.mean(secs):.2f} s per model on average, at most {most:.2f} s")


if __name__ == "__main__":
    main()
