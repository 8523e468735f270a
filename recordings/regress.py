"""Replay through the loop, and the diff of two runs' decisions.

``regress`` is the loop's second driver: no bus, and a wall clock that stands still. It builds the loop with the
daemon's own :func:`arcus.runtime.loop.dataflow.build_loop`, feeds it the recorded robot messages in the robot's order
(its ``seq``, one count across keys), the recorded loop inputs (mission start, robot lost) at the place they were
consumed, and answers every query of the robot with the reply recorded on ``tactic/effects``. Everything the loop
publishes is compared, field by field, with what the daemon published in the run.

``diff`` compares two streams of decisions (the recorded one and the regenerated one, or two recordings of the same
run for ``arcus rerun``): per source in ``seq`` order, every field except those wall-clock by nature, whose names
say so (``*_wall_s``, ``*_wall_ns``). Floats are equal exactly, or within a stated relative tolerance.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

from arcus.recordings.mcap_recorder import Recording
from arcus.runtime.clock import ManualClock
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import DamagedRecording, InputError
from arcus.runtime.loop.dataflow import DAEMON, STAGES, TELEMETRY, build_loop
from arcus.runtime.loop.flow import Driver, Publish, Query, inline, run_flow
from arcus.runtime.messages import (
    ROBOT,
    SCHEMA_VERSION,
    EffectExchange,
    EffectReply,
    LoopInput,
    Message,
    Tick,
    schema_class,
)
from arcus.runtime.settings import ArcusSettings

__all__ = [
    "DECISION_SOURCES",
    "Difference",
    "Emitted",
    "RegressionReport",
    "arcus_metadata",
    "before_cut",
    "check_version",
    "consumed_upto",
    "decisions",
    "diff",
    "emitted",
    "messages_of",
    "regress",
    "robots_of",
]

#: Who publishes decisions: the loop's components, the daemon itself and the harness (perturbations, releases).
DECISION_SOURCES = frozenset(
    {
        *STAGES,
        "model_manager",
        "mission_analyzer",
        "energy_predictor",
        "drift_analyzer",
        "planner",
        "executor",
        DAEMON,
        "harness",
    }
)
_CONTEXT_S = 2.0  # the inputs shown before a difference


@dataclass(frozen=True)
class Emitted:
    """One message as published: its key (``layer/name``), source, seq, sim time and JSON payload."""

    key: str
    source: str
    seq: int
    sim_time: float
    payload: dict[str, Any]


@dataclass
class Difference:
    """The first message that differs: where it is, and field by field how."""

    key: str
    source: str
    seq: int
    sim_time: float
    version: int | None
    fields: list[dict[str, Any]]
    context: list[str] = field(default_factory=list)

    def render(self) -> str:
        """The difference for a person to read."""
        version = f", model version {self.version}" if self.version is not None else ""
        lines = [f"first difference: {self.key} from {self.source} #{self.seq} at sim {self.sim_time:.3f} s{version}"]
        for f in self.fields:
            lines.append(f"  {f['field']}: recorded {_short(f['recorded'])}, now {_short(f['now'])}")
        if self.context:
            lines.append(f"inputs in the {_CONTEXT_S:g} sim s before it:")
            lines += [f"  {c}" for c in self.context]
        return "\n".join(lines)


@dataclass
class RegressionReport:
    """What was compared (messages per key) and the first difference, if any."""

    compared: dict[str, int] = field(default_factory=dict)
    difference: Difference | None = None
    outcome: str = ""
    cut_at_s: float | None = None  # the recording was cut short here (compared up to it)

    @property
    def ok(self) -> bool:
        """Whether every decision was reproduced."""
        return self.difference is None

    def to_json(self) -> dict[str, Any]:
        """The report as JSON (``--json``)."""
        diff_json = None
        if self.difference is not None:
            d = self.difference
            diff_json = {
                "key": d.key,
                "source": d.source,
                "seq": d.seq,
                "sim_time": d.sim_time,
                "version": d.version,
                "fields": d.fields,
                "context": d.context,
            }
        return {
            "ok": self.ok,
            "outcome": self.outcome,
            "compared": self.compared,
            "difference": diff_json,
            "cut_at_s": self.cut_at_s,
        }


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 160 else text[:157] + "..."


def arcus_metadata(recording: Recording, source: str) -> dict[str, str]:
    """The recording's Arcus metadata.

    Raises:
        InputError: when it has none (an MCAP file from something else).
    """
    meta = recording.metadata.get("arcus")
    if meta is None:
        raise InputError(source, "metadata", "no arcus metadata: not an arcus run recording")
    return meta


def check_version(recording: Recording, source: str) -> None:
    """Refuse a recording of another message schema version, naming both.

    Raises:
        InputError: when the recording's ``schema_version`` is not this Arcus's.
    """
    meta = arcus_metadata(recording, source)
    found = meta.get("schema_version", "1")
    if found != str(SCHEMA_VERSION):
        raise InputError(
            source,
            "metadata.schema_version",
            f"recorded with message schema version {found}, this arcus reads version {SCHEMA_VERSION}: "
            "re-record it (make golden for the golden recordings); arcus replay still re-publishes it",
        )


def robots_of(recording: Recording) -> list[str]:
    """The robots a recording holds: a fleet's, in order, or its one robot."""
    meta = recording.metadata.get("arcus", {})
    fleet = meta.get("robots")
    return list(json.loads(fleet)) if fleet else [meta.get("robot", "bot")]


def messages_of(recording: Recording, robot: str | None = None) -> list[tuple[str, Message]]:
    """The recording's messages of its own run and of ``robot`` (default: its first), as (``layer/name``,
    message), in file order; a fleet's facts (``fleet/*``) that robot's loop published among them."""
    meta = recording.metadata.get("arcus", {})
    robot = robot or robots_of(recording)[0]
    root = f"arcus/{meta.get('run_id', '')}/"
    prefix = f"{root}{robot}/"
    out = []
    for n, item in enumerate(recording.messages):
        cls = schema_class(item.schema)
        if cls is None or not item.topic.startswith(root):
            continue
        fleet = item.topic.startswith(f"{root}fleet/")
        if not fleet and not item.topic.startswith(prefix):
            continue
        try:
            message = cls.model_validate_json(item.data)
            if fleet and getattr(message, "robot", None) != robot:
                continue
            out.append((item.topic[len(root) :] if fleet else item.topic[len(prefix) :], message))
        except ValueError as exc:  # damage no CRC caught (a file written without them): say where, never a traceback
            first = exc.errors()[0]["msg"] if isinstance(exc, ValidationError) else str(exc)
            raise DamagedRecording(
                f"message {n} on {item.topic} at sim {item.log_time_ns / 1e9:.1f} s does not decode ({first}): "
                "the recording is damaged"
            ) from None
    return out


def emitted(key: str, message: Message) -> Emitted:
    """``message`` on ``key`` (``layer/name``) as the diff compares it."""
    return Emitted(key, message.source, message.seq, message.sim_time, message.model_dump(mode="json"))


def decisions(messages: list[tuple[str, Message]]) -> list[Emitted]:
    """The decisions among ``messages``: what the loop's components, the daemon and the harness published."""
    return [
        emitted(k, m)
        for k, m in messages
        if m.source in DECISION_SOURCES
        and not k.startswith(("sim/", "frontier/", "turn/"))  # a frontier or turn is no decision
    ]


def _wall(name: str) -> bool:
    return name.endswith(("_wall_s", "_wall_ns"))


def _fields(recorded: Any, now: Any, path: str, tolerance: float, out: list[dict[str, Any]]) -> None:
    if isinstance(recorded, dict) and isinstance(now, dict):
        for name in sorted(set(recorded) | set(now)):
            if not _wall(name):
                _fields(recorded.get(name), now.get(name), f"{path}.{name}" if path else name, tolerance, out)
    elif isinstance(recorded, list) and isinstance(now, list) and len(recorded) == len(now):
        for i, (a, b) in enumerate(zip(recorded, now, strict=True)):
            _fields(a, b, f"{path}[{i}]", tolerance, out)
    elif isinstance(recorded, float | int) and isinstance(now, float | int) and not isinstance(recorded, bool):
        if recorded != now and not (tolerance > 0 and math.isclose(recorded, now, rel_tol=tolerance, abs_tol=1e-12)):
            out.append({"field": path, "recorded": recorded, "now": now})
    elif recorded != now:
        out.append({"field": path, "recorded": recorded, "now": now})


def diff(
    recorded: list[Emitted], now: list[Emitted], tolerance: float = 0.0
) -> tuple[dict[str, int], Difference | None]:
    """Compare two decision streams; return messages compared per key and the first difference (by sim time)."""
    by_source: dict[str, tuple[list[Emitted], list[Emitted]]] = defaultdict(lambda: ([], []))
    for e in recorded:
        by_source[e.source][0].append(e)
    for e in now:
        by_source[e.source][1].append(e)
    compared: dict[str, int] = defaultdict(int)
    first: Difference | None = None
    for source in sorted(by_source):
        theirs, ours = (sorted(s, key=lambda e: e.seq) for s in by_source[source])
        for i in range(max(len(theirs), len(ours))):
            a = theirs[i] if i < len(theirs) else None
            b = ours[i] if i < len(ours) else None
            probe = a or b
            assert probe is not None
            if first is not None and probe.sim_time > first.sim_time:
                break
            if a is None or b is None:
                found = [{"field": "(message)", "recorded": _brief(a), "now": _brief(b)}]
            else:
                compared[a.key] += 1
                found = []
                if a.key != b.key:
                    found.append({"field": "(key)", "recorded": a.key, "now": b.key})
                _fields(a.payload, b.payload, "", tolerance, found)
            if found:
                first = _earlier(first, Difference(probe.key, source, probe.seq, probe.sim_time, None, found))
                break
    return dict(sorted(compared.items())), first


def _brief(e: Emitted | None) -> Any:
    return None if e is None else {"key": e.key, "sim_time": e.sim_time, "seq": e.seq}


def _earlier(a: Difference | None, b: Difference) -> Difference:
    return b if a is None or (b.sim_time, b.key, b.source) < (a.sim_time, a.key, a.source) else a


def regress(
    recording: Recording, env: EnvMap, settings: ArcusSettings, tolerance: float = 0.0, robot_id: str | None = None
) -> RegressionReport:
    """Re-run robot ``robot_id``'s loop (default: the recording's first) over its inputs in ``recording`` and
    report the first decision that differs from the recorded."""
    messages = messages_of(recording, robot_id)
    if robot_id is not None:
        settings = settings.model_copy(update={"robot": robot_id})
    robot = sorted(((k, m) for k, m in messages if k in TELEMETRY and m.source == ROBOT), key=lambda km: km[1].seq)
    inputs = sorted((m for k, m in messages if k == "loop/inputs" and isinstance(m, LoopInput)), key=lambda m: m.seq)
    effects = sorted(
        (m for k, m in messages if k == "tactic/effects" and isinstance(m, EffectExchange)), key=lambda m: m.seq
    )
    robot = robot[: consumed_upto(messages, robot)]
    loop = build_loop(env, settings, ManualClock())  # wall-clock fields are not compared: a clock that stands still
    regenerated: list[Emitted] = []
    versions: dict[tuple[str, int], int] = {}
    answers = iter(effects)

    def publish(request: Publish) -> None:
        out = emitted(request.key, request.message)
        regenerated.append(out)
        versions[(out.source, out.seq)] = loop.model.version

    def query(request: Query) -> EffectReply:
        recorded = next(answers, None)
        if recorded is None:
            return EffectReply(sim_time=request.request.sim_time, ok=False, cause="not-recorded")
        return recorded.reply

    answer: Driver[Any] = Driver(publish=publish, query=query, offload=inline)

    pending = list(inputs)

    def feed_inputs(upto: int) -> None:
        while pending and pending[0].after <= upto:
            item = pending.pop(0)
            if item.kind == "mission-start" and item.start is not None:
                run_flow(loop.start(item.start), answer)
            elif item.kind == "robot-lost":
                run_flow(loop.robot_lost(), answer)
            elif item.kind == "component-lost" and item.component is not None:
                run_flow(loop.component_lost(item.component), answer)
            elif item.kind == "fleet-fact" and item.fact is not None:
                run_flow(loop.fleet_fact(item.fact), answer)

    for i, (key, message) in enumerate(robot):
        feed_inputs(i)
        run_flow(loop.feed(key, message), answer)
    feed_inputs(len(robot))

    recorded = [e for e in decisions(messages) if e.source != "harness"]
    report = RegressionReport(outcome=loop.model.mission.outcome)
    if not recording.complete:
        report.cut_at_s = max((m.sim_time for _, m in messages), default=0.0)
        recorded = before_cut(recording, messages, recorded)
        regenerated = before_cut(recording, messages, regenerated)
    report.compared, report.difference = diff(recorded, regenerated, tolerance)
    if report.difference is not None:
        d = report.difference
        d.version = versions.get((d.source, d.seq))
        d.context = [
            f"t={m.sim_time:9.3f}  {k:<12} #{m.seq}  {_summary(m)}"
            for k, m in robot
            if d.sim_time - _CONTEXT_S <= m.sim_time <= d.sim_time and k not in ("sim/scene", "sim/tick")
        ][-40:]
    return report


def before_cut(recording: Recording, messages: list[tuple[str, Message]], stream: list[Emitted]) -> list[Emitted]:
    """``stream`` up to a sim second before where a cut-short recording stops (all of it if it is complete)."""
    if recording.complete:
        return stream
    cut = max((m.sim_time for _, m in messages), default=0.0)
    return [e for e in stream if e.sim_time <= cut - 1.0]


def consumed_upto(messages: list[tuple[str, Message]], robot: list[tuple[str, Message]]) -> int:
    """How many of the robot's messages the recorded daemon consumed.

    In lockstep the daemon feeds the loop a tick's messages only once its marker arrives, so what the robot published
    after the last marker the daemon answered (the graph cancelled as the mission ended) was never consumed. In free
    timing there are no markers: every message counts.
    """
    answered = {(m.tick, m.round) for k, m in messages if k == "lockstep/consumed" and isinstance(m, Tick)}
    if not answered:
        return len(robot)
    for i in range(len(robot) - 1, -1, -1):
        marker = robot[i][1]
        if isinstance(marker, Tick) and (marker.tick, marker.round) in answered:
            return i + 1
    return 0


def _summary(message: Message) -> str:
    data = message.model_dump(exclude={"schema_version", "sim_time", "seq", "source", "timestamp", "frame_id"})
    text = json.dumps(data, default=str)
    return text if len(text) <= 100 else text[:97] + "..."
