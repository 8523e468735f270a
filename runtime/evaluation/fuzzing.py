"""What a broken or hostile peer might send: Hypothesis strategies from the wire models, and structure-aware mutations.

For tests and ``benchmarks/robustness.py`` only (it needs Hypothesis, a test dependency); the runtime never imports
it. :data:`INBOUND` lists every key a daemon or robot takes input on (telemetry it subscribes to, queryables it
answers) with its message type and a realistic seed; :func:`payloads` draws bytes for one of them:

- documents built from the model's own fields (each annotation turned into a strategy, nested models too), with
  sane values mostly and hostile ones often (NaN, Infinity, 1e300, negative and huge times, schema version 99);
- mutations of the seed: a field dropped, added, retyped or set to a non-finite or huge number, a list cut short
  or lengthened (a scan with fewer intensities than ranges), a graph that does not parse or is cut;
- bytes that are no JSON object at all.

Every document is signed ``source`` = ``source`` (the fuzzer's own name unless a test asks otherwise).
"""

from __future__ import annotations

import json
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Union, get_args, get_origin

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from arcus.robot_sim import QUERYABLES
from arcus.runtime import messages as wire
from arcus.runtime.domain import cp1
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.loop.dataflow import TELEMETRY
from arcus.runtime.messages import Message

__all__ = ["INBOUND", "Inbound", "draw", "payloads"]

_BAD_NUMBERS: list[Any] = [math.nan, math.inf, -math.inf, 1e300, -1e300, -1.0, 0.0, 2**63, -(2**63), 10**30, 1e-320]
_BAD_TIMES: list[Any] = [1e300, math.inf, math.nan, -1.0, -1e300, 1e9 + 1, 3601.0, 2**63]
_GRAPH = "P(V(1, do MoveAbsH(-28.00, 11.08, 0.50, 0.0000) then 2),\nV(2, do SetConfig(5) then 3)::\nV(3, end)::\nnil)"
_BAD_GRAPHS = ["NOT A GRAPH", "", "{", _GRAPH[: len(_GRAPH) // 2], _GRAPH.replace("MoveAbs", "Teleport"), "x" * 5000]
_JSON = st.recursive(
    st.one_of(st.none(), st.booleans(), st.sampled_from(_BAD_NUMBERS), st.integers(), st.text(max_size=12)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12,
)


@dataclass(frozen=True)
class Inbound:
    """One key a component takes input on: ``kind`` telemetry (published) or query (a queryable)."""

    key: str
    kind: Literal["telemetry", "query"]
    cls: type[Message]
    seed: Message
    #: Who takes it: the daemon (its loop subscribes, or serves) or the robot (serves).
    taker: Literal["daemon", "robot"]


def _seeds() -> list[Inbound]:
    env = cp1.default_map()
    wp = env.waypoints["l1"]
    pose = wire.PoseValue(position=wire.Vector3(x=wp.x, y=wp.y), orientation=wire.Quaternion.yaw(0.3))
    from arcus.robot_sim.scene import scene_of  # pure: the scene message the robot sends

    reset = wire.Reset(
        sim_time=0.0,
        x=wp.x,
        y=wp.y,
        config=DEFAULT_CONFIG,
        power_model={"options": ["kinect"], "intercept": 5.0, "terms": [{"options": ["kinect"], "coef": 1.5}]},
    )
    telemetry_seeds: dict[type[Message], Message] = {
        seed.__class__: seed
        for seed in (
            wire.Clock(sim_time=12.0, running=True),
            wire.Pose.at(12.0, wp.x, wp.y, 0.3, 0.4),
            wire.Battery(
                sim_time=12.0, charge_mwh=30000.0, capacity_mwh=32560.0, charging=False, power_w=5.0, config=3
            ),
            wire.IgEvent(sim_time=12.0, graph_id="g1", index=1, status="succeeded", x=wp.x, y=wp.y, charge_mwh=30000.0),
            wire.Scan(
                sim_time=12.0,
                timestamp=wire.Time.of(12.0),
                pose=pose,
                start_angle=-0.5,
                end_angle=0.5,
                ranges=[4.0, 2.5, 8.0],
                intensities=[0.0, 1.0, 0.0],
            ),
            scene_of(env, 12.0, [("obstacle-1", wp.x + 2.0, wp.y, 1.8)]),
            wire.Tick(sim_time=12.0, tick=120, round=0),
        )
    }
    robot_seeds: dict[type[Message], Message] = {
        seed.__class__: seed
        for seed in (
            reset,
            wire.RunGraph(sim_time=0.0, graph_id="g9", graph=_GRAPH),
            wire.SetConfig(sim_time=0.0, config=5),
            wire.Cancel(sim_time=0.0),
            wire.PlaceObstacle(sim_time=0.0, x=wp.x + 3.0, y=wp.y),
            wire.RemoveObstacle(sim_time=0.0, obstacle_id="obstacle-1"),
            wire.SetBattery(sim_time=0.0, charge_mwh=20000.0),
        )
    }
    # The keys come from the tables the daemon and the robot serve from, so a new one cannot go unfuzzed: a type
    # without a seed here is a KeyError at import.
    telemetry = [(key, telemetry_seeds[cls]) for key, cls in TELEMETRY.items()]
    queries: list[tuple[str, Message, Literal["daemon", "robot"]]] = [
        ("mission/start", wire.MissionStart(sim_time=0.0, spec=cp1.default_spec().to_json()), "daemon"),
        ("model/snapshot", wire.SnapshotRequest(sim_time=0.0), "daemon"),
        *((f"{layer}/{name}", robot_seeds[cls], "robot") for layer, name, cls in QUERYABLES),
    ]
    return [Inbound(k, "telemetry", type(m), m, "daemon") for k, m in telemetry] + [
        Inbound(k, "query", type(m), m, taker) for k, m, taker in queries
    ]


#: Every inbound key of the daemon and the robot, with its type and a seed.
INBOUND: tuple[Inbound, ...] = tuple(_seeds())


def _number(sane: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    return st.one_of(sane, sane, sane, st.sampled_from(_BAD_NUMBERS))


def _value(annotation: Any, depth: int = 0) -> st.SearchStrategy[Any]:
    """A strategy for one annotated field: mostly what the model allows, often what it must refuse."""
    if isinstance(annotation, str):  # a forward reference: resolved by the model's own hints below
        return _JSON
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is typing.Annotated:
        return _value(args[0], depth)
    if annotation is Any or depth > 4:
        return _JSON
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return _document(annotation, depth + 1)
    if origin is Literal:
        return st.one_of(st.sampled_from(args), st.sampled_from(args), st.text(max_size=10))
    if origin in (Union, types.UnionType):
        return st.one_of(*(_value(a, depth) for a in args))
    if origin is list:
        return st.lists(_value(args[0], depth + 1), max_size=6)
    if origin is dict:
        return st.dictionaries(st.text(max_size=8), _value(args[1], depth + 1), max_size=4)
    if origin is tuple:
        return st.lists(_value(args[0], depth + 1) if args else _JSON, max_size=4)
    if annotation is bool:
        return st.booleans()
    if annotation is int:
        return _number(st.integers(-2, 2_000))
    if annotation is float:
        return _number(st.floats(-50.0, 40_000.0, allow_nan=False))
    if annotation is str:
        return st.one_of(st.text(max_size=16), st.sampled_from(_BAD_GRAPHS))
    if annotation is type(None):
        return st.none()
    return _JSON


def _document(cls: type[BaseModel], depth: int = 0) -> st.SearchStrategy[dict[str, Any]]:
    """A JSON object with ``cls``'s fields: the required ones always, the others sometimes."""
    hints = typing.get_type_hints(cls)
    required: dict[str, st.SearchStrategy[Any]] = {}
    optional: dict[str, st.SearchStrategy[Any]] = {}
    for name, info in cls.model_fields.items():
        strategy = _value(hints.get(name, info.annotation), depth)
        if name == "sim_time":
            strategy = st.one_of(st.floats(0.0, 400.0), st.floats(0.0, 400.0), st.sampled_from(_BAD_TIMES))
        elif name == "schema_version":
            strategy = st.sampled_from([2, 2, 2, 2, 99, 1, -1])
        elif name in ("source", "seq"):
            continue  # set by draw()
        (required if info.is_required() else optional)[name] = strategy
    return st.fixed_dictionaries(required, optional=optional)


def _mutations(seed: dict[str, Any]) -> st.SearchStrategy[dict[str, Any]]:
    """The seed with one structure-aware change: a field dropped, added, retyped, non-finite, a list re-sized."""
    names = sorted(seed)

    @st.composite
    def mutate(draw: Callable[..., Any]) -> dict[str, Any]:
        doc: dict[str, Any] = json.loads(json.dumps(seed))
        how = draw(st.sampled_from(["drop", "extra", "retype", "number", "time", "list", "graph", "version"]))
        name = draw(st.sampled_from(names))
        if how == "drop":
            doc.pop(name, None)
        elif how == "extra":
            doc[draw(st.text(min_size=1, max_size=8))] = draw(_JSON)
        elif how == "retype":
            doc[name] = draw(_JSON)
        elif how == "number":
            numbers = [k for k, v in doc.items() if isinstance(v, int | float) and not isinstance(v, bool)] or names
            doc[draw(st.sampled_from(sorted(numbers)))] = draw(st.sampled_from(_BAD_NUMBERS))
        elif how == "time":
            doc["sim_time"] = draw(st.sampled_from(_BAD_TIMES))
        elif how == "list":
            lists = sorted(k for k, v in doc.items() if isinstance(v, list)) or names
            key = draw(st.sampled_from(lists))
            found = doc.get(key)
            items: list[Any] = found if isinstance(found, list) else []
            cut = draw(st.integers(0, max(0, len(items) + 3)))
            doc[key] = (items * 4)[:cut] if items else draw(st.lists(_JSON, max_size=cut))
        elif how == "graph":
            strings = sorted(k for k, v in doc.items() if isinstance(v, str)) or names
            doc[draw(st.sampled_from(strings))] = draw(st.sampled_from(_BAD_GRAPHS))
        else:
            doc["schema_version"] = draw(st.sampled_from([99, 1, 0, "2", None]))
        return doc

    return mutate()


def payloads(inbound: Inbound, source: str = "fuzzer") -> st.SearchStrategy[bytes]:
    """Bytes for ``inbound``: documents from the model, mutations of the seed, and no JSON object at all."""
    seed = json.loads(inbound.seed.to_bytes())

    def sign(doc: dict[str, Any]) -> bytes:
        doc["source"] = source
        return json.dumps(doc, allow_nan=True).encode()

    documents = st.one_of(_document(inbound.cls), _mutations(seed), _mutations(seed)).map(sign)
    garbage = st.one_of(
        st.binary(max_size=64),
        _JSON.map(lambda v: json.dumps(v, allow_nan=True).encode()),
        st.just(inbound.seed.to_bytes()[:-3]),
    )
    return st.one_of(documents, documents, documents, garbage)


def draw(strategy: st.SearchStrategy[Any], n: int, seed: int = 0) -> list[Any]:
    """Return ``n`` examples of ``strategy`` (fewer if it has fewer), reproducibly for one ``seed``."""
    out: list[Any] = []

    @settings(
        max_examples=n,
        database=None,
        phases=[Phase.generate],
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def collect(value: Any) -> None:
        out.append(value)

    collect._hypothesis_internal_use_seed = seed  # type: ignore[attr-defined]
    collect()
    return out
