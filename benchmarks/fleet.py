"""What a fleet costs and what sharing buys (issue 26): fleets of 1, 2, 4 and 8 robots, sharing on and off.

    python benchmarks/fleet.py [--sizes 1,2,4,8] [--seed 26] [--out DIR]

Each fleet is ``arcus run`` of generated missions (level c, CP1's map) whose robots all cross one corridor of the
map, ``a -> b``: robot 1 starts at ``a`` with an obstacle perturbation on that leg (RoboTest's ``op_easy`` at a
ratio drawn from the seed); each other robot starts at a waypoint drawn from the seed, at least one hop from the
corridor, and has ``a`` then ``b`` as its targets. The harness keeps the worlds in agreement (the obstacle is in
every robot's world), so a robot that is not told runs into it. Per fleet size and sharing, one run, printed as a
table: sim/wall (the fleet's last sim second over the mission's wall seconds), tasks reached, the fleet's sim time
to finish (its last robot's), the replans a fleet fact triggered (a robot rerouted before it saw the obstacle
itself), the replans on running into it, and the peak memory of the run (the resident set of ``arcus run`` and
its robot processes together, sampled every 0.1 s). Exit 0 when every run ended with every robot at-goal.
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from arcus.recordings.mcap_reader import read_recording
from arcus.recordings.regress import messages_of, robots_of
from arcus.runtime.domain import cp1

ARCUS = [sys.executable, "-m", "arcus"]
#: The corridors of CP1's main loop a fleet is sent through (both ends on the loop, so there is a way around).
CORRIDORS = (("l5", "l9"), ("l6", "l5"), ("l3", "l4"), ("l2", "l3"), ("l7", "l6"))


def fleet_specs(size: int, rng: random.Random) -> list[dict[str, Any]]:
    """``size`` level-c specs through one corridor: the first with an obstacle on it, the others after it."""
    env = cp1.default_map()
    a, b = rng.choice(CORRIDORS)
    ratio = round(rng.uniform(0.2, 0.5), 2)
    specs = [_spec(a, [b], {"Target1": [{"type": "op_easy", "ratio": ratio}]})]
    starts = [w for w in sorted(env.waypoints) if w not in (a, b) and w not in env.neighbours(a)]
    for _ in range(size - 1):
        specs.append(_spec(rng.choice(starts), [a, b], {}))
    return specs


def _spec(start: str, targets: list[str], seqs: dict[str, Any]) -> dict[str, Any]:
    obstacles = sum(1 for leg in seqs.values() for p in leg if p["type"].startswith("op_"))
    return {
        "test_configuration": {
            "level": "c",
            "start-loc": start,
            "target-locs": targets,
            "power-model": 71,
            "discharge-budget": 100,
        },
        "perturbation": {
            "nPerturbations": obstacles,
            "Obstacles": {"op_easy": obstacles, "op_medium": 0, "op_hard": 0},
            "BatterySets": {"bp_easy": 0, "bp_medium": 0, "bp_hard": 0},
            "perturbSeqs": seqs,
        },
    }


class _PeakMemory(threading.Thread):
    """The peak resident set of a process and its descendants, sampled from /proc."""

    def __init__(self, pid: int) -> None:
        super().__init__(daemon=True)
        self.pid = pid
        self.peak_kib = 0
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.wait(0.1):
            self.peak_kib = max(self.peak_kib, sum(_rss_kib(p) for p in _tree(self.pid)))


def _tree(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def _rss_kib(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def run_fleet(specs: list[dict[str, Any]], folder: Path, *, share: bool) -> dict[str, Any]:
    """One ``arcus run`` of the fleet; its figures."""
    paths = []
    for n, spec in enumerate(specs, 1):
        path = folder / f"bot{n}.json"
        path.write_text(json.dumps(spec))
        paths.append(str(path))
    argv = [*ARCUS, "run", *paths, "--out", str(folder), "--json", *([] if share else ["--no-share"])]
    started = time.monotonic()
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    memory = _PeakMemory(process.pid)
    memory.start()
    stdout, stderr = process.communicate(timeout=900)
    memory.done.set()
    if process.returncode != 0:
        raise SystemExit(f"arcus run failed ({process.returncode}): {stderr.strip().splitlines()[-1:]}")
    summary = json.loads(stdout)
    fleet = summary.get("fleet") or _one(summary)  # a fleet of one is a plain run
    recording = read_recording(summary["recording"])
    triggers = [
        m.trigger
        for robot in robots_of(recording)
        for k, m in messages_of(recording, robot)
        if k == "plan/plans" and hasattr(m, "trigger")
    ]
    return {
        "robots": fleet["robots"],
        "at_goal": fleet["at_goal"],
        "tasks": f"{fleet['tasks_reached']}/{fleet['tasks']}",
        "sim_s": fleet["sim_seconds"],
        "sim_per_wall": fleet["sim_seconds"] / fleet["wall_seconds"] if fleet["wall_seconds"] else 0.0,
        "told": triggers.count("fleet-blocked-edge"),
        "hit": triggers.count("blocked-edge"),
        "memory_mib": memory.peak_kib / 1024,
        "wall_s": time.monotonic() - started,
    }


def _one(summary: dict[str, Any]) -> dict[str, Any]:
    """A plain run's summary in a fleet's terms."""
    return {
        "robots": 1,
        "at_goal": int(summary["outcome"] == "at-goal"),
        "tasks_reached": summary["tasks_reached"],
        "tasks": len(summary["tasks"]),
        "sim_seconds": summary["sim_seconds"],
        "wall_seconds": summary["wall_seconds"],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1,2,4,8", help="fleet sizes, comma-separated (default 1,2,4,8)")
    parser.add_argument("--seed", type=int, default=26, help="seed of the generated missions (default 26)")
    parser.add_argument("--out", help="folder for the specs and recordings (default: a temporary one)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    print("| robots | sharing | at-goal | tasks | sim/wall | sim s to finish | replans told by the fleet | replans on "
          "running into it | peak memory MiB | run wall s |")  # fmt: skip
    print("|---:|---|---:|---|---:|---:|---:|---:|---:|---:|")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.out or tmp)
        for size in sizes:
            specs = fleet_specs(size, random.Random(args.seed * 100 + size))
            for share in (True, False):
                if size == 1 and not share:
                    continue  # one robot has no one to tell
                folder = root / f"{size}-{'on' if share else 'off'}"
                folder.mkdir(parents=True, exist_ok=True)
                r = run_fleet(specs, folder, share=share)
                ok = ok and r["at_goal"] == r["robots"]
                print(
                    f"| {r['robots']} | {'on' if share else 'off'} | {r['at_goal']} | {r['tasks']} | "
                    f"{r['sim_per_wall']:.0f}x | {r['sim_s']:.1f} | {r['told']} | {r['hit']} | "
                    f"{r['memory_mib']:.0f} | {r['wall_s']:.1f} |",
                    flush=True,
                )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
