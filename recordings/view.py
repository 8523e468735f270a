"""What the recorder derives for viewers from the robot's pose: the ``map -> base_link`` transform and the track.

Neither goes onto the bus (no component reads them, so lockstep and replay-through-the-loop never see them); both
land in the recording beside the samples they come from, on the ``view`` layer of the same run and robot:

- ``view/tf`` (``foxglove.FrameTransform``): the pose every ``tf_period_s`` of sim time (Foxglove interpolates
  between transforms), at its sim time, to the millimetre. The scene draws the robot's body frame-locked in
  ``base_link``, so the body follows it.
- ``view/track`` (``foxglove.PosesInFrame``): the path driven so far, a pose (to the millimetre) wherever the
  heading turned by ``turn_rad`` and every ``spacing_m`` of straight road, then the robot's latest pose; at most one
  message per ``period_s`` of sim time while the robot moves, and the last one when the recording ends. Each
  message holds the whole path, so a viewer that seeks shows the track up to that moment.

A bus that already carries a robot's ``view/*`` samples (``arcus replay`` of a recording that holds them) stops the
deriving for that robot: a live view of a replay shows the recorded transforms and track, not a second copy.

Pure: values in (samples), values out (samples).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from arcus.runtime.errors import InputError
from arcus.runtime.messages import (
    FrameTransform,
    LogRecord,
    Pose,
    PoseTrack,
    PoseValue,
    Quaternion,
    Time,
    Vector3,
    decode,
)
from arcus.runtime.ports import Sample

__all__ = ["SOURCE", "ViewDeriver", "log_sample", "sim_time_ns"]

#: The ``source`` of every message the recorder derives.
SOURCE = "recorder"

_POSE_SUFFIX = "/sim/pose"
_VIEW_SUFFIXES = ("/view/tf", "/view/track")


@dataclass
class ViewDeriver:
    """Turns recorded ``sim/pose`` samples into transforms and, now and then, the track so far."""

    spacing_m: float = 5.0
    turn_rad: float = 0.25
    period_s: float = 5.0
    tf_period_s: float = 0.5
    fleet: bool = False  # several robots: each one's frame is <robot>/base_link
    _tf: dict[str, float] = field(default_factory=dict)
    _track: dict[str, list[PoseValue]] = field(default_factory=dict)
    _head: dict[str, tuple[float, PoseValue]] = field(default_factory=dict)
    _sent: dict[str, tuple[float, PoseValue]] = field(default_factory=dict)
    _carried: set[str] = field(default_factory=set)
    _seq: int = 0

    def derive(self, sample: Sample) -> list[Sample]:
        """Return the samples to record after ``sample`` (none unless it is a pose of a robot whose view the bus
        does not carry already)."""
        if sample.key.endswith(_VIEW_SUFFIXES):
            self._carried.add(sample.key.rsplit("/", 2)[0])
            self._head = {b: h for b, h in self._head.items() if b not in self._carried}  # nothing left to finish
            return []
        if not sample.key.endswith(_POSE_SUFFIX) or sample.schema != Pose.SCHEMA:
            return []
        if sample.key[: -len(_POSE_SUFFIX)] in self._carried:
            return []
        try:
            pose = decode(Pose, sample.payload, sample.key)
        except InputError:
            return []  # a malformed pose is recorded as it came; there is nothing to derive from it
        base = sample.key[: -len(_POSE_SUFFIX)]
        out: list[Sample] = []
        placed = _rounded(pose.pose)
        last_tf = self._tf.get(base)
        if last_tf is None or pose.sim_time - last_tf >= self.tf_period_s:
            self._tf[base] = pose.sim_time
            child = f"{base.rsplit('/', 1)[1]}/base_link" if self.fleet else "base_link"
            tf = FrameTransform(
                sim_time=pose.sim_time,
                seq=self._next(),
                source=SOURCE,
                timestamp=Time.of(pose.sim_time),  # the checked sim time, not the timestamp the pose claims
                translation=Vector3(x=placed.position.x, y=placed.position.y, z=0.0),
                rotation=placed.orientation,
                child_frame_id=child,
            )
            out.append(Sample(f"{base}/view/tf", tf.to_bytes(), tf.SCHEMA, sample.wall_ns))
        track = self._track.setdefault(base, [])
        if not track or _distance(track[-1], placed) >= self.spacing_m or _turn(track[-1], placed) >= self.turn_rad:
            track.append(placed)
        self._head[base] = (pose.sim_time, placed)
        sent = self._sent.get(base)
        if sent is None or (pose.sim_time - sent[0] >= self.period_s and sent[1] != placed):
            out.append(self._track_sample(base, sample.wall_ns))
        return out

    def finish(self, wall_ns: int) -> list[Sample]:
        """Return the last track of each robot that moved since its last one was sent."""
        return [self._track_sample(b, wall_ns) for b, (_, head) in self._head.items() if self._sent[b][1] != head]

    def _track_sample(self, base: str, wall_ns: int) -> Sample:
        """The stored poses, then the robot's latest pose (so every track ends where the robot is)."""
        sim_time, head = self._head[base]
        self._sent[base] = (sim_time, head)
        poses = self._track[base]
        track = PoseTrack(
            sim_time=sim_time,
            seq=self._next(),
            source=SOURCE,
            timestamp=Time.of(sim_time),
            poses=poses if poses[-1] == head else [*poses, head],
        )
        return Sample(f"{base}/view/track", track.to_bytes(), track.SCHEMA, wall_ns)

    def _next(self) -> int:
        self._seq += 1
        return self._seq


def _rounded(pose: PoseValue) -> PoseValue:
    """The pose to millimetres and four decimals of the quaternion: a track is for the eye, and stays small."""
    p, q = pose.position, pose.orientation
    return PoseValue(
        position=Vector3(x=round(p.x, 3), y=round(p.y, 3), z=round(p.z, 3)),
        orientation=Quaternion(x=round(q.x, 4), y=round(q.y, 4), z=round(q.z, 4), w=round(q.w, 4)),
    )


def _turn(a: PoseValue, b: PoseValue) -> float:
    """The heading change between two poses that rotate about +z only, in radians (0..pi)."""
    yaw_a = 2 * math.atan2(a.orientation.z, a.orientation.w)
    yaw_b = 2 * math.atan2(b.orientation.z, b.orientation.w)
    return abs(math.remainder(yaw_b - yaw_a, math.tau))


def _distance(a: PoseValue, b: PoseValue) -> float:
    return math.hypot(a.position.x - b.position.x, a.position.y - b.position.y)


_MAX_SIM_S = 1e9  # a sim time beyond this (30 years) is no log time: the last one is kept


def sim_time_ns(payload: bytes) -> int | None:
    """Return the ``sim_time`` of a JSON payload in ns, or None when it has none."""
    start = payload.find(b'"sim_time":', 0, 64)  # our messages put it second: read it without parsing the whole
    if start >= 0:
        end = payload.find(b",", start)
        try:
            value: object = float(payload[start + 11 : end if end > 0 else None])
        except ValueError:
            value = None
        if isinstance(value, float) and 0 <= value < _MAX_SIM_S:
            return round(value * 1e9)
    try:
        value = json.loads(payload).get("sim_time")
    except (ValueError, AttributeError):
        return None
    if isinstance(value, int | float) and 0 <= value < _MAX_SIM_S:
        return round(value * 1e9)
    return None


def log_sample(topic: str, level: int, message: str, name: str, *, sim_time: float, seq: int, wall_ns: int) -> Sample:
    """Return a log line as a ``foxglove.Log`` sample on ``topic``, stamped with ``sim_time``."""
    record = LogRecord(
        sim_time=sim_time,
        seq=seq,
        source=SOURCE,
        timestamp=Time.of(sim_time),
        level=level,
        message=message,
        name=name,
    )
    return Sample(topic, record.to_bytes(), record.SCHEMA, wall_ns)
