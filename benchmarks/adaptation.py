"""Adaptation under perturbation: reaction and planning times, and a flood of perturbation requests.

Part 1 runs level-c CP1 missions with RoboTest-style perturbations (obstacles on the path, battery drops) end to
end (robot process, daemon, recorder over Zenoh) and reports, over every adaptation the runtime made, the
wall-clock reaction time beyond planning time (problem seen -> new graph running, less planning) and the planning
time, p50 and p99. Target (issue 5): reaction beyond planning p99 under 100 ms, over at least 50 perturbations.

Part 2 floods a running mission's perturbation queryables with 1,000 requests a second for 5 s (every one of them
refused with a cause: a charge above the current one, an obstacle off the map) and checks that every request got
an answer, the daemon and robot stayed alive, and the recording lost nothing (per publisher, recorded messages =
the highest sequence number sent).

    python benchmarks/adaptation.py [--missions 12] [--flood-rate 1000] [--flood-seconds 5]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint
from arcus.runtime.cli.app import RunSummary, run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import MissionSpec, parse_spec
from arcus.runtime.errors import BusError
from arcus.runtime.harness.levels import learned_front, truth_of
from arcus.runtime.logs import configure_logging
from arcus.runtime.messages import EffectReply, Keys, PlaceObstacle, SetBattery, decode
from arcus.runtime.progress import stage, track
from arcus.runtime.settings import ArcusSettings

WAYPOINTS = [f"l{i}" for i in range(1, 13)]
SETTINGS = ArcusSettings()


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))] if ordered else float("nan")


def _mission(rng: random.Random, model: int) -> MissionSpec:
    """A random CP1 mission of 5 targets with two obstacles and a battery drop on every leg."""
    start = rng.choice(WAYPOINTS)
    targets: list[str] = []
    here = start
    while len(targets) < 5:
        nxt = rng.choice(WAYPOINTS)
        if nxt != here:
            targets.append(nxt)
            here = nxt
    seqs = {
        f"Target{k + 1}": [
            {"type": "op_medium", "ratio": round(rng.uniform(0.2, 0.5), 2)},
            {"type": "bp_medium", "ratio": round(rng.uniform(0.3, 0.5), 2)},
            {"type": "op_hard", "ratio": round(rng.uniform(0.5, 0.8), 2)},
        ]
        for k in range(5)
    }
    return parse_spec(
        {
            "test_configuration": {
                "level": "c",
                "start-loc": start,
                "target-locs": targets,
                "power-model": model,
                "discharge-budget": 100,
            },
            "perturbation": {"perturbSeqs": seqs},
        }
    )


def part1(missions: int, out: Path) -> None:
    rng = random.Random(5)
    reaction, planning, perturbations, outcomes = [], [], 0, defaultdict(int)
    for k in track(range(missions), "adaptation: level-c missions"):
        spec = _mission(rng, model=rng.randrange(100))
        truth = truth_of(spec)
        front = learned_front(truth, spec.discharge_budget, seed=k)
        summary = asyncio.run(
            run_mission(spec, cp1.default_map(), truth, SETTINGS, front=front, run_id=f"adapt{k}", out_dir=out)
        )
        outcomes[summary.outcome] += 1
        print(
            f"  mission {k}: {spec.start} -> {' '.join(spec.targets)}, model {spec.power_model}: {summary.outcome}"
            f" {summary.reason[:90]}",
            flush=True,
        )
        perturbations += sum(1 for p in summary.perturbations if p["ok"])
        for a in summary.adaptations:
            if a["trigger"] == "new-mission" or a["reaction_wall_s"] is None:
                continue
            planning.append(a["planning_wall_s"] * 1000)
            reaction.append((a["reaction_wall_s"] - a["planning_wall_s"]) * 1000)
    print(
        f"missions: {missions} level-c CP1 missions, {perturbations} perturbations applied, outcomes {dict(outcomes)}"
    )
    print(f"adaptations after a perturbation: {len(reaction)}\n")
    print("| ms (wall) | p50 | p99 | max |")
    print("|---|---:|---:|---:|")
    for name, values in (("reaction beyond planning", reaction), ("planning", planning)):
        print(f"| {name} | {_percentile(values, 0.5):.1f} | {_percentile(values, 0.99):.1f} | {max(values):.1f} |")
    p99 = _percentile(reaction, 0.99)
    print(f"\nreaction beyond planning p99 {p99:.1f} ms (target < 100 ms over >= 50 perturbations)")


async def _flood(endpoint: str, run: str, rate: int, seconds: float) -> tuple[int, int, dict[str, int], int]:
    keys = Keys(run)
    answered, unanswered, causes = 0, 0, defaultdict(int)
    async with ZenohBus(keys, ZenohSettings(connect=[endpoint])) as bus:
        await asyncio.sleep(0.5)

        async def one(i: int) -> None:
            nonlocal answered, unanswered
            if i % 2:
                key, request = "set_battery", SetBattery(sim_time=0.0, charge_mwh=1e9)
            else:
                key, request = "place_obstacle", PlaceObstacle(sim_time=0.0, x=500.0, y=500.0)
            try:
                sample = await bus.query(keys.key("perturb", key), request, 10.0)
                reply = decode(EffectReply, sample.payload, sample.key)
                answered += 1
                causes[reply.cause or "accepted"] += 1
            except BusError:
                unanswered += 1

        tasks = []
        start = asyncio.get_running_loop().time()
        for i in range(int(rate * seconds)):
            delay = start + i / rate - asyncio.get_running_loop().time()
            if delay > 0:
                await asyncio.sleep(delay)
            tasks.append(asyncio.create_task(one(i)))
        await asyncio.gather(*tasks)
        return len(tasks), answered, dict(causes), unanswered


def part2(rate: int, seconds: float, out: Path) -> None:
    arcus = [sys.executable, "-m", "arcus"]
    endpoint = free_endpoint()
    run = "flood"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    daemon = subprocess.Popen([*arcus, "daemon", "--run", run, "--listen", endpoint], **quiet)  # type: ignore[call-overload]
    robot = subprocess.Popen([*arcus, "sim", "--run", run, "--connect", endpoint, "--rtf", "20"], **quiet)  # type: ignore[call-overload]
    try:
        time.sleep(3.0)
        spec = cp1.default_spec()

        async def both() -> tuple[RunSummary, tuple[int, int, dict[str, int], int]]:
            mission = asyncio.create_task(
                run_mission(
                    spec,
                    cp1.default_map(),
                    truth_of(spec),
                    ArcusSettings(),
                    run_id=run,
                    out_dir=out,
                    attach=ZenohSettings(connect=[endpoint]),
                )
            )
            await asyncio.sleep(1.0)
            flood = await _flood(endpoint, run, rate, seconds)
            return await mission, flood

        with stage(f"adaptation: flooding a running mission, {rate}/s for {seconds:g} s"):
            summary, (sent, answered, causes, unanswered) = asyncio.run(both())
        daemon_alive = daemon.poll() is None and robot.poll() is None
    finally:
        for process in (robot, daemon):
            process.terminate()
            process.wait(15)
    recording = read_recording(summary.recording)
    highest: dict[tuple[str, str], int] = defaultdict(int)
    recorded: dict[tuple[str, str], int] = defaultdict(int)
    for m in recording.messages:
        body = json.loads(m.data)
        key = (m.topic, body.get("source", ""))
        recorded[key] += 1
        highest[key] = max(highest[key], body.get("seq", 0))
    lost = sum(highest[k] - recorded[k] for k in highest)
    print(f"\nflood: {sent} requests at {rate}/s for {seconds:g} s during a running mission")
    print("| sent | answered | unanswered | causes | daemon+robot alive | mission | recorded | lost |")
    print("|---:|---:|---:|---|---|---|---:|---:|")
    print(
        f"| {sent} | {answered} | {unanswered} | {causes} | {daemon_alive} | {summary.outcome} "
        f"| {len(recording.messages)} | {lost} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--missions", type=int, default=12)
    parser.add_argument("--flood-rate", type=int, default=1000)
    parser.add_argument("--flood-seconds", type=float, default=5.0)
    args = parser.parse_args()
    configure_logging(quiet=True)
    with tempfile.TemporaryDirectory() as folder:
        part1(args.missions, Path(folder))
        part2(args.flood_rate, args.flood_seconds, Path(folder))


if __name__ == "__main__":
    main()
