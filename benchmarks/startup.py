"""How long each ``arcus`` command takes to reach its handler, and ``arcus learn`` of one CP1 model end to end.

Each command is run in a fresh interpreter that builds the parser for its command line, parses it and stops where
``arcus`` would call the handler; the wall time of that process (interpreter start included) is what a user waits
before the command starts its work. Target (issue 23): under 0.2 s for every command; ``arcus learn --power-model 57
--budget 100`` under 1.5 s end to end. ``--root DIR`` times another checkout (a before and after on one machine):
its folder goes first on the path.

    python benchmarks/startup.py [--repeats 5] [--root OTHER_CHECKOUT] [--no-learn]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "golden" / "b_obstacle_fails.mcap"

#: Each command with arguments that parse (nothing is run: the probe stops before the handler).
COMMANDS = [
    ["run"],
    ["daemon"],
    ["sim", "--run", "x"],
    ["component", "planner", "--run", "x"],
    ["info", str(GOLDEN)],
    ["cat", str(GOLDEN)],
    ["layout"],
    ["regress", str(GOLDEN)],
    ["rerun", str(GOLDEN)],
    ["replay", str(GOLDEN)],
    ["serve-cp1", "--th", "http://127.0.0.1:1"],
    ["perturb", "--run", "x", "battery", "--ratio", "0.4"],
    ["harness", "generate", "--count", "1", "-o", "specs"],
    ["harness", "run", "specs", "-o", "results"],
    ["harness", "report", "results"],
    ["learn", "--power-model", "57", "--budget", "100"],
    ["pareto", "--power-model", "57"],
    ["predict", "--power-model", "57", "1"],
    ["models", "generate", "-o", "models"],
    ["plan", "--configs", "front.json", "--start", "l1", "--targets", "l4", "--charge", "30000"],
]

PROBE = """
import os, sys
from arcus.runtime.cli import main as cli
argv = sys.argv[1:]
parser = cli.build_parser(argv)
args, extra = parser.parse_known_args(argv)
assert args.command is not None and hasattr(args, "handler"), argv
sys.stdout.flush()
os._exit(0)
"""


REPO = Path(__file__).resolve().parents[1]


def _env(root: Path | None) -> dict[str, str]:
    env = dict(os.environ)
    if root is not None:
        env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def time_command(words: list[str], repeats: int, root: Path | None) -> tuple[float, float]:
    """Median and minimum wall seconds to the handler over ``repeats`` fresh processes."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = subprocess.run(
            [sys.executable, "-c", PROBE, *words],
            env=_env(root),
            cwd=root or REPO,  # the current folder is first on the path of ``python -c``
            capture_output=True,
            text=True,
            check=False,
        )
        times.append(time.perf_counter() - start)
        if result.returncode != 0:
            return float("nan"), float("nan")  # that checkout has no such command (or refuses its arguments)
    return statistics.median(times), min(times)


def time_learn(repeats: int, root: Path | None) -> tuple[float, float]:
    """Median and minimum wall seconds of ``arcus learn --power-model 57 --budget 100``, process start included."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "arcus", "learn", "--power-model", "57", "--budget", "100", "-q"],
            env=_env(root),
            cwd=root or REPO,
            capture_output=True,
            check=True,
        )
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="fresh processes per command (default 5)")
    parser.add_argument("--root", type=Path, help="time this checkout instead (its folder goes first on the path)")
    parser.add_argument("--no-learn", action="store_true", help="skip arcus learn end to end")
    args = parser.parse_args()
    bare = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        bare.append(time.perf_counter() - start)
    print(f"checkout: {args.root or Path(__file__).resolve().parents[1]}")
    print(f"python -c pass: median {statistics.median(bare):.3f} s (interpreter start, the floor)")
    print(f"{'command':<18} {'median s':>9} {'min s':>7}  under 0.2 s")
    for words in COMMANDS:
        median, least = time_command(words, args.repeats, args.root)
        name = " ".join(w for w in words[:2] if not w.startswith(("-", "/")) and w != str(GOLDEN))
        verdict = "-" if math.isnan(median) else ("yes" if median < 0.2 else "no")
        print(f"{name:<18} {median:>9.3f} {least:>7.3f}  {verdict}")
    if not args.no_learn:
        median, least = time_learn(max(1, args.repeats // 2), args.root)
        print(
            f"{'learn (end to end)':<18} {median:>9.3f} {least:>7.3f}  under 1.5 s: {'yes' if median < 1.5 else 'no'}"
        )


if __name__ == "__main__":
    main()
