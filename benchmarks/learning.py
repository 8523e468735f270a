"""Learning under a budget on CP1's 100 power models: stepwise (the paper) vs Arcus's default vs CART.

For each budget (default 10, 25, 50, 100; others with --budgets) and each CP1 power model (paired with shipped
speed model N), every learner measures ``budget`` configurations (its own sampler, seed = model number), learns
power and speed, and is judged over all 2^20 configurations: power Spearman and MAPE, speed MAPE, front recall and
hypervolume ratio of the learned energy/time front, the share of models whose learned front reaches the true
front's cheapest and fastest ends, and seconds to learn both models. Prints the table by difficulty class, writes
``benchmarks/out/learning.csv`` (one row per model), ``learning_summary.csv`` and ``learning.png``.

    .venv/bin/python benchmarks/learning.py [--models 0,17,99] [--budgets 50,100] [--jobs 2]
    .venv/bin/python benchmarks/learning.py --cli 100 [--models 0,17,57,99 | all]   # arcus learn's end-to-end seconds
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.learning.generate import shipped_speed_model
from arcus.runtime.learning.metrics import RankedTruth, front_quality, mape
from arcus.runtime.learning.oracle import ModelOracle
from arcus.runtime.learning.pareto import pareto_front
from arcus.runtime.learning.runner import learn
from arcus.runtime.learning.space import space_values
from arcus.runtime.progress import progress

OUT = Path(__file__).resolve().parent / "out"
REFERENCE = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / "cp1"
BUDGETS = (10, 25, 50, 100)
#: (label, learner, sampler): the paper's stepwise (pairs after their options) on its random sample, the earlier
#: flat stepwise, the earlier default (sparse), the default (shrunk) on its own design (None: the runner's
#: ``design_sampler``, pairwise or, from budget 50 to 99, ioptimal) and on the designed sample, and CART.
RUNS: tuple[tuple[str, str, str | None], ...] = (
    ("stepwise (paper)", "stepwise", "random"),
    ("stepwise-flat", "stepwise-flat", "uniform"),
    ("sparse", "sparse", "pairwise"),
    ("shrunk (default)", "shrunk", None),
    ("shrunk+designed", "shrunk", "designed"),
    ("cart", "cart", "random"),
)
CLASSES = ("easy", "medium", "hard")


def _difficulty() -> dict[int, str]:
    data = json.loads((REFERENCE / "power_model_difficulty.json").read_text())
    return {int(m): c for c in CLASSES for m in data[c]}


def _one_model(args: tuple[int, tuple[int, ...], tuple[str, ...]]) -> list[dict[str, object]]:
    number, budgets, labels = args
    truth_p, truth_v = power_model(number), shipped_speed_model(number)
    tp, tv = space_values(truth_p), space_values(truth_v)
    ranked = RankedTruth(tp)
    started = time.perf_counter()
    true_front = pareto_front(truth_p, truth_v)
    front_seconds = time.perf_counter() - started
    rows: list[dict[str, object]] = []
    for budget in budgets:
        for label, name, sampler in RUNS:
            if label not in labels:
                continue
            oracle = ModelOracle(truth_p, truth_v, budget, seed=number)
            started = time.perf_counter()
            result = learn(oracle, name, sampler, seed=number)
            seconds = time.perf_counter() - started
            mp, mv = result.models["power"], result.models["speed"]
            pp, pv = space_values(mp), space_values(mv)
            # Spearman against the truth's ranks computed once per model.
            quality = front_quality(truth_p, truth_v, pareto_front(mp, mv), true_front)
            rows.append(
                {
                    "model": number,
                    "budget": budget,
                    "learner": label,
                    "spearman": ranked.spearman(pp),
                    "mape": mape(tp, pp),
                    "speed_mape": mape(tv, pv),
                    "recall": quality.recall,
                    "hv_ratio": quality.hypervolume_ratio,
                    "cheapest": float(quality.cheapest_found),
                    "fastest": float(quality.fastest_found),
                    "seconds": seconds,
                    "front_seconds": front_seconds,
                }
            )
    return rows


def summarise(rows: list[dict[str, object]], difficulty: dict[int, str]) -> list[dict[str, object]]:
    """Aggregate per (budget, learner, class)."""
    out = []
    budgets = sorted({int(str(r["budget"])) for r in rows})
    for budget in budgets:
        for label, _, _ in RUNS:
            for cls in CLASSES:
                sel = [
                    r
                    for r in rows
                    if r["budget"] == budget and r["learner"] == label and difficulty[int(str(r["model"]))] == cls
                ]
                if not sel:
                    continue

                def col(key: str, sel: list[dict[str, object]] = sel) -> np.ndarray:
                    return np.asarray([float(str(r[key])) for r in sel])

                out.append(
                    {
                        "budget": budget,
                        "learner": label,
                        "class": cls,
                        "models": len(sel),
                        "spearman_median": float(np.median(col("spearman"))),
                        "spearman_p10": float(np.percentile(col("spearman"), 10)),
                        "mape_median": float(np.median(col("mape"))),
                        "mape_p90": float(np.percentile(col("mape"), 90)),
                        "speed_mape_median": float(np.median(col("speed_mape"))),
                        "recall_median": float(np.median(col("recall"))),
                        "recall_mean": float(np.mean(col("recall"))),
                        "hv_ratio_median": float(np.median(col("hv_ratio"))),
                        "cheapest_share": float(np.mean(col("cheapest"))),
                        "fastest_share": float(np.mean(col("fastest"))),
                        "seconds_mean": float(np.mean(col("seconds"))),
                        "seconds_max": float(np.max(col("seconds"))),
                    }
                )
    return out


def plot(summary: list[dict[str, object]], path: Path) -> None:
    """Median power Spearman and MAPE against budget, one panel per class, like the paper's figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    for j, cls in enumerate(CLASSES):
        for label, _, _ in RUNS:
            sel = [s for s in summary if s["class"] == cls and s["learner"] == label]
            if not sel:
                continue
            b = [float(str(s["budget"])) for s in sel]
            axes[0][j].plot(b, [float(str(s["spearman_median"])) for s in sel], marker="o", label=label)
            axes[1][j].plot(b, [float(str(s["mape_median"])) for s in sel], marker="o", label=label)
        axes[0][j].set_title(f"{cls} models")
        axes[0][j].set_ylabel("median Spearman (power)")
        axes[1][j].set_ylabel("median MAPE % (power)")
        axes[1][j].set_xlabel("budget (measured configurations)")
        axes[1][j].set_xscale("log")
        axes[1][j].set_yscale("symlog", linthresh=0.1)
        axes[1][j].set_ylim(bottom=0)
        axes[0][j].set_ylim(0.4, 1.01)
        for ax in (axes[0][j], axes[1][j]):
            ax.grid(True, alpha=0.3)
    handles, labels = [], []
    for ax in axes[0]:
        h, lab = ax.get_legend_handles_labels()
        if len(h) > len(handles):
            handles, labels = h, lab
    fig.legend(handles, labels, loc="lower center", ncol=len(RUNS), fontsize=9)
    fig.suptitle("Learning CP1's power models under a budget (all 2^20 configurations judged)")
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cli_seconds(models: list[int], budget: int) -> None:
    """Time ``arcus learn --power-model N --budget B`` end to end, process start included, one model at a time.

    ``ARCUS`` names another ``arcus`` executable to time (another checkout's, for a before/after). Prints each
    model's wall seconds and CPU seconds (user + system of the process), then by difficulty class the median, the
    maximum and how many took under a second of wall time.
    """
    import os
    import resource
    import subprocess
    import sys
    import tempfile

    arcus = Path(os.environ.get("ARCUS", Path(sys.executable).with_name("arcus")))
    walls, cpus = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for number in models:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            started = time.perf_counter()
            subprocess.run(
                [
                    str(arcus),
                    "learn",
                    "--power-model",
                    str(number),
                    "--budget",
                    str(budget),
                    "-q",
                    "-o",
                    f"{tmp}/learned.json",
                ],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            walls.append(time.perf_counter() - started)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
            print(f"arcus learn --power-model {number} --budget {budget}: {walls[-1]:.2f} s wall, {cpus[-1]:.2f} s CPU")
    print(
        f"arcus learn at budget {budget}, {len(models)} models: wall mean {np.mean(walls):.2f} s, "
        f"max {max(walls):.2f} s; CPU mean {np.mean(cpus):.2f} s, max {max(cpus):.2f} s"
    )
    difficulty = _difficulty() if REFERENCE.is_dir() else {}
    print("| class | models | wall median s | wall max s | CPU median s | under 1 s wall |")
    print("|---|---|---|---|---|---|")
    for label in (*CLASSES, "all"):
        picked = [k for k, m in enumerate(models) if label == "all" or difficulty.get(m) == label]
        if not picked:
            continue
        w, c = [walls[k] for k in picked], [cpus[k] for k in picked]
        under = sum(1 for x in w if x < 1.0)
        print(
            f"| {label} | {len(picked)} | {np.median(w):.2f} | {max(w):.2f} | {np.median(c):.2f} | "
            f"{under} of {len(picked)} |"
        )


def main() -> None:
    """Run the benchmark and write its outputs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", help="comma-separated CP1 model numbers (default all 100)")
    parser.add_argument("--budgets", help="comma-separated budgets (default 10,25,50,100; 200 and 500 also run)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=OUT, help="output directory (default benchmarks/out)")
    parser.add_argument("--learners", help="comma-separated labels of RUNS (default all), e.g. 'sparse (default)'")
    parser.add_argument(
        "--cli",
        type=int,
        metavar="BUDGET",
        help="instead: time `arcus learn --budget BUDGET` end to end on each model (default models 0,17,57,99)",
    )
    args = parser.parse_args()
    if args.cli:
        chosen = args.models or "0,17,57,99"
        cli_seconds(list(range(100)) if chosen == "all" else [int(m) for m in chosen.split(",")], args.cli)
        return
    if not REFERENCE.is_dir():
        raise SystemExit(f"needs the CP1 reference data at {REFERENCE}")
    difficulty = _difficulty()
    models = [int(m) for m in args.models.split(",")] if args.models else list(range(100))
    budgets = tuple(int(b) for b in args.budgets.split(",")) if args.budgets else BUDGETS
    labels = tuple(args.learners.split(",")) if args.learners else tuple(label for label, _, _ in RUNS)
    rows: list[dict[str, object]] = []
    with ProcessPoolExecutor(args.jobs) as pool, progress("learning: models", total=len(models)) as shown:
        for number, part in zip(models, pool.map(_one_model, [(m, budgets, labels) for m in models]), strict=True):
            rows.extend(part)
            shown.advance(note=f"model {number}")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    with (out / "learning.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    summary = summarise(rows, difficulty)
    with (out / "learning_summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    plot(summary, out / "learning.png")
    head = (
        f"{'budget':>6} {'learner':<18} {'class':<6} {'sp med':>7} {'sp p10':>7} {'MAPE med':>8} {'MAPE p90':>8} "
        f"{'v MAPE':>7} {'recall':>6} {'HV':>6} {'cheap':>5} {'fast':>5} {'s/model':>7}"
    )
    print(head)
    for s in summary:
        print(
            f"{s['budget']:>6} {s['learner']:<18} {s['class']:<6} {s['spearman_median']:>7.4f} "
            f"{s['spearman_p10']:>7.4f} {s['mape_median']:>8.2f} {s['mape_p90']:>8.2f} "
            f"{s['speed_mape_median']:>7.2f} {s['recall_mean']:>6.2f} {s['hv_ratio_median']:>6.3f} "
            f"{s['cheapest_share']:>5.2f} {s['fastest_share']:>5.2f} {s['seconds_mean']:>7.3f}"
        )
    fronts = [float(str(r["front_seconds"])) for r in rows]
    print(f"exact true front over 2^20 configurations: median {np.median(fronts):.3f} s, max {max(fronts):.3f} s")


if __name__ == "__main__":
    main()
