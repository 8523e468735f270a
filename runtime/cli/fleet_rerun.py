"""``arcus rerun`` of a fleet's recording: the whole fleet again, with physics, then each robot's run diffed.

Each robot's spec comes from the recording's metadata (``arcus.specs``), its truth from the spec, its learned front
(and level d's measurements) from the mission start its loop recorded; the fleet is run again in lockstep under a
new run id (the same gate, worlds in agreement and sharing as recorded), and each robot's decisions and consumed
telemetry are diffed against the recorded ones as ``arcus rerun`` does for one robot (``diff_runs``).
"""

from __future__ import annotations

import json
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arcus.recordings.mcap_recorder import Recording, read_recording
from arcus.recordings.regress import Difference, messages_of, robots_of
from arcus.runtime.cli.fleet import FleetSummary, run_fleet
from arcus.runtime.cli.rerun import diff_runs, recorded_start
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.errors import InputError
from arcus.runtime.harness.levels import LevelInputs, truth_of
from arcus.runtime.settings import ArcusSettings

__all__ = ["FleetRerun", "rerun_fleet"]


@dataclass
class FleetRerun:
    """The new fleet run and, per robot, what was compared and the first difference."""

    summary: FleetSummary
    compared: dict[str, dict[str, int]]
    differences: dict[str, Difference | None]

    @property
    def ok(self) -> bool:
        """Whether every robot made every decision it made before (and did the same)."""
        return all(d is None for d in self.differences.values())

    def to_json(self) -> dict[str, Any]:
        """The result as JSON: per robot, as ``arcus rerun`` gives it for one."""
        robots = {}
        for robot, d in self.differences.items():
            robots[robot] = {
                "ok": d is None,
                "outcome": self.summary.robots[robot].outcome,
                "compared": self.compared[robot],
                "difference": None if d is None else {"key": d.key, "seq": d.seq, "sim_time": d.sim_time},
            }
        return {"ok": self.ok, "recording": self.summary.recording, "robots": robots}

    def render(self) -> str:
        """The result for a person to read."""
        lines = [f"rerun      {self.summary.recording} ({self.summary.at_goal} of {len(self.differences)} at-goal)"]
        for robot, d in self.differences.items():
            lines.append(f"== {robot} ({self.summary.robots[robot].outcome})")
            lines += [f"{count:>7}  {key}" for key, count in self.compared[robot].items()]
            lines.append(d.render() if d else "the rerun made every recorded decision")
        return "\n".join(lines)


def _givens(recording: Recording, old: dict[str, list[Any]], source: str) -> tuple[list[Any], list[LevelInputs], int]:
    """Each robot's spec and what its level gave it (the recorded front and measurements), and the seed."""
    meta = recording.metadata.get("arcus", {})
    try:
        raw = json.loads(meta["specs"])
        seed = int(meta.get("seed", "0"))
    except (KeyError, ValueError) as exc:
        raise InputError(source, "metadata.specs", f"missing or malformed: not a fleet's recording ({exc})") from None
    specs, givens = [], []
    for robot, messages in old.items():
        spec = parse_spec(raw[robot], f"{source}: metadata.specs.{robot}")
        front, learning = recorded_start(messages)
        specs.append(spec)
        givens.append(LevelInputs(truth_of(spec, source), front, learning))
    return specs, givens, seed


async def rerun_fleet(
    recording: Recording, env: EnvMap, settings: ArcusSettings, *, out_dir: str | Path | None, tolerance: float = 0.0
) -> FleetRerun:
    """Run the recorded fleet again in lockstep and diff each robot's new run against its recorded one."""
    meta = recording.metadata.get("arcus", {})
    old = {robot: messages_of(recording, robot) for robot in robots_of(recording)}
    specs, givens, seed = _givens(recording, old, meta.get("run_id", "recording"))
    paced = settings.model_copy(update={"sim": settings.sim.model_copy(update={"real_time_factor": 0.0})})
    run_id = f"{meta.get('run_id', 'run')}-rerun-{uuid.uuid4().hex[:4]}"
    summary = await run_fleet(specs, env, givens, paced, run_id=run_id, out_dir=out_dir, seed=seed)
    again = read_recording(summary.recording)
    compared: dict[str, dict[str, int]] = {}
    differences: dict[str, Difference | None] = {}
    for robot, messages in old.items():
        compared[robot], differences[robot] = diff_runs(recording, messages, messages_of(again, robot), tolerance)
    return FleetRerun(summary, compared, differences)
