"""``arcus rerun``: the whole closed loop again, with physics, from what a recording holds; then the two runs diffed.

The spec, seed and settings come from the recording's metadata, the true power and speed models from its
attachments, the learned front (and level d's measurements) from the mission start the loop recorded on
``loop/inputs``; the perturbations follow from the spec, or, for a run an external harness perturbed over REST
(``arcus serve-cp1``), are the recorded ones, each re-applied at the lockstep tick and round it landed at. The run is
repeated in lockstep, as fast as it can go (a recorded ``--rtf`` paced the wall clock only), under a new run id, and
its decisions (the loop's and the harness's) are diffed against the recorded ones as ``arcus regress`` does; the
robot's telemetry is compared within the stated tolerance.
"""

from __future__ import annotations

import json
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arcus.recordings.mcap_recorder import Recording, read_recording
from arcus.recordings.regress import Difference, before_cut, consumed_upto, decisions, diff, emitted, messages_of
from arcus.robot_sim import COMPONENT as ROBOT
from arcus.runtime.cli.app import RunSummary, run_mission
from arcus.runtime.cp1ta.gate import RecordedGate, recorded_requests
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.errors import InputError
from arcus.runtime.harness.levels import Truth
from arcus.runtime.loop.dataflow import TELEMETRY
from arcus.runtime.messages import LoopInput
from arcus.runtime.settings import ArcusSettings

__all__ = ["RerunResult", "diff_runs", "recorded_start", "rerun", "settled", "telemetry"]


@dataclass
class RerunResult:
    """The new run, what was compared, and the first difference of decisions or of telemetry."""

    summary: RunSummary
    compared: dict[str, int]
    difference: Difference | None

    @property
    def ok(self) -> bool:
        """Whether the new run made every decision the recorded one made (and the robot did the same)."""
        return self.difference is None

    def to_json(self) -> dict[str, Any]:
        """The result as JSON."""
        d = self.difference
        return {
            "ok": self.ok,
            "recording": self.summary.recording,
            "outcome": self.summary.outcome,
            "compared": self.compared,
            "difference": None
            if d is None
            else {"key": d.key, "source": d.source, "seq": d.seq, "sim_time": d.sim_time, "fields": d.fields},
        }

    def render(self) -> str:
        """The result for a person to read."""
        lines = [f"rerun      {self.summary.recording} ({self.summary.outcome})"]
        lines += [f"{count:>7}  {key}" for key, count in self.compared.items()]
        lines.append(self.difference.render() if self.difference else "the rerun made every recorded decision")
        return "\n".join(lines)


def _inputs_of(recording: Recording, source: str) -> tuple[Any, Truth, int]:
    meta = recording.metadata.get("arcus", {})
    try:
        spec = parse_spec(json.loads(meta["spec"]), f"{source}: metadata.spec")
        seed = int(meta.get("seed", "0"))
        truth = Truth(
            PolynomialModel.from_json(json.loads(recording.attachments["power_model.json"]), "power_model.json"),
            PolynomialModel.from_json(json.loads(recording.attachments["speed_model.json"]), "speed_model.json"),
        )
    except KeyError as exc:
        raise InputError(source, str(exc.args[0]), "missing: not a complete arcus run recording") from None
    return spec, truth, seed


def recorded_start(messages: list[Any]) -> tuple[list[Any], Any]:
    """The learned front and level d's measurements the loop's first mission start recorded (none: [], None)."""
    starts = [m.start for k, m in messages if k == "loop/inputs" and isinstance(m, LoopInput) and m.start]
    return (list(starts[0].front), starts[0].learning) if starts else ([], None)


async def rerun(
    recording: Recording, env: EnvMap, settings: ArcusSettings, *, out_dir: str | Path | None, tolerance: float = 0.0
) -> RerunResult:
    """Run the recorded run again in lockstep and diff the new recording against ``recording``."""
    meta = recording.metadata.get("arcus", {})
    spec, truth, seed = _inputs_of(recording, meta.get("run_id", "recording"))
    lockstep = settings.model_copy(
        update={
            "timing": settings.timing.model_copy(update={"mode": "lockstep"}),
            "sim": settings.sim.model_copy(update={"real_time_factor": 0.0}),
        }
    )
    run_id = f"{meta.get('run_id', 'run')}-rerun-{uuid.uuid4().hex[:4]}"
    old = messages_of(recording)
    front, learning = recorded_start(old)
    requests = recorded_requests(old)
    factory = None
    if requests:  # an external harness perturbed it (arcus serve-cp1): the same requests at the same ticks

        def factory(bus: Any, lockstep: bool) -> RecordedGate:
            return RecordedGate(bus, lockstep, requests)

    summary = await run_mission(
        spec,
        env,
        truth,
        lockstep,
        front=front,
        learning=learning,
        run_id=run_id,
        out_dir=out_dir,
        seed=seed,
        harness_factory=factory,
    )
    new = messages_of(read_recording(summary.recording))
    compared, difference = diff_runs(recording, old, new, tolerance)
    return RerunResult(summary, compared, difference)


def diff_runs(
    recording: Recording, old: list[Any], new: list[Any], tolerance: float
) -> tuple[dict[str, int], Difference | None]:
    """What was compared of two runs' messages (decisions, and the robot's consumed telemetry within the stated
    tolerance) and the earliest difference; a recording cut short is compared up to where it stops, as regress
    does."""
    compared, difference = diff(
        before_cut(recording, old, settled(old)), before_cut(recording, old, settled(new)), tolerance
    )
    telemetry_compared, telemetry_difference = diff(
        before_cut(recording, old, telemetry(old)), before_cut(recording, old, telemetry(new)), max(tolerance, 1e-9)
    )
    for key, count in telemetry_compared.items():
        compared[key] = count
    if difference is None or (telemetry_difference is not None and telemetry_difference.sim_time < difference.sim_time):
        difference = telemetry_difference or difference
    return dict(sorted(compared.items())), difference


def _ended_at(messages: list[Any]) -> float:
    return min((m.sim_time for k, m in messages if k == "mission/done"), default=float("inf"))


def settled(messages: list[Any]) -> list[Any]:
    """The decisions, less the lockstep markers once the mission has ended (shutdown cuts them anywhere)."""
    end = _ended_at(messages)
    return [e for e in decisions(messages) if not (e.key.startswith("lockstep/") and e.sim_time >= end)]


def telemetry(messages: list[Any]) -> list[Any]:
    """The robot's messages the daemon consumed (what it published as it was being stopped may be cut anywhere)."""
    robot = sorted(((k, m) for k, m in messages if k in TELEMETRY and m.source == ROBOT), key=lambda km: km[1].seq)
    return [emitted(k, m) for k, m in robot[: consumed_upto(messages, robot)]]
