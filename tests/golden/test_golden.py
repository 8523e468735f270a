"""The golden recordings are regression tests of the whole loop: each replays with no difference, and two rerun.

One case per ``tests/golden/*.mcap``: ``arcus regress`` feeds the recorded inputs through today's loop and every
decision must come out as recorded. Two of them are rerun with the robot in lockstep (``arcus rerun``), the
strongest check: physics, perturbations and decisions again. When behaviour is meant to change, ``make golden``
re-records them (README, "Golden recordings").
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.regress import regress, robots_of
from arcus.runtime.domain import cp1
from arcus.runtime.settings import ArcusSettings, PlannerSettings

pytestmark = pytest.mark.integration

GOLDEN = Path(__file__).parent
RECORDINGS = sorted(GOLDEN.glob("*.mcap"))
ARCUS = [sys.executable, "-m", "arcus"]


def _settings(path: Path) -> ArcusSettings:
    return ArcusSettings.model_validate_json(read_recording(path).metadata["arcus"]["settings"])


def test_there_are_seven_golden_recordings_under_15_mb() -> None:
    """Every scenario the suite relies on is recorded, each under 2 MB and all under 15 MB."""
    names = {p.stem for p in RECORDINGS}
    assert names == {p.stem for p in (GOLDEN / "specs").glob("*.json") if p.stem != "interaction_model"}
    assert "fleet_shared" in names  # the fleet's golden (docs/fleet.md)
    assert all(p.stat().st_size < 2_000_000 for p in RECORDINGS)
    assert sum(p.stat().st_size for p in RECORDINGS) < 15_000_000


@pytest.mark.parametrize("path", RECORDINGS, ids=[p.stem for p in RECORDINGS])
def test_golden_recording_regresses_with_no_difference(path: Path) -> None:
    """Today's loop, fed the recorded inputs, makes every recorded decision, field for field."""
    recording = read_recording(path)
    fleet = len(robots_of(recording)) > 1
    for robot in robots_of(recording):  # a fleet's: every robot's loop
        report = regress(recording, cp1.default_map(), _settings(path), robot_id=robot if fleet else None)
        assert report.ok, f"{robot}: " + (report.difference.render() if report.difference else "")
        assert report.compared["model/changes"] > 50
        done = next(
            m.data for m in recording.messages if m.topic.endswith(f"{robot}/mission/done" if fleet else "mission/done")
        )
        assert report.outcome == json.loads(done)["outcome"]


@pytest.mark.parametrize("path", RECORDINGS, ids=[p.stem for p in RECORDINGS])
def test_every_channel_keeps_its_log_times_in_order_per_publisher(path: Path) -> None:
    """Per key and publisher, in seq order, sim times never go back (model changes carry the model's time)."""
    from arcus.recordings.regress import messages_of

    last: dict[tuple[str, str], float] = {}
    for key, message in sorted(messages_of(read_recording(path)), key=lambda km: (km[1].source, km[1].seq)):
        where = (key, message.source)
        assert message.sim_time >= last.get(where, 0.0), where
        last[where] = message.sim_time


def test_a_changed_energy_margin_fails_the_battery_golden_with_a_readable_diff() -> None:
    """With the energy predictor's margin raised, the battery drop golden no longer replays: the diff names the
    first decision that changed, its fields, and the inputs before it."""
    path = GOLDEN / "c_battery_charge.mcap"
    settings = _settings(path)
    changed = settings.model_copy(
        update={"planner": PlannerSettings(energy_margin=settings.planner.energy_margin + 0.5)}
    )
    report = regress(read_recording(path), cp1.default_map(), changed)
    assert not report.ok
    difference = report.difference
    assert difference is not None
    text = difference.render()
    assert text.startswith("first difference: ")
    assert difference.fields
    assert all({"field", "recorded", "now"} <= set(f) for f in difference.fields)
    assert difference.context, "the inputs before the difference are listed"
    assert f"at sim {difference.sim_time:.3f} s" in text


@pytest.mark.parametrize("name", ["c_obstacle_reroute", "c_battery_charge"])
def test_golden_recording_reruns_identically_with_the_robot(name: str, tmp_path: Path) -> None:
    """``arcus rerun``: the spec, seed, settings and models from the file, the robot in lockstep again, and the new
    run's decisions and telemetry equal the recorded ones (exit 0)."""
    result = subprocess.run(
        [*ARCUS, "rerun", str(GOLDEN / f"{name}.mcap"), "--out", str(tmp_path), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report["ok"]
    assert report["compared"]["plan/plans"] >= 2
    assert report["compared"]["sim/pose"] > 100
    assert Path(report["recording"]).exists()
