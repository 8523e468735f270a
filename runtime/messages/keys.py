"""Key names of one run and robot: ``arcus/<run>/<robot>/<layer>/<name>``."""

from __future__ import annotations

from arcus.runtime.errors import InputError

__all__ = ["MAX_ID_CHARS", "ROBOT", "RUN_LAYERS", "Keys"]


#: The longest run or robot id: a run id names the run's files (``<run>.robot.log``, a rerun's ``<run>-rerun-...``),
#: and a file name has at most 255 bytes.
MAX_ID_CHARS = 128
#: The robot process's component name: the source its telemetry is signed with and its liveliness token's name
#: (``robot_sim.COMPONENT`` is the same; the loop and the recordings read it here, not from the simulator).
ROBOT = "robot_sim"
#: Layers that are the run's rather than one robot's: ``arcus/<run>/fleet/...``, a fleet's facts.
RUN_LAYERS = ("fleet",)


class Keys:
    """Key names of one run and robot: ``arcus/<run>/<robot>/<layer>/<name>``."""

    def __init__(self, run_id: str, robot: str = "bot") -> None:
        for part, value in (("run id", run_id), ("robot id", robot)):
            if not value or any(c in value for c in "/*$#?"):
                raise InputError("keys", part, f"{value!r} is empty or holds one of / * $ # ?")
            if len(value) > MAX_ID_CHARS:  # a run id names files (<run>.mcap, <run>.robot.log): keep it short
                raise InputError("keys", part, f"{len(value)} characters; at most {MAX_ID_CHARS}")
        self.run_id = run_id
        self.robot = robot
        self.root = f"arcus/{run_id}"

    def key(self, layer: str, name: str) -> str:
        """Return the key of ``layer/name`` for this run and robot."""
        return f"{self.root}/{self.robot}/{layer}/{name}"

    def of(self, relative: str) -> str:
        """Return the key of ``relative`` (``layer/name``): this robot's, or the run's for a layer of
        :data:`RUN_LAYERS`."""
        layer, _, name = relative.partition("/")
        return f"{self.root}/{relative}" if layer in RUN_LAYERS else self.key(layer, name)

    def all(self) -> str:
        """Return the key expression matching every key of this run."""
        return f"{self.root}/**"

    def alive(self, component: str) -> str:
        """Return the liveliness key of a component."""
        return f"{self.root}/{self.robot}/alive/{component}"

    def relative(self, key: str) -> str:
        """Return ``layer/name`` of a key of this run (the key itself if it is not one)."""
        prefix = f"{self.root}/{self.robot}/"
        return key[len(prefix) :] if key.startswith(prefix) else key
