"""How fast ``arcus regress`` replays a recording through the loop (issue 11: at least 300x real time).

Records one level-c mission of more than ten sim minutes (``benchmarks/specs/robo8_mixed.json``: 8 targets,
obstacles and battery drops), then times ``arcus regress`` on it ``--repeats`` times, in process: reading the MCAP
file, the replay through the loop and the diff of every decision, from the file's path to the report.

    python benchmarks/replay.py [--repeats 5] [--recording RUN.mcap]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from determinism import run_spec  # the script folder is on sys.path

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.regress import regress
from arcus.runtime.domain import cp1
from arcus.runtime.logs import configure_logging
from arcus.runtime.progress import stage, track
from arcus.runtime.settings import ArcusSettings

SPEC = Path(__file__).parent / "specs" / "robo8_mixed.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--recording", help="an existing recording to time instead of a fresh level-c mission")
    args = parser.parse_args()
    configure_logging(quiet=True)
    with tempfile.TemporaryDirectory() as out:
        if args.recording:
            path = Path(args.recording)
        else:
            with stage("replay: recording a level c mission"):
                summary = run_spec(json.loads(SPEC.read_text()), "c", out, "replay-bench", ArcusSettings())
            path = Path(summary.recording)
        rows = []
        for _ in track(range(args.repeats), "replay: regressing the recording"):
            started = time.perf_counter()
            recording = read_recording(path)
            settings = ArcusSettings.model_validate_json(recording.metadata["arcus"]["settings"])
            report = regress(recording, cp1.default_map(), settings)
            wall = time.perf_counter() - started
            sim = max(m.log_time_ns for m in recording.messages) / 1e9
            rows.append((sim, len(recording.messages), sum(report.compared.values()), wall, report.ok))
        print(f"recording: {path.name}, {path.stat().st_size / 1e6:.1f} MB")
    print("| run | sim s | messages | decisions compared | wall s | sim/wall | reproduced |")
    print("|---:|---:|---:|---:|---:|---:|---|")
    for k, (sim, messages, compared, wall, ok) in enumerate(rows, 1):
        same = "yes" if ok else "no"
        print(f"| {k} | {sim:.1f} | {messages} | {compared} | {wall:.2f} | {sim / wall:.0f}x | {same} |")
    ratio = statistics.median(r[0] / r[3] for r in rows)
    print(f"\nmedian {ratio:.0f}x real time (target: >= 300x)")


if __name__ == "__main__":
    main()
