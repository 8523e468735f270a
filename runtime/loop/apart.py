"""Components in processes of their own: the planner on the bus, and the daemon's wait for it.

By default every component is a step of the daemon's one :class:`~arcus.runtime.loop.dataflow.Loop`. A component
*apart* (``arcus component planner``, ``arcus run --apart planner``) runs the same pure step in another process:
it follows the model from ``model/changes`` (a :class:`~arcus.runtime.model.replica.Replica`), takes its input
from the bus (``analysis/problems``), publishes what it decides (``plan/plans``, numbered by itself as the loop
numbers a component's outputs) and then its **frontier** (``frontier/<name>``): the input it has handled and the
``seq`` its outputs for it end at. The daemon's loop, having published the input, waits (a flow's
:class:`~arcus.runtime.loop.flow.Await`) until the frontier passes it and every output up to that ``seq`` has come,
then routes those outputs as its own: the one order of the loop is kept, so the decisions are those of a single
process (docs/architecture.md, "Components apart").

A component apart that goes away (its liveliness token drops) ends the running mission ``other-outcome`` with the
reason; a mission is not started while one is missing.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any

import structlog

from arcus.runtime import ports
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import sample_source
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.loop.flow import Await, Driver, Publish, Query, run_flow_async
from arcus.runtime.messages import (
    EffectReply,
    Frontier,
    Message,
    ModelChange,
    PlanMessage,
    Problem,
    Snapshot,
    SnapshotRequest,
    decode,
)
from arcus.runtime.model.knowledge import Knowledge, apply, knowledge_from_json
from arcus.runtime.planning.component import COMPONENT as PLANNER
from arcus.runtime.planning.component import PlannerComponent
from arcus.runtime.planning.replanner import Replanner
from arcus.runtime.ports import Bus, LivelinessChange, Sample
from arcus.runtime.settings import ArcusSettings

__all__ = ["ApartOutputs", "frontier_key", "run_planner"]

#: What each component apart consumes and publishes (relative keys).
INPUTS = {PLANNER: "analysis/problems"}
OUTPUTS = {PLANNER: {"plan/plans": PlanMessage}}
#: How long the daemon waits for a component apart that holds its token and does not answer (wall seconds): then it
#: counts as gone. Only a hung process gets here; the decisions of a working one never depend on it.
ANSWER_TIMEOUT_S = 120.0
log = structlog.get_logger(component="apart")


def frontier_key(name: str) -> str:
    """Where component ``name`` says how far it has consumed (relative)."""
    return f"frontier/{name}"


class ApartOutputs:
    """The daemon's side: what the components apart published, and how far each has consumed, as it arrives."""

    def __init__(self, names: frozenset[str], on_lost: Callable[[str], None]) -> None:
        self.names = names
        self._on_lost = on_lost  # told when a component's token goes (the loop ends a running mission)
        self._outputs: dict[str, dict[int, tuple[str, Message]]] = {n: {} for n in names}
        self._frontier: dict[str, Frontier | None] = dict.fromkeys(names)
        self._taken: dict[str, int] = dict.fromkeys(names, 0)
        self._alive: dict[str, bool] = dict.fromkeys(names, False)
        self.lost_said: set[str] = set()  # gone, and the loop told (once per going)
        self._arrived = asyncio.Event()
        self.rejections = RejectionLog(log, "apart_rejected")

    def alive(self, name: str) -> bool:
        """Whether ``name`` holds its liveliness token."""
        return self._alive.get(name, False)

    def missing(self) -> list[str]:
        """The components apart not running now."""
        return sorted(n for n in self.names if not self._alive[n])

    def take(self, sample: Sample, relative: str) -> None:
        """One sample of an output or frontier key; anything that does not parse or is not the component's is
        logged with its key and source and dropped."""
        try:
            for name in self.names:
                if relative == frontier_key(name):
                    frontier = decode(Frontier, sample.payload, sample.key)
                    if frontier.source != name:
                        raise InputError(sample.key, "source", f"{frontier.source!r} is not {name!r}")
                    self._frontier[name] = frontier
                elif relative in OUTPUTS[name]:
                    message = decode(OUTPUTS[name][relative], sample.payload, sample.key)
                    if message.source != name:
                        continue  # another component's output on the same key (none today)
                    self._outputs[name][message.seq] = (relative, message)
        except InputError as exc:
            self.rejections.rejected(sample.key, sample_source(sample.payload), str(exc))
            return
        self._arrived.set()

    def liveliness(self, name: str, change: LivelinessChange) -> None:
        """Component ``name``'s token came or went."""
        self._alive[name] = change.alive
        if change.alive:
            self.lost_said.discard(name)
        elif name not in self.lost_said:
            self._on_lost(name)
        self._arrived.set()

    async def wait(self, request: Await) -> list[tuple[str, Message]] | None:
        """What ``request.component`` published for ``request.message``, once its frontier has passed it; None
        when it went away (or held its token without answering for :data:`ANSWER_TIMEOUT_S`)."""
        name, message = request.component, request.message
        try:
            async with asyncio.timeout(ANSWER_TIMEOUT_S):
                while True:
                    frontier = self._frontier[name]
                    if frontier is not None and _passed(frontier, request.key, message):
                        upto = frontier.published_seq
                        outputs = self._outputs[name]
                        if all(s in outputs for s in range(self._taken[name] + 1, upto + 1)):
                            taken = [outputs.pop(s) for s in range(self._taken[name] + 1, upto + 1)]
                            self._taken[name] = upto
                            return taken
                    if not self._alive[name]:
                        break
                    self._arrived.clear()
                    await self._arrived.wait()
        except TimeoutError:
            log.warning("apart_unanswered", component=name, key=request.key, seq=message.seq)
        self.lost_said.add(name)
        return None


def _passed(frontier: Frontier, key: str, message: Message) -> bool:
    return (
        frontier.consumed_key == key
        and frontier.consumed_source == message.source
        and frontier.consumed_seq == message.seq
    )


async def follow_apart(bus: Bus, apart: ApartOutputs, ready: Callable[[], None]) -> None:
    """Feed ``apart`` from the bus until cancelled: the components' outputs and frontiers, and their tokens."""
    keys = bus.keys
    exprs = [keys.key(*frontier_key(n).split("/")) for n in apart.names]
    exprs += [keys.key(*k.split("/")) for n in apart.names for k in OUTPUTS[n]]
    async with contextlib.AsyncExitStack() as stack:
        stream = await stack.enter_async_context(bus.subscribe(*sorted(set(exprs))))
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


# --- the planner's side -------------------------------------------------------------------------------------------


class _Follower:
    """The model from ``model/changes``, applied in version order from a snapshot, and the planner told of each."""

    def __init__(self, model: Knowledge, planner: PlannerComponent) -> None:
        self.model = model
        self._planner = planner
        self._waiting: dict[int, ModelChange] = {}
        self.advanced = asyncio.Event()
        planner.track(model)

    def take(self, change: ModelChange) -> None:
        if change.version <= self.model.version:
            return  # already in the snapshot
        self._waiting[change.version] = change
        while self.model.version + 1 in self._waiting:
            change = self._waiting.pop(self.model.version + 1)
            self.model = apply(self.model, change.operation, change.op_sim_time)
            self._planner.track(self.model)
        self.advanced.set()

    async def reach(self, version: int) -> None:
        """Return once the model is at ``version`` or later."""
        while self.model.version < version:
            self.advanced.clear()
            await self.advanced.wait()


class _Numbered:
    """The planner's own count of what it publishes (``seq``, as the loop numbers a component's outputs), and its
    frontiers' count apart from it (a frontier is no decision)."""

    def __init__(self, bus: Bus, name: str) -> None:
        self._bus = bus
        self._name = name
        self.published = 0
        self._frontiers = 0

    async def output(self, key: str, message: Message) -> None:
        self.published += 1
        await self._send(key, message, self.published)

    async def frontier(self, consumed_key: str, consumed: Message) -> None:
        self._frontiers += 1
        frontier = Frontier(
            sim_time=consumed.sim_time,
            consumed_key=consumed_key,
            consumed_source=consumed.source,
            consumed_seq=consumed.seq,
            published_seq=self.published,
        )
        await self._send(frontier_key(self._name), frontier, self._frontiers)

    async def _send(self, key: str, message: Message, seq: int) -> None:
        out = message.model_copy(update={"seq": seq, "source": self._name})
        await self._bus.publish(self._bus.keys.key(*key.split("/", 1)), out, self._name)


def _no_robot(request: Query) -> EffectReply:
    raise TypeError(f"the planner asks the robot nothing, not {request!r}")


def _no_publish(request: Publish) -> None:
    raise TypeError(f"the planner returns its plan, it does not publish {request!r}")


async def run_planner(
    bus: Bus, env: EnvMap, settings: ArcusSettings, ready: asyncio.Event | None = None, *, clock: ports.Clock
) -> None:
    """Run the planner apart on ``bus`` until cancelled: problems in, plans and frontiers out.

    It starts from the daemon's model snapshot (``model/snapshot``: the daemon must be running), follows every
    change after it, and holds its liveliness token (``alive/planner``) once subscribed, so the daemon starts
    missions only then. A problem that does not parse is logged with its key and source and dropped.
    """
    planner = PlannerComponent(
        Replanner(env, settings.planner, settings.sim.capacity_mwh, settings.sim.charge_rate_mwh_per_s), clock
    )
    keys = bus.keys
    problems_key = INPUTS[PLANNER]
    numbered = _Numbered(bus, PLANNER)
    answer: Driver[Any] = Driver(
        publish=_no_publish, query=_no_robot, offload=lambda request: asyncio.to_thread(request.work)
    )
    rejections = RejectionLog(log, "input_rejected")
    async with contextlib.AsyncExitStack() as stack:
        stream = await stack.enter_async_context(
            bus.subscribe(keys.key("model", "changes"), keys.key(*problems_key.split("/")))
        )
        follower = _Follower(await _snapshot(bus), planner)
        await stack.enter_async_context(bus.alive(PLANNER))
        if ready is not None:
            ready.set()
        problems: asyncio.Queue[Problem] = asyncio.Queue()

        async def solve() -> None:
            while True:
                problem = await problems.get()
                await follower.reach(problem.version)
                try:
                    plan = await run_flow_async(planner.on_problem(problem), answer)
                except Exception as exc:  # one input's failure, never the component's; the daemon is told
                    log.exception("input_failed", key=problems_key, seq=problem.seq, error=type(exc).__name__)
                    plan = None
                if plan is not None:
                    await numbered.output("plan/plans", plan)
                await numbered.frontier(problems_key, problem)

        async with asyncio.TaskGroup() as group:
            group.create_task(solve())
            async for sample in stream:
                relative = keys.relative(sample.key)
                try:
                    if relative == "model/changes":
                        follower.take(decode(ModelChange, sample.payload, sample.key))
                    elif relative == problems_key:
                        problems.put_nowait(decode(Problem, sample.payload, sample.key))
                except InputError as exc:
                    rejections.rejected(sample.key, sample_source(sample.payload), str(exc))


async def _snapshot(bus: Bus) -> Knowledge:
    """The daemon's model now (``model/snapshot``)."""
    try:
        sample = await bus.query(bus.keys.key("model", "snapshot"), SnapshotRequest(sim_time=0.0), 5.0)
    except BusError as exc:
        raise BusError(f"no daemon answers model/snapshot on run {bus.keys.run_id} ({exc})") from exc
    return knowledge_from_json(decode(Snapshot, sample.payload, sample.key).model)
