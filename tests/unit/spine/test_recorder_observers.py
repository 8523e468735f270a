"""McapRecorder's edges: observers see what is written, a failing one is dropped, a bad pose derives nothing."""

from __future__ import annotations

from pathlib import Path

from arcus.recordings.mcap_recorder import McapRecorder, read_recording
from arcus.recordings.view import ViewDeriver
from arcus.runtime.messages import Pose
from arcus.runtime.ports import Sample

KEY = "arcus/r/bot/sim/pose"


class _Seen:
    def __init__(self) -> None:
        self.topics: list[str] = []
        self.closed = False

    def open(self) -> None:
        pass

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        self.topics.append(topic)

    def close(self) -> None:
        self.closed = True


class _Broken(_Seen):
    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        raise RuntimeError("viewer went away")


def _pose(t: float) -> Sample:
    return Sample(KEY, Pose.at(t, t, 0.0, 0.0, 1.0, source="robot").to_bytes(), Pose.SCHEMA, 0)


class TestObservers:
    def test_observers_see_samples_and_derived_messages(self, tmp_path: Path) -> None:
        """An observer gets each pose and its transform (and the track), and is closed with the recorder."""
        seen = _Seen()
        with McapRecorder(tmp_path / "r.mcap", metadata={}, observers=[seen]) as recorder:
            recorder.write(_pose(0.5))
        assert seen.topics == [KEY, "arcus/r/bot/view/tf", "arcus/r/bot/view/track"]
        assert seen.closed

    def test_a_failing_observer_is_dropped_and_the_recording_goes_on(self, tmp_path: Path) -> None:
        """An observer that raises stops getting messages; the file still holds every sample."""
        broken, seen = _Broken(), _Seen()
        with McapRecorder(tmp_path / "r.mcap", metadata={}, observers=[broken, seen]) as recorder:
            for t in (0.1, 0.2, 0.3):
                recorder.write(_pose(t))
        assert seen.topics.count(KEY) == 3
        assert read_recording(tmp_path / "r.mcap").topics()[KEY] == 3


class TestDerivation:
    def test_a_bus_that_carries_the_view_stops_the_deriving(self) -> None:
        """Once view/* samples come from the bus (a replay of a recording), poses derive no second copy of them."""
        from arcus.recordings.view import ViewDeriver

        view = ViewDeriver()
        assert [s.key for s in view.derive(_pose(0.5))] == ["arcus/r/bot/view/tf", "arcus/r/bot/view/track"]
        replayed = Sample("arcus/r/bot/view/tf", b'{"sim_time": 1.0}', "foxglove.FrameTransform", 0)
        assert view.derive(replayed) == []
        assert view.derive(_pose(7.0)) == []  # 6.5 s on: a transform and a track would be due
        assert view.finish(0) == []

    def test_a_malformed_pose_is_recorded_and_derives_nothing(self, tmp_path: Path) -> None:
        """A pose payload that does not validate is written as it came, with no transform after it."""
        with McapRecorder(tmp_path / "r.mcap", metadata={}) as recorder:
            recorder.write(Sample(KEY, b'{"sim_time": 1.0, "pose": "nowhere"}', Pose.SCHEMA, 0))
        assert read_recording(tmp_path / "r.mcap").topics() == {KEY: 1}


class TestTopics:
    """A file's topics leave out the run's prefix, so one Foxglove layout fits every recording."""

    def test_topics_leave_out_the_run_and_robot(self, tmp_path: Path) -> None:
        """The channel of arcus/r/bot/sim/pose is /sim/pose in the file and for observers; reading gives the key."""
        seen = _Seen()
        with McapRecorder(tmp_path / "r.mcap", metadata={"run_id": "r", "robot": "bot"}, observers=[seen]) as rec:
            rec.write(_pose(0.5))
            rec.write(Sample("arcus/r/other/sim/pose", b'{"sim_time": 0.5}', "", 0))
        assert seen.topics[:3] == ["/sim/pose", "/view/tf", "/view/track"]
        recording = read_recording(tmp_path / "r.mcap")
        assert set(recording.topics()) == {
            KEY,
            "arcus/r/bot/view/tf",
            "arcus/r/bot/view/track",
            "arcus/r/other/sim/pose",
        }
        assert recording.channels() == {
            "arcus/r/other/sim/pose": 1,  # another robot's key keeps its whole name
            "/sim/pose": 1,
            "/view/tf": 1,
            "/view/track": 1,
        }
        from arcus.recordings.info import describe

        assert set(describe(recording)["channels"]) == set(recording.channels())  # arcus info shows file topics

    def test_files_that_name_topics_by_key_read_the_same(self, tmp_path: Path) -> None:
        """A recording made before topics dropped the prefix (topic = key) reads back with the same keys."""
        from mcap.writer import Writer

        with (tmp_path / "old.mcap").open("wb") as stream:
            writer = Writer(stream)
            writer.start()
            writer.add_metadata("arcus", {"run_id": "r", "robot": "bot"})
            schema = writer.register_schema(name="foxglove.PoseInFrame", encoding="jsonschema", data=b"{}")
            channel = writer.register_channel(topic=KEY, message_encoding="json", schema_id=schema)
            writer.add_message(channel, log_time=1, data=_pose(0.5).payload, publish_time=1)
            writer.finish()
        recording = read_recording(tmp_path / "old.mcap")
        assert recording.topics() == {KEY: 1}
        assert recording.channels() == {KEY: 1}


class _BreakingView(ViewDeriver):
    """A view whose code raises on the 3rd pose: what a bad message that trips the derived view looks like."""

    def __init__(self) -> None:
        super().__init__(tf_period_s=0.0)
        self.poses = 0

    def derive(self, sample: Sample) -> list[Sample]:
        self.poses += sample.key == KEY
        if self.poses == 3:
            raise ZeroDivisionError("float division by zero")
        return super().derive(sample)


class TestAViewThatFails:
    def test_the_recording_goes_on_without_that_derived_output(self, tmp_path: Path) -> None:
        """The view raises on the 3rd of 6 poses: all 6 poses are recorded, transforms for the other 5, the file
        finished; one warning names the key, the source and the error."""
        from structlog.testing import capture_logs

        with capture_logs() as lines, McapRecorder(tmp_path / "r.mcap", metadata={}, views=_BreakingView()) as r:
            for t in range(6):
                r.write(_pose(float(t)))
        recording = read_recording(tmp_path / "r.mcap")
        assert recording.complete
        topics = recording.topics()
        assert topics[KEY] == 6
        assert topics["arcus/r/bot/view/tf"] == 5
        assert topics["arcus/r/bot/view/track"] >= 2  # the first, and the last at the end: the view went on
        failed = [line for line in lines if line["event"] == "view_failed"]
        assert [(f["key"], f["source"], f["error"]) for f in failed] == [
            (KEY, "robot", "ZeroDivisionError: float division by zero")
        ]


class TestDerivedTime:
    def test_a_transform_is_stamped_with_the_poses_sim_time_not_its_claimed_timestamp(self) -> None:
        """A pose whose timestamp claims 10^30 s (an int, so it passes the finite-number check) at sim time 2.5 s: its
        transform says 2.5 s, what a viewer can show."""
        import json

        from arcus.runtime.messages import Time

        doc = json.loads(_pose(2.5).payload)
        doc["timestamp"] = {"sec": 10**30, "nsec": 0}
        bad = Sample(KEY, json.dumps(doc).encode(), Pose.SCHEMA, 0)
        (tf, _track) = ViewDeriver().derive(bad)
        assert json.loads(tf.payload)["timestamp"] == Time.of(2.5).model_dump()


class TestWriteFailure:
    """The disk fills in the middle of one write (a timed flush between a pose and what it derives)."""

    def test_a_flush_that_fails_mid_write_stops_the_recording_not_the_run(self, tmp_path: Path, monkeypatch) -> None:
        """The sample's derived messages and queued logs are not written on with no writer (the AssertionError CI
        saw once): the failure is said once, later samples are counted and dropped, close still succeeds."""
        import errno

        import arcus.recordings.mcap_recorder as module

        recorder = McapRecorder(tmp_path / "r.mcap", metadata={})
        recorder.open()
        recorder.write(_pose(0.1))
        assert recorder._writer is not None

        def full() -> None:
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(module, "_FLUSH_EVERY_S", 0.0)
        monkeypatch.setattr(recorder._writer, "flush", full)
        recorder.log("arcus/r/bot/log/daemon", 2, "one", "test")
        recorder.log("arcus/r/bot/log/daemon", 2, "two", "test")
        recorder.write(_pose(0.6))  # logs, the pose, its transform and track: the first flush fails
        assert recorder.failure == f"cannot write {tmp_path / 'r.mcap'}: No space left on device"
        recorder.write(_pose(0.7))
        assert recorder.dropped == 1
        recorder.close()
