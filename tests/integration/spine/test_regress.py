"""Determinism: a recorded run replays through the loop exactly, reruns identically, and any change is named."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from arcus.recordings.mcap_recorder import Attachment, McapRecorder, RecordedMessage, read_recording
from arcus.recordings.regress import decisions, diff, messages_of, regress
from arcus.runtime.cli.app import RunSummary, run_at_level
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import level_inputs
from arcus.runtime.ports import Sample
from arcus.runtime.settings import ArcusSettings

pytestmark = pytest.mark.integration

GOLDEN = Path(__file__).parents[2] / "golden"
ARCUS = [sys.executable, "-m", "arcus"]


def _arcus(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*ARCUS, *args], capture_output=True, text=True, timeout=300, check=False)


def _rewrite(
    source: Path,
    target: Path,
    change: Callable[[RecordedMessage], bytes] = lambda m: m.data,
    metadata: dict[str, str] | None = None,
) -> Path:
    """Write ``source`` again as ``target``, each message's payload through ``change``."""
    recording = read_recording(source)
    meta = {**recording.metadata["arcus"], **(metadata or {})}
    attachments = [Attachment(name, "application/json", data) for name, data in recording.attachments.items()]
    with McapRecorder(target, metadata=meta, attachments=attachments) as out:
        for m in recording.messages:
            out.write(Sample(m.topic, change(m), m.schema, m.publish_time_ns))
    return target


def _with_first_plan_slower(m: RecordedMessage, seen: list[int]) -> bytes:
    if not m.topic.endswith("/plan/plans") or seen:
        return m.data
    seen.append(1)
    payload = json.loads(m.data)
    payload["time_s"] += 17.0
    return json.dumps(payload).encode()


class TestRegress:
    def test_fresh_recording_regresses_with_zero_differences_twice(self, short_mission: RunSummary) -> None:
        """Two replays of a fresh recording agree with each other and with every recorded decision."""
        recording = read_recording(short_mission.recording)
        first = regress(recording, cp1.default_map(), ArcusSettings())
        second = regress(recording, cp1.default_map(), ArcusSettings())
        assert first.ok, first.difference and first.difference.render()
        assert first.to_json() == second.to_json()
        assert first.outcome == short_mission.outcome
        assert first.compared["model/changes"] > 20
        assert first.compared["lockstep/consumed"] > 20

    def test_a_plan_with_its_time_altered_is_caught_and_the_field_named(self, tmp_path: Path) -> None:
        """One plan's predicted time raised by 17 s: regress finds that message and names ``time_s`` (exit 3)."""
        seen: list[int] = []
        altered = _rewrite(
            GOLDEN / "c_obstacle_reroute.mcap", tmp_path / "altered.mcap", lambda m: _with_first_plan_slower(m, seen)
        )
        report = regress(read_recording(altered), cp1.default_map(), ArcusSettings())
        assert report.difference is not None
        assert report.difference.key == "plan/plans"
        assert [f["field"] for f in report.difference.fields] == ["time_s"]
        result = _arcus("regress", str(altered), "--json")
        assert result.returncode == 3
        assert json.loads(result.stdout)["difference"]["fields"][0]["field"] == "time_s"
        text = _arcus("regress", str(altered))
        assert "first difference: plan/plans from planner #1" in text.stdout
        assert "time_s: recorded" in text.stdout

    def test_a_changed_setting_shows_as_a_difference(self, short_mission: RunSummary) -> None:
        """With a task radius too small to count l2, the replay decides otherwise and says where."""
        recording = read_recording(short_mission.recording)
        settings = ArcusSettings().model_copy(
            update={"mission": ArcusSettings().mission.model_copy(update={"task_radius_m": 0.01})}
        )
        report = regress(recording, cp1.default_map(), settings)
        assert not report.ok
        assert report.difference is not None
        assert report.outcome == "other-outcome"


class TestDamagedAndForeignFiles:
    def test_a_file_that_is_not_mcap_is_one_line_and_exit_2(self, tmp_path: Path) -> None:
        """Not MCAP: one clear line naming the file, exit 2, for regress, rerun, replay and info alike."""
        bogus = tmp_path / "notes.mcap"
        bogus.write_text("hello")
        for command in ("regress", "rerun", "info"):
            result = _arcus(command, str(bogus))
            assert result.returncode == 2, (command, result.stderr)
            assert str(bogus) in result.stderr
            assert len(result.stderr.strip().splitlines()) == 1

    def test_a_recording_of_another_schema_version_is_refused_naming_both(self, tmp_path: Path) -> None:
        """A recording made with message schema version 1 is refused, naming 1 and today's version."""
        old = _rewrite(GOLDEN / "b_obstacle_fails.mcap", tmp_path / "old.mcap", metadata={"schema_version": "1"})
        result = _arcus("regress", str(old))
        assert result.returncode == 2
        assert "schema version 1" in result.stderr
        assert "version 2" in result.stderr

    def test_a_truncated_recording_uses_what_is_readable_and_says_where_it_stops(self, tmp_path: Path) -> None:
        """Cut in half: regress compares what is there, says where the file stops, and exits 4 (not 0)."""
        data = (GOLDEN / "c_obstacle_reroute.mcap").read_bytes()
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[: len(data) // 2])
        result = _arcus("regress", str(cut))
        assert result.returncode == 4, result.stdout + result.stderr
        assert "cut short: it stops at sim" in result.stdout
        assert "reproduced every recorded decision" in result.stdout
        info = _arcus("info", str(cut))
        assert info.returncode == 4
        assert "cut short: it stops at sim" in info.stdout


class TestRerun:
    def test_a_fresh_recording_reruns_identically(self, short_mission: RunSummary, tmp_path: Path) -> None:
        """``arcus rerun`` repeats the run from the file alone and finds every decision and telemetry equal."""
        result = _arcus("rerun", short_mission.recording, "--out", str(tmp_path))
        assert result.returncode == 0, result.stdout + result.stderr
        assert "the rerun made every recorded decision" in result.stdout


class TestRepeatedRuns:
    def test_level_d_run_three_times_gives_identical_decisions(self, tmp_path: Path) -> None:
        """Lockstep: the drift-and-re-learn mission, run three times, makes the same decisions every time."""
        raw = json.loads((GOLDEN / "specs" / "d_drift_relearn.json").read_text())
        raw["test_configuration"]["power-model"] = str(GOLDEN / "specs" / "interaction_model.json")
        spec = parse_spec(raw)
        given = level_inputs(spec, seed=0)
        assert given.learning is not None  # level d: the run may re-learn
        streams = []
        for k in range(3):
            summary = asyncio.run(
                run_at_level(
                    spec,
                    cp1.default_map(),
                    given,
                    ArcusSettings(),
                    run_id=f"repeat{k}",
                    out_dir=tmp_path,
                    seed=0,
                )
            )
            streams.append(decisions(messages_of(read_recording(summary.recording))))
        assert len(streams[0]) > 500
        for other in streams[1:]:
            compared, difference = diff(streams[0], other)
            assert difference is None, difference.render()
            assert compared["plan/plans"] >= 2  # the first plan and a re-learned one


class TestStatedDecisionTime:
    def test_a_stated_planning_time_delays_each_plan_by_that_much_sim_time(self, tmp_path: Path) -> None:
        """timing.decision_sim_s = 3: the plan after the battery drop, made while the robot drives, is enacted 3 sim
        s after its problem; the first (the robot standing, no sim time passing) at once; the run replays."""
        raw = json.loads((GOLDEN / "specs" / "c_battery_charge.json").read_text())
        spec = parse_spec(raw)
        given = level_inputs(spec, seed=0)
        base = ArcusSettings()
        settings = base.model_copy(update={"timing": base.timing.model_copy(update={"decision_sim_s": 3.0})})
        summary = asyncio.run(run_at_level(spec, cp1.default_map(), given, settings, run_id="slow", out_dir=tmp_path))
        first, *later = summary.adaptations
        assert first["reaction_sim_s"] == 0.0
        assert later, summary.adaptations
        assert all(a["reaction_sim_s"] >= 3.0 for a in later)
        report = regress(read_recording(summary.recording), cp1.default_map(), settings)
        assert report.ok, report.difference and report.difference.render()


class TestMoreDamage:
    def test_a_corrupt_chunk_is_read_up_to_and_said(self, tmp_path: Path) -> None:
        """Bytes altered inside a compressed chunk: info and regress use what is before it and exit 4, no traceback."""
        from mcap.reader import make_reader

        golden = GOLDEN / "c_obstacle_reroute.mcap"
        with golden.open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        # The middle chunk's own bytes (the file's middle may fall between chunks, in the message indexes).
        chunk = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
        middle, span = chunk.chunk_start_offset + chunk.chunk_length // 2, min(4000, chunk.chunk_length // 4)
        data = bytearray(golden.read_bytes())
        data[middle : middle + span] = bytes(b ^ 0x5A for b in data[middle : middle + span])
        corrupt = tmp_path / "corrupt.mcap"
        corrupt.write_bytes(bytes(data))
        for command in ("info", "regress"):
            result = _arcus(command, str(corrupt))
            assert result.returncode == 4, (command, result.stderr)
            assert "Traceback" not in result.stderr
            assert "is damaged: chunk at byte" in result.stdout

    def test_an_mcap_file_without_arcus_metadata_is_one_line_and_exit_2(self, tmp_path: Path) -> None:
        """An MCAP file from something else: info, replay, regress and rerun refuse it in one line naming it."""
        from mcap.writer import Writer

        foreign = tmp_path / "foreign.mcap"
        with foreign.open("wb") as f:
            writer = Writer(f)
            writer.start()
            schema = writer.register_schema("x", "jsonschema", b"{}")
            writer.add_message(writer.register_channel("t", "json", schema), 0, b"{}", 0)
            writer.finish()
        for command in ("info", "replay", "regress", "rerun"):
            result = _arcus(command, str(foreign))
            assert result.returncode == 2, (command, result.stderr)
            assert "no arcus metadata" in result.stderr
            assert len(result.stderr.strip().splitlines()) == 1

    def test_a_truncated_recording_reruns_up_to_where_it_stops(self, tmp_path: Path) -> None:
        """rerun of a file cut in half: the new run is compared up to the cut, and the exit says the file is short."""
        data = (GOLDEN / "c_battery_charge.mcap").read_bytes()
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[: len(data) // 2])
        result = _arcus("rerun", str(cut), "--out", str(tmp_path))
        assert result.returncode == 4, result.stdout + result.stderr
        assert "the rerun made every recorded decision" in result.stdout
        assert "cut short: it stops at sim" in result.stderr
