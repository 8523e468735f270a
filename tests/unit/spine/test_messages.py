"""The wire contract: messages are strict, errors name the field, keys carry the run id."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from arcus.runtime import messages
from arcus.runtime.errors import InputError
from arcus.runtime.messages import SCHEMA_VERSION, Battery, Keys, Pose, decode, schema_class


class TestMessages:
    def test_unknown_fields_are_refused(self) -> None:
        """A message with a field it does not define does not validate (extra="forbid")."""
        with pytest.raises(ValidationError):
            Battery(sim_time=0, charge_mwh=1, capacity_mwh=2, charging=False, power_w=1, config=0, volts=12)  # type: ignore[call-arg]

    def test_every_message_has_a_version_and_a_unique_schema(self) -> None:
        """Every message class carries the schema version field, and schema names are unique."""
        classes = [c for c in vars(messages).values() if isinstance(c, type) and issubclass(c, messages.Message)]
        classes = [c for c in classes if c is not messages.Message]
        names = [c.SCHEMA for c in classes]
        assert len(names) == len(set(names))
        for cls in classes:
            assert schema_class(cls.SCHEMA) is cls
            assert "schema_version" in cls.model_json_schema()["properties"]

    def test_decode_names_key_and_field(self) -> None:
        """A malformed payload is refused naming the key and the first wrong field."""
        payload = json.dumps({"sim_time": 1.0, "capacity_mwh": 1, "charging": False, "power_w": 0, "config": 0})
        with pytest.raises(InputError, match="arcus/r/bot/sim/battery: charge_mwh: Field required"):
            decode(Battery, payload.encode(), "arcus/r/bot/sim/battery")

    def test_pose_is_foxglove_shaped(self) -> None:
        """A pose carries foxglove.PoseInFrame's fields and round-trips."""
        pose = Pose.at(2.5, 1.0, -2.0, 0.5, 0.3)
        data = json.loads(pose.to_bytes())
        assert Pose.SCHEMA == "foxglove.PoseInFrame"
        assert data["timestamp"] == {"sec": 2, "nsec": 500_000_000}
        assert set(data["pose"]) == {"position", "orientation"}
        assert data["schema_version"] == SCHEMA_VERSION
        assert decode(Pose, pose.to_bytes()) == pose


class TestKeys:
    def test_layout(self) -> None:
        """Keys are arcus/<run>/<robot>/<layer>/<name>."""
        keys = Keys("run1", "bot")
        assert keys.key("sim", "clock") == "arcus/run1/bot/sim/clock"
        assert keys.all() == "arcus/run1/**"
        assert keys.alive("daemon") == "arcus/run1/bot/alive/daemon"
        assert keys.relative("arcus/run1/bot/gauge/ops") == "gauge/ops"

    @pytest.mark.parametrize("run", ["", "a/b", "x*"])
    def test_bad_run_id(self, run: str) -> None:
        """A run id that would break the key space is refused."""
        with pytest.raises(InputError, match="run id"):
            Keys(run)


def test_the_robots_name_on_the_wire_is_the_simulators_own() -> None:
    """The loop and the recordings read the robot's component name from the wire contract; the simulator signs its
    telemetry with the same name, or the loop would refuse every message as not the robot's."""
    from arcus import robot_sim

    assert robot_sim.COMPONENT == messages.ROBOT
