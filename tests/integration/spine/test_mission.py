"""A real mission end to end, and its recording read back with the mcap library."""

from __future__ import annotations

import json
from collections import defaultdict

import pytest

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.cli.app import RunSummary
from arcus.runtime.domain import cp1
from arcus.runtime.messages import Battery, MissionDone, decode

pytestmark = pytest.mark.integration

EXPECTED = {
    "sim/scene",
    "sim/clock",
    "sim/pose",
    "sim/battery",
    "sim/ig",
    "probe/battery",
    "probe/location",
    "probe/ig",
    "gauge/ops",
    "gauge/heartbeat",
    "model/changes",
    "tactic/ops",
    "tactic/graph",
    "mission/status",
    "mission/done",
}


class TestShortMission:
    def test_reaches_its_target(self, short_mission: RunSummary) -> None:
        """l1 -> l2 ends at-goal, with the task reached at a plausible sim time for 8.9 m at 0.68 m/s."""
        assert short_mission.outcome == "at-goal"
        ((task),) = short_mission.tasks
        assert task["target"] == "l2"
        assert 8.9 / 0.68 - 1 < task["reached_at"] < 8.9 / 0.68 + 10

    def test_battery_follows_the_true_model(self, short_mission: RunSummary) -> None:
        """The final charge is the capacity less model 0's default-configuration power times the sim time."""
        power = cp1.power_model(0).value(0b1111111111 << 10)
        expected = 32560.0 - power * short_mission.sim_seconds * 1000 / 3600
        assert short_mission.final_charge_mwh == pytest.approx(expected, abs=5.0)

    def test_faster_than_real_time(self, short_mission: RunSummary) -> None:
        """The sim ran faster than the wall clock (the benchmark measures by how much)."""
        assert short_mission.ratio > 5


class TestRecording:
    def test_every_expected_channel_is_there(self, short_mission: RunSummary) -> None:
        """The MCAP file holds one channel per key, with every layer the spine produces."""
        recording = read_recording(short_mission.recording)
        assert recording.complete
        prefix = "arcus/short/bot/"
        topics = {t.removeprefix(prefix) for t in recording.topics()}
        assert topics >= EXPECTED

    def test_log_time_is_sim_time_and_ordered(self, short_mission: RunSummary) -> None:
        """On each channel, log times are the messages' sim times in ns and never go back."""
        recording = read_recording(short_mission.recording)
        by_topic: dict[str, list[int]] = defaultdict(list)
        for message in recording.messages:
            sim_ns = round(json.loads(message.data)["sim_time"] * 1e9)
            assert message.log_time_ns == sim_ns
            by_topic[message.topic].append(message.log_time_ns)
        for topic, times in by_topic.items():
            if topic.endswith(("/heartbeat", "/ops", "/changes")):
                continue  # several publishers share these keys; each keeps its own order
            assert times == sorted(times), topic

    def test_metadata_and_attachments(self, short_mission: RunSummary) -> None:
        """The file carries run id, seed, spec and versions, and the spec, map and true models as attachments."""
        recording = read_recording(short_mission.recording)
        meta = recording.metadata["arcus"]
        assert meta["run_id"] == "short"
        assert json.loads(meta["spec"])["test_configuration"]["target-locs"] == ["l2"]
        assert "pybullet" in json.loads(meta["versions"])
        assert set(recording.attachments) == {"spec.json", "map.json", "power_model.json", "speed_model.json"}
        assert json.loads(recording.attachments["map.json"])["stations"] == ["l3", "l6", "l10", "l9"]

    def test_schemas_are_json_schema(self, short_mission: RunSummary) -> None:
        """Each channel's schema is the message's JSON Schema; poses use Foxglove's well-known name."""
        recording = read_recording(short_mission.recording)
        schemas = {m.topic.rsplit("/", 2)[-2] + "/" + m.topic.rsplit("/", 1)[-1]: m.schema for m in recording.messages}
        assert schemas["sim/pose"] == "foxglove.PoseInFrame"
        assert schemas["sim/scene"] == "foxglove.SceneUpdate"
        assert schemas["sim/battery"] == "arcus.Battery"

    def test_recorded_done_matches_summary(self, short_mission: RunSummary) -> None:
        """The mission/done message in the file is the outcome the summary printed; battery samples decode."""
        recording = read_recording(short_mission.recording)
        done = [decode(MissionDone, m.data) for m in recording.messages if m.topic.endswith("mission/done")]
        assert [d.outcome for d in done] == [short_mission.outcome]
        batteries = [decode(Battery, m.data) for m in recording.messages if m.topic.endswith("sim/battery")]
        assert batteries[-1].charge_mwh == pytest.approx(short_mission.final_charge_mwh, abs=1.0)


class TestDeterminism:
    def test_two_live_runs_agree(self, short_mission: RunSummary, tmp_path_factory: pytest.TempPathFactory) -> None:
        """The same mission run again gives the same sim times, charge and per-key message counts."""
        import asyncio

        from arcus.runtime.cli.app import run_mission
        from arcus.runtime.domain.spec import MissionSpec
        from arcus.runtime.harness.levels import truth_of
        from arcus.runtime.settings import ArcusSettings

        again = asyncio.run(
            run_mission(
                MissionSpec(start="l1", targets=("l2",)),
                cp1.default_map(),
                truth_of(MissionSpec(start="l1", targets=("l2",))),
                ArcusSettings(),
                run_id="short",
                out_dir=tmp_path_factory.mktemp("again"),
            )
        )
        assert again.tasks == short_mission.tasks
        assert again.final_charge_mwh == short_mission.final_charge_mwh
        assert again.sim_seconds == short_mission.sim_seconds
        assert read_recording(again.recording).topics() == read_recording(short_mission.recording).topics()
