"""Arcus's learners on six real measured systems, the way DeepPerf (ICSE 2019) measured itself.

For each system of ``shared/reference/perf_datasets`` and each of DeepPerf's sample sizes, 30 random samples of
the measured rows; each learner fits the sample and is scored by the mean relative error (MRE, %) on every other
measured configuration. Prints the mean MRE per learner beside DeepPerf's published mean, writes
``benchmarks/out/learning_realsystems_<samples>.csv``.

    .venv/bin/python benchmarks/learning_realsystems.py [--samples deepperf|arcus] [--systems x264,SQL] [--jobs 2]

``--samples deepperf`` (the default) draws exactly the training sets DeepPerf's published numbers were measured on:
its ``AutoDeepPerf.py`` seeds numpy's legacy generator with ``size_index * 30 + m`` for experiment ``m`` = 1..30
and trains on the first ``n`` rows of ``np.random.permutation(rows)``, the rows in the CSV's order (the files here
are DeepPerf's, row for row). Both methods then see the same samples and are tested on the same rows, so the
comparison is paired. ``--samples arcus`` draws with Arcus's own uniform sampler instead (seeds from
``--first-seed``, 100 by default: the ensemble's design was explored on seeds 0-29, and on neither sample set).
"""

from __future__ import annotations

import argparse
import csv
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import numpy.typing as npt

from arcus.runtime.learning.learners import learner
from arcus.runtime.learning.metrics import mre
from arcus.runtime.learning.oracle import PerfTable, load_table
from arcus.runtime.learning.sampling import sample
from arcus.runtime.learning.threads import single_threaded
from arcus.runtime.progress import track

OUT = Path(__file__).resolve().parent / "out"
PERF = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / "perf_datasets"
#: Slowest first, so two workers finish together.
SYSTEMS = ("SQL", "BDBC", "x264", "LLVM", "BDBJ", "Apache")
LEARNERS = ("ensemble", "sparse", "stepwise", "cart")
#: Experiments per sample size in DeepPerf's runs (its seeds count on from ``size_index * EXPERIMENTS``).
EXPERIMENTS = 30


def _published(system: str) -> list[tuple[int, float, float]]:
    rows = []
    for line in (PERF / f"deepperf_mre_{system}.csv").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        n, mean, margin = (float(v) for v in line.split(","))
        rows.append((int(n), mean, margin))
    return rows


def deepperf_rows(n_rows: int, size_index: int, experiment: int, size: int) -> npt.NDArray[np.int64]:
    """Return the file rows DeepPerf trained on in ``experiment`` (1..30) of its ``size_index``-th sample size."""
    # np.random.seed(s); np.random.permutation(n) in DeepPerf: the legacy generator, stable across numpy versions.
    generator = np.random.RandomState(size_index * EXPERIMENTS + experiment)
    return np.asarray(generator.permutation(n_rows)[:size], dtype=np.int64)


def _training_rows(table: PerfTable, samples: str, *, size_index: int, size: int, rep: int) -> npt.NDArray[np.int64]:
    """Return the indices into ``table.configs`` of one training sample."""
    if samples == "deepperf":
        return np.searchsorted(table.configs, table.rows[deepperf_rows(len(table.rows), size_index, rep, size)])
    # Arcus's sampler; the extremes it puts first are kept: they are two of the size, like any other row.
    return np.searchsorted(table.configs, sample("uniform", len(table.options), size, rep, table.configs))


def _cell(args: tuple[str, int, int, str, str, int, int]) -> dict[str, object]:
    system, size_index, size, name, samples, first, reps = args
    table: PerfTable = load_table(PERF / f"{system}.csv")
    errors, seconds = [], []
    reps_range = range(1, EXPERIMENTS + 1) if samples == "deepperf" else range(first, first + reps)
    for rep in reps_range:
        rows = _training_rows(table, samples, size_index=size_index, size=size, rep=rep)
        configs = table.configs[rows]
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
        "mre_ci95": float(1.96 * np.std(errors, ddof=1) / np.sqrt(len(errors))) if len(errors) > 1 else 0.0,
        "seconds_mean": float(np.mean(seconds)),
        "seconds_max": float(np.max(seconds)),
    }


def main() -> None:
    """Run the comparison and write its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", choices=("deepperf", "arcus"), default="deepperf")
    parser.add_argument("--reps", type=int, default=30, help="with --samples arcus (deepperf has its 30)")
    parser.add_argument("--first-seed", type=int, default=100, help="with --samples arcus: seeds from here on")
    parser.add_argument("--systems", help="comma-separated (default all six)")
    parser.add_argument("--learners", help=f"comma-separated (default {','.join(LEARNERS)}; the first is starred)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if not PERF.is_dir():
        raise SystemExit(f"needs the perf datasets at {PERF}")
    systems = args.systems.split(",") if args.systems else list(SYSTEMS)
    learners = tuple(args.learners.split(",")) if args.learners else LEARNERS
    published = {s: _published(s) for s in systems}
    # The ensemble on the widest systems first, so the workers finish together.
    cells = [
        (s, i, n, k, args.samples, args.first_seed, args.reps)
        for k in learners
        for s in systems
        for i, (n, _, _) in enumerate(published[s])
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(
            track(pool.map(_cell, cells), "learning on real systems: (learner, system, size) cells", len(cells))
        )
    for row in rows:
        ref = {n: (m, e) for n, m, e in published[str(row["system"])]}[int(str(row["size"]))]
        row["deepperf_mre"], row["deepperf_ci95"] = ref
    OUT.mkdir(exist_ok=True)
    with (OUT / f"learning_realsystems_{args.samples}.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    if args.samples == "deepperf":
        drawn = "DeepPerf's own 30 training samples per size"
    else:
        drawn = f"{args.reps} samples by Arcus's sampler, seeds {args.first_seed}-{args.first_seed + args.reps - 1}"
    print(f"MRE % (mean over {drawn}; lower is better); * marks at or below DeepPerf's mean")
    print(f"{'system':<7} {'n':>4} {'DeepPerf':>9} " + " ".join(f"{n:>9}" for n in learners))
    wins = 0
    for system in systems:
        for n, mean, _ in published[system]:
            cells_here = {
                str(r["learner"]): float(str(r["mre_mean"])) for r in rows if r["system"] == system and r["size"] == n
            }
            shown = " ".join(f"{cells_here[k]:>8.2f}{'*' if cells_here[k] <= mean else ' '}" for k in learners)
            print(f"{system:<7} {n:>4} {mean:>9.2f} {shown}")
            wins += cells_here[learners[0]] <= mean
    total = sum(len(published[s]) for s in systems)
    print(f"{learners[0]} at or below DeepPerf: {wins} of {total} sizes")
    for name in learners:
        secs = [float(str(r["seconds_mean"])) for r in rows if r["learner"] == name]
        most = max(float(str(r["seconds_max"])) for r in rows if r["learner"] == name)
        print(f"{name}: {np.mean(secs):.2f} s per model on average, at most {most:.2f} s")


if __name__ == "__main__":
    main()
