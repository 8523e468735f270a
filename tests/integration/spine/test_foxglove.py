"""A fresh recording opens in Foxglove: self-contained schema documents, official ones for Foxglove's names, every
message valid against its channel's schema, the robot's transform, body and track, and the run's log lines."""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from collections import defaultdict
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
from foxglove_viewer import ViewerError, forbidden_keywords, viewer_datatypes
from jsonschema import Draft202012Validator
from one_config import default_config_front

from arcus.recordings.mcap_recorder import Recording, read_recording
from arcus.recordings.schemas import FOXGLOVE_SCHEMAS, channel_schema, flatten, foxglove_schema
from arcus.runtime.cli.app import RunSummary
from arcus.runtime.messages import FrameTransform, Pose, PoseTrack, decode
from arcus.runtime.messages.codec import _ALL

pytestmark = pytest.mark.integration

PREFIX = "arcus/short/bot/"


@pytest.fixture(scope="module")
def recording(short_mission: RunSummary) -> Recording:
    """The short mission's recording, read back with the mcap library."""
    return read_recording(short_mission.recording)


@pytest.fixture(scope="module")
def adaptive_recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """A level c run with an obstacle and a battery drop: problems, plans, perturbations, tactic outcomes recorded."""
    import asyncio

    from arcus.runtime.cli.app import run_mission
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.spec import parse_spec
    from arcus.runtime.harness.levels import truth_of
    from arcus.runtime.settings import ArcusSettings

    raw = {
        "test_configuration": {"level": "c", "start-loc": "l1", "target-locs": ["l4"], "power-model": 0},
        "perturbation": {
            "perturbSeqs": {"Target1": [{"type": "op_easy", "ratio": 0.5}, {"type": "bp_easy", "ratio": 0.2}]}
        },
    }
    spec = parse_spec(raw, "adaptive")
    truth = truth_of(spec)
    front = default_config_front(truth)
    out = tmp_path_factory.mktemp("adaptive")
    summary = asyncio.run(
        run_mission(spec, cp1.default_map(), truth, ArcusSettings(), front=front, run_id="adaptive", out_dir=out)
    )
    return read_recording(summary.recording)


def _an_outcome() -> dict[str, Any]:
    from arcus.runtime.messages import TacticOutcome

    return json.loads(TacticOutcome(sim_time=1.0, tactic="charge", graph_id="g1", outcome="done").model_dump_json())


def _by_topic(recording: Recording) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for message in recording.messages:
        out[message.topic.removeprefix(PREFIX)].append(json.loads(message.data))
    return out


class TestSchemaDocuments:
    def test_every_arcus_message_flattens_for_the_viewers(self) -> None:
        """Each message class's schema document has no $ref/$defs/anyOf and the viewers' reader accepts it."""
        for cls in set(_ALL):
            document = json.loads(channel_schema(cls.SCHEMA))
            assert list(forbidden_keywords(document)) == [], cls.SCHEMA
            viewer_datatypes(document, cls.SCHEMA)

    def test_the_reader_refuses_what_pydantic_writes(self) -> None:
        """The reader is as strict as the viewers: pydantic's own document for a mission status is refused."""
        from arcus.runtime.messages import MissionStatus

        with pytest.raises(ViewerError, match="Unsupported type None for array item tasks"):
            viewer_datatypes(MissionStatus.model_json_schema(), "arcus.MissionStatus")

    def test_optional_fields_are_json_schema_nulls_the_viewers_pass_by(self) -> None:
        """``float | None`` becomes ``["number", "null"]`` under its exact name in ``patternProperties`` (standard
        validators apply it, the viewers' reader skips it); a discriminated union one object with an enum tag."""
        from arcus.runtime.messages import ModelChange, TacticOutcome

        outcome = flatten(TacticOutcome.model_json_schema(mode="serialization"))
        assert "reaction_sim_s" not in outcome["properties"]
        assert outcome["patternProperties"]["^reaction_sim_s$"]["type"] == ["number", "null"]
        validator = Draft202012Validator(outcome)
        assert not validator.is_valid({**_an_outcome(), "reaction_sim_s": "soon"})
        assert validator.is_valid({**_an_outcome(), "reaction_sim_s": None})
        assert "nullable" not in json.dumps(outcome)
        operation = flatten(ModelChange.model_json_schema(mode="serialization"))["properties"]["operation"]
        assert operation["type"] == "object"
        assert "set-charge" in operation["properties"]["op"]["enum"]
        assert operation["required"] == ["op"]

    def test_foxglove_documents_are_the_official_copies(self) -> None:
        """The shipped Foxglove documents hash as their provenance table says (README beside them)."""
        folder = resources.files("arcus.runtime").joinpath("data", "foxglove")
        table = dict(re.findall(r"\| (\w+)\.json \| ([0-9a-f]{64}) \|", folder.joinpath("README.md").read_text()))
        assert sorted(f"foxglove.{name}" for name in table) == sorted(FOXGLOVE_SCHEMAS)
        for name, digest in table.items():
            assert hashlib.sha256(folder.joinpath(f"{name}.json").read_bytes()).hexdigest() == digest, name


class TestRecordedChannels:
    def test_every_channel_schema_is_self_contained(self, recording: Recording) -> None:
        """Every schema in the file loads in a reader without $ref support; every property has a type."""
        names = {m.schema for m in recording.messages}
        assert names <= set(recording.schemas)
        for name in names:
            document = json.loads(recording.schemas[name])
            assert list(forbidden_keywords(document)) == [], name
            viewer_datatypes(document, name)

    def test_foxglove_channels_carry_the_official_documents(self, recording: Recording) -> None:
        """sim/pose, sim/scan, sim/scene, the log, transform and track channels carry Foxglove's own documents."""
        schemas = {m.topic.removeprefix(PREFIX): m.schema for m in recording.messages}
        expected = {
            "sim/pose": "foxglove.PoseInFrame",
            "sim/scene": "foxglove.SceneUpdate",
            "view/tf": "foxglove.FrameTransform",
            "view/track": "foxglove.PosesInFrame",
            "log/daemon": "foxglove.Log",
        }
        assert {topic: schemas.get(topic) for topic in expected} == expected
        for name in {n for n in schemas.values() if n.startswith("foxglove.")}:
            assert json.loads(recording.schemas[name]) == foxglove_schema(name)

    def test_every_message_validates_against_its_channel_schema(self, recording: Recording) -> None:
        """Each recorded message is valid JSON Schema 2020-12 against the document of its channel."""
        validators = {name: Draft202012Validator(json.loads(doc)) for name, doc in recording.schemas.items()}
        checked: dict[str, int] = defaultdict(int)
        for message in recording.messages:
            errors = list(validators[message.schema].iter_errors(json.loads(message.data)))
            assert not errors, (message.topic, errors[0].message, list(errors[0].absolute_path))
            checked[message.schema] += 1
        assert {"foxglove.PoseInFrame", "foxglove.SceneUpdate", "arcus.ModelChange", "arcus.MissionDone"} <= set(
            checked
        )

    def test_an_adaptive_run_validates_too(self, adaptive_recording: Recording) -> None:
        """Problems, plans, perturbations (nullable fields) and tactic outcomes validate against their documents."""
        validators = {name: Draft202012Validator(json.loads(doc)) for name, doc in adaptive_recording.schemas.items()}
        for name, document in adaptive_recording.schemas.items():
            viewer_datatypes(json.loads(document), name)
        per_topic: dict[str, int] = defaultdict(int)
        for message in adaptive_recording.messages:
            per_topic[message.topic] += 1
            if per_topic[message.topic] > 100:
                continue  # the short mission checks every message; here the kinds a level c run adds matter
            errors = list(validators[message.schema].iter_errors(json.loads(message.data)))
            assert not errors, (message.topic, errors[0].message, list(errors[0].absolute_path))
        names = {m.schema for m in adaptive_recording.messages}
        assert {"arcus.Problem", "arcus.Plan", "arcus.Perturbed", "arcus.TacticOutcome"} <= names


class TestRobotInView:
    def test_transforms_follow_the_poses(self, recording: Recording) -> None:
        """view/tf moves base_link in map to the pose of its sim time (to the mm), about twice a sim second."""
        topics = _by_topic(recording)
        poses = {p["sim_time"]: Pose.model_validate(p) for p in topics["sim/pose"]}
        transforms = [FrameTransform.model_validate(t) for t in topics["view/tf"]]
        assert len(transforms) > 10
        for tf in transforms:
            pose = poses[tf.sim_time]
            assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "base_link")
            assert (tf.translation.x, tf.translation.y) == (round(pose.x, 3), round(pose.y, 3))
            assert tf.rotation.z == pytest.approx(pose.pose.orientation.z, abs=1e-4)
        gaps = [b.sim_time - a.sim_time for a, b in itertools.pairwise(transforms)]
        assert max(gaps) <= 0.6 + 1e-9  # every 0.5 s, on the 0.1 s grid of poses

    def test_the_scene_draws_the_robot_in_its_frame(self, recording: Recording) -> None:
        """The scene holds a frame-locked robot entity in base_link with a body and wheels."""
        (scene,) = _by_topic(recording)["sim/scene"]
        robot = next(e for e in scene["entities"] if e["id"] == "robot")
        assert robot["frame_id"] == "base_link"
        assert robot["frame_locked"] is True
        assert len(robot["cubes"]) == 1
        assert len(robot["cylinders"]) == 4

    def test_the_track_ends_where_the_robot_stopped(self, recording: Recording) -> None:
        """The last view/track message runs from the first recorded pose to the last one."""
        topics = _by_topic(recording)
        tracks = [PoseTrack.model_validate(t) for t in topics["view/track"]]
        first, last = Pose.model_validate(topics["sim/pose"][0]), Pose.model_validate(topics["sim/pose"][-1])
        assert tracks
        path = tracks[-1].poses
        assert (path[0].position.x, path[0].position.y) == (round(first.x, 3), round(first.y, 3))
        assert (path[-1].position.x, path[-1].position.y) == (round(last.x, 3), round(last.y, 3))
        assert [t.sim_time for t in tracks] == sorted(t.sim_time for t in tracks)


class TestRunLog:
    def test_daemon_events_reach_the_log_channel(self, recording: Recording) -> None:
        """mission_started, logged by the executor, is on log/daemon as a foxglove.Log at info level."""
        logs = [decode_log(m) for m in _by_topic(recording)["log/daemon"]]
        started = [entry for entry in logs if entry["message"].startswith("mission_started")]
        assert started
        assert started[0]["level"] == 2
        assert started[0]["name"] == "executor"

    def test_robot_events_reach_the_log_channel(self, recording: Recording) -> None:
        """robot_ready, logged by the robot process, is on log/daemon too, named robot_sim, at info level."""
        logs = [decode_log(m) for m in _by_topic(recording)["log/daemon"]]
        ready = [entry for entry in logs if entry["message"].startswith("robot_ready")]
        assert len(ready) == 1
        assert (ready[0]["level"], ready[0]["name"]) == (2, "robot_sim")

    def test_log_file_beside_the_recording(self, short_mission: RunSummary) -> None:
        """<run>.log holds the run's events as JSON lines, each bound to the run id and the robot."""
        path = short_mission.recording.removesuffix(".mcap") + ".log"
        with open(path, encoding="utf-8") as stream:
            lines = [json.loads(line) for line in stream]
        events = [line["event"] for line in lines]
        assert "mission_started" in events
        assert "mission_ended" in events
        assert "robot_ready" in events  # the robot process's, relayed
        assert all(line["run"] == "short" and line["robot"] == "bot" for line in lines)
        assert {line["component"] for line in lines if line["event"] == "robot_ready"} == {"robot_sim"}

    def test_the_robot_log_is_json_lines_after_pybullet_s_banner(self, short_mission: RunSummary) -> None:
        """<run>.robot.log: PyBullet's one banner line, then the robot's events, one JSON object a line (PyBullet's
        URDF warnings, printed without newlines, used to run into them)."""
        path = short_mission.recording.removesuffix(".mcap") + ".robot.log"
        with open(path, encoding="utf-8") as stream:
            lines = stream.read().splitlines()
        banner = [line for line in lines if line.startswith("pybullet build time")]
        events = [json.loads(line) for line in lines if line not in banner]
        assert "robot_ready" in {event["event"] for event in events}


def decode_log(payload: dict[str, Any]) -> dict[str, Any]:
    """A foxglove.Log payload, checked against Arcus's LogRecord."""
    from arcus.runtime.messages import LogRecord

    return decode(LogRecord, json.dumps(payload).encode()).model_dump()


LAYOUT = Path(__file__).parents[3] / "runtime" / "data" / "foxglove-layout.json"
#: The panel types the layout uses, as Foxglove (and Lichtblick) register them.
PANEL_TYPES = {"3D", "Plot", "StateTransitions", "RawMessages", "RosOut"}


def _mosaic_leaves(node: Any) -> list[str]:
    """The panel ids of a react-mosaic tree, checking each split on the way."""
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"direction", "first", "second", "splitPercentage"}, node
    assert node["direction"] in ("row", "column")
    assert 0 < node.get("splitPercentage", 50) < 100
    return _mosaic_leaves(node["first"]) + _mosaic_leaves(node["second"])


def _layout_paths(layout: dict[str, Any]) -> list[str]:
    """Every message path or topic the layout's panels name."""
    paths: list[str] = []
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!", 1)[0]
        if kind == "3D":
            paths += list(config["topics"])
        elif kind in ("Plot", "StateTransitions"):
            for path in config["paths"]:
                assert path["timestampMethod"] in ("receiveTime", "headerStamp")
                paths.append(path["value"])
        elif kind == "RawMessages":
            paths.append(config["topicPath"])
        elif kind == "RosOut":
            paths.append(config["topicToRender"])
    return paths


class TestLayout:
    def test_the_layout_has_foxglove_s_shape(self) -> None:
        """The shipped layout (runtime/data/foxglove-layout.json) is a Foxglove layout: configById, a mosaic naming
        exactly its panels, the panels a user asked for (3D, battery plot, task and mission state, log)."""
        layout = json.loads(LAYOUT.read_text())
        assert set(layout) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
        leaves = _mosaic_leaves(layout["layout"])
        assert sorted(leaves) == sorted(layout["configById"])
        assert {panel.split("!", 1)[0] for panel in leaves} == PANEL_TYPES
        assert layout["configById"]["3D!arcus-map"]["followTf"] == "map"
        assert layout["configById"]["RosOut!arcus-log"]["topicToRender"] == "/log/daemon"

    def test_every_topic_the_layout_names_is_in_a_fresh_recording(self, recording: Recording) -> None:
        """Each path's topic is a channel of the short mission's file, and its first field is in that channel's
        messages: the layout fits a recording whatever its run id."""
        channels = recording.channels()
        first: dict[str, dict[str, Any]] = {}
        for message in recording.messages:
            first.setdefault(recording.file_topics[message.topic], json.loads(message.data))
        for path in _layout_paths(json.loads(LAYOUT.read_text())):
            match = re.fullmatch(r"(/[a-z_/]+)(?:\.([a-z_]+).*)?", path)
            assert match, path
            topic, field = match.groups()
            assert topic in channels, path
            if field is not None:
                assert field in first[topic], path
