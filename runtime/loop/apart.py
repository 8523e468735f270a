"""Components in processes of their own: what each reads and writes, and the daemon's wait for them.

By default every component is a step of the daemon's one :class:`~arcus.runtime.loop.dataflow.Loop`. A component
*apart* (``arcus component NAME``, ``arcus run --apart NAME``; its side is :mod:`arcus.runtime.loop.member`) runs
the same pure step in another process: it takes its inputs from the bus, publishes what it decides (numbered by
itself, per source, as the loop numbers a component's outputs) and then its **frontier** (``frontier/<name>``):
the input it has handled and the outputs it published for it, in their order. The daemon's loop, having published
the input (or, to a probe, a gauge or the executor, handed it over in a turn, ``turn/<name>``), waits (a flow's
:class:`~arcus.runtime.loop.flow.Await`) until that frontier and each output it lists have come, then routes those
outputs as its own: the one order of the loop is kept, so the decisions are those of a single process
(docs/architecture.md, "Components apart").

A component apart that goes away (its liveliness token drops) ends the running mission ``other-outcome`` with the
reason; a mission is not started while one is missing.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any

import structlog

from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import sample_source
from arcus.runtime.errors import InputError
from arcus.runtime.loop.flow import Answered, Await
from arcus.runtime.loop.parts import OPS, TELEMETRY, TURNED, turn_key
from arcus.runtime.messages import (
    BatteryReport,
    EffectExchange,
    Frontier,
    Heartbeat,
    IgReport,
    LocationReport,
    LoopInput,
    Message,
    MissionDone,
    MissionStatus,
    ModelChange,
    ModelOp,
    ObstacleReport,
    PlanMessage,
    Problem,
    Produced,
    RunGraph,
    TacticOutcome,
    Turn,
    decode,
)
from arcus.runtime.ports import Bus, LivelinessChange, Sample

__all__ = ["APART_KEYS", "INPUT_TYPES", "ApartOutputs", "follow_apart", "frontier_key"]


def _stage(input_key: str, output_key: str, output: type[Message]) -> tuple[tuple[str, ...], dict[str, type[Message]]]:
    layer = output_key.split("/", 1)[0]
    return (input_key,), {output_key: output, f"{layer}/heartbeat": Heartbeat}


#: Per component that can run apart: the keys it consumes (relative) and what it publishes, by key.
APART_KEYS: dict[str, tuple[tuple[str, ...], dict[str, type[Message]]]] = {
    "battery_probe": _stage("sim/battery", "probe/battery", BatteryReport),
    "location_probe": _stage("sim/pose", "probe/location", LocationReport),
    "ig_probe": _stage("sim/ig", "probe/ig", IgReport),
    "scan_probe": _stage("sim/scan", "probe/obstacle", ObstacleReport),
    "battery_gauge": _stage("probe/battery", "gauge/ops", ModelOp),
    "location_gauge": _stage("probe/location", "gauge/ops", ModelOp),
    "ig_gauge": _stage("probe/ig", "gauge/ops", ModelOp),
    "obstacle_gauge": _stage("probe/obstacle", "gauge/ops", ModelOp),
    "model_manager": (OPS, {"model/changes": ModelChange}),
    "analysis": (("model/changes",), {"analysis/problems": Problem, "analysis/ops": ModelOp}),
    "planner": (("analysis/problems",), {"plan/plans": PlanMessage}),
    "executor": (
        ("loop/inputs", "model/changes", "plan/plans"),
        {
            "tactic/ops": ModelOp,
            "tactic/graph": RunGraph,
            "tactic/outcome": TacticOutcome,
            "tactic/effects": EffectExchange,
            "mission/status": MissionStatus,
            "mission/done": MissionDone,
        },
    ),
}
#: What a component apart consumes, by key (its inputs, its turns, and the changes the planner follows).
INPUT_TYPES: dict[str, type[Message]] = {
    **{key: cls for _, outputs in APART_KEYS.values() for key, cls in outputs.items()},
    **{key: TELEMETRY[key] for held, _ in APART_KEYS.values() for key in held if key in TELEMETRY},  # the probes'
    "loop/inputs": LoopInput,
    **dict.fromkeys(OPS, ModelOp),
    **{turn_key(name): Turn for name in TURNED},
}
#: How long the daemon waits for a component apart that holds its token and does not answer (wall seconds): then it
#: counts as gone. Only a hung process gets here; the decisions of a working one never depend on it.
ANSWER_TIMEOUT_S = 120.0
#: Frontiers and outputs kept for inputs the loop has not asked about (a bound against growth, not a design point).
_KEPT = 10_000
log = structlog.get_logger(component="apart")


def frontier_key(name: str) -> str:
    """Where component ``name`` says how far it has consumed (relative)."""
    return f"frontier/{name}"


# --- the daemon's side --------------------------------------------------------------------------------------------


class ApartOutputs:
    """The daemon's side: what the components apart published, and how far each has consumed, as it arrives."""

    def __init__(self, names: frozenset[str], on_lost: Callable[[str], None]) -> None:
        self.names = names
        # Which key is whose, worked out once: a frontier's component, an output's type (components of one kind
        # share output keys of one type: the gauges' gauge/ops).
        self._frontier_of = {frontier_key(n): n for n in names}
        self._type_of = {key: cls for n in names for key, cls in APART_KEYS[n][1].items()}
        self.keys = sorted({*self._frontier_of, *self._type_of})  # what to subscribe to, relative
        self._on_lost = on_lost  # told when a component's token goes (the loop ends a running mission)
        self._outputs: dict[tuple[str, int], tuple[str, Message]] = {}  # (source, seq) -> (key, message)
        self._frontiers: dict[str, dict[tuple[str, str, int], Frontier]] = {n: {} for n in names}
        self._alive: dict[str, bool] = dict.fromkeys(names, False)
        self._lost_said: set[str] = set()  # gone, and the loop told (once per going)
        self._arrived = asyncio.Event()
        self.rejections = RejectionLog(log, "apart_rejected")

    def alive(self, name: str) -> bool:
        """Whether ``name`` holds its liveliness token."""
        return self._alive.get(name, False)

    def missing(self) -> list[str]:
        """The components apart not running now."""
        return sorted(n for n in self.names if not self._alive[n])

    async def present(self, grace_s: float) -> list[str]:
        """The components apart still missing after waiting up to ``grace_s`` wall seconds for them."""
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(grace_s):
                while self.missing():
                    self._arrived.clear()
                    await self._arrived.wait()
        return self.missing()

    def take(self, sample: Sample, relative: str) -> None:
        """One sample of an output or frontier key; anything that does not parse, or a frontier that is not its
        component's, is logged with its key and source and dropped."""
        try:
            self._take(sample, relative)
        except InputError as exc:
            self.rejections.rejected(sample.key, sample_source(sample.payload), str(exc))
            return
        self._arrived.set()

    def _take(self, sample: Sample, relative: str) -> None:
        name = self._frontier_of.get(relative)
        if name is not None:
            frontier = decode(Frontier, sample.payload, sample.key)
            if frontier.source != name:
                raise InputError(sample.key, "source", f"{frontier.source!r} is not {name!r}")
            kept = self._frontiers[name]
            kept[(frontier.consumed_key, frontier.consumed_source, frontier.consumed_seq)] = frontier
            if len(kept) > _KEPT:
                del kept[next(iter(kept))]
            return
        cls = self._type_of.get(relative)
        if cls is not None:
            message = decode(cls, sample.payload, sample.key)
            self._outputs[(message.source, message.seq)] = (relative, message)
            if len(self._outputs) > _KEPT:
                del self._outputs[next(iter(self._outputs))]

    def liveliness(self, name: str, change: LivelinessChange) -> None:
        """Component ``name``'s token came or went."""
        self._alive[name] = change.alive
        if change.alive:
            self._lost_said.discard(name)
        elif name not in self._lost_said:
            self._on_lost(name)
        self._arrived.set()

    async def wait(self, request: Await) -> Answered | None:
        """What ``request.component`` published for ``request.message``, in its order, once its frontier has
        passed it; None when it went away (or held its token without answering for :data:`ANSWER_TIMEOUT_S`)."""
        name, message = request.component, request.message
        consumed = (request.key, message.source, message.seq)
        try:
            async with asyncio.timeout(ANSWER_TIMEOUT_S):
                while True:
                    frontier = self._frontiers[name].get(consumed)
                    if frontier is not None and all(self._has(p) for p in frontier.outputs):
                        del self._frontiers[name][consumed]
                        outputs = [self._outputs.pop((p.source, p.seq)) for p in frontier.outputs]
                        return Answered(outputs, frontier.reply)
                    if not self._alive[name]:
                        break
                    self._arrived.clear()
                    await self._arrived.wait()
        except TimeoutError:
            log.warning("apart_unanswered", component=name, key=request.key, seq=message.seq)
        self._lost_said.add(name)
        return None

    def claim_loss(self, name: str) -> bool:
        """Whether the loop is still to be told that ``name`` went away (once per going; not if it is back)."""
        if self._alive[name] or name in self._lost_said:
            return False
        self._lost_said.add(name)
        return True

    def _has(self, produced: Produced) -> bool:
        got = self._outputs.get((produced.source, produced.seq))
        return got is not None and got[0] == produced.key


async def follow_apart(bus: Bus, apart: ApartOutputs, ready: Callable[[], None]) -> None:
    """Feed ``apart`` from the bus until cancelled: the components' outputs and frontiers, and their tokens."""
    keys = bus.keys
    async with contextlib.AsyncExitStack() as stack:
        stream = await stack.enter_async_context(bus.subscribe(*(keys.of(k) for k in apart.keys)))
        watches = {n: await stack.enter_async_context(bus.watch_alive(keys.alive(n))) for n in apart.names}
        async with asyncio.TaskGroup() as group:
            for name, watch in watches.items():
                group.create_task(_watch(name, watch, apart))
            ready()
            async for sample in stream:
                apart.take(sample, keys.relative(sample.key))


async def _watch(name: str, watch: Any, apart: ApartOutputs) -> None:
    async for change in watch:
        apart.liveliness(name, change)
