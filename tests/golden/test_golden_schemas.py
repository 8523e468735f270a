"""Every message of every golden recording is valid JSON Schema (Draft 2020-12, a standard validator) against the
document a recording now carries for its schema name."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.schemas import channel_schema

GOLDEN = sorted(Path(__file__).parent.glob("*.mcap"))


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_every_message_validates(path: Path) -> None:
    """No message of the golden recording fails its channel's document; the nullable fields in it (a task never
    reached, a learning state not given, an obstacle's x on a battery perturbation) are admitted as nulls."""
    recording = read_recording(path)
    validators: dict[str, Draft202012Validator] = {}
    checked: Counter[str] = Counter()
    for message in recording.messages:
        validator = validators.get(message.schema)
        if validator is None:
            document = json.loads(channel_schema(message.schema))
            Draft202012Validator.check_schema(document)
            validator = validators[message.schema] = Draft202012Validator(document)
        error = next(validator.iter_errors(json.loads(message.data)), None)
        assert error is None, (message.topic, error.message, list(error.absolute_path))
        checked[message.schema] += 1
    assert sum(checked.values()) == len(recording.messages) > 1000
    assert {"arcus.ModelChange", "foxglove.PoseInFrame", "arcus.MissionDone"} <= set(checked)
