"""The live driver: runs the loop (:mod:`arcus.runtime.loop.dataflow`) over a Bus, one input at a time.

:func:`run_loop` subscribes to the robot's telemetry, serves ``mission/start`` and ``model/snapshot``, watches the
robot's (and any component apart's) liveliness, and feeds the loop in the one order; its driver publishes what the
loop's flows yield, asks the robot, offloads slow work to threads and waits for the components apart.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable
from typing import Any

from arcus.runtime import ports
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import decoded, sample_source
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.loop.apart import ApartOutputs, follow_apart
from arcus.runtime.loop.dataflow import DAEMON, FLEET_KEY, START_KEY, TELEMETRY, Loop, build_loop, log
from arcus.runtime.loop.flow import Driver, Flow, Publish, Query, run_flow_async
from arcus.runtime.loop.order import TelemetryOrder
from arcus.runtime.messages import ROBOT, EffectReply, FleetFact, Message, MissionStart, Tick, decode
from arcus.runtime.ports import Bus, Sample
from arcus.runtime.settings import ArcusSettings
from arcus.tactics.base import NO_ANSWER

__all__ = ["JOIN_GRACE_S", "ask", "run_loop"]

#: Ticks between a fleet fact and the loops that take it in (docs/fleet.md). A fact stamped tick T (the last marker
#: its loop had fed) was published before that loop consumed tick T + 2; the fleet's gate releases no robot's tick
#: T + 2 before then, so every other loop has heard it before its own tick T + 3, whatever the wall clock did.
FACT_LAG_TICKS = 3
#: How long a mission start waits for a component apart whose token has not reached the daemon yet (wall seconds):
#: one that has just started may be up before its token is seen here. Only the refusal waits; no decision does.
JOIN_GRACE_S = 3.0


class _LiveDriver:
    """Runs the loop's flows against a Bus: publishes, queries the robot, offloads to threads."""

    def __init__(self, bus: Bus, loop: Loop, apart: ApartOutputs | None = None) -> None:
        self.bus = bus
        self.loop = loop
        self.apart = apart  # the components in processes of their own, what they published and how far they are
        self._answer: Driver[Awaitable[Any]] = Driver(
            publish=self._publish,
            query=self._query,
            offload=lambda request: asyncio.to_thread(request.work),
            wait=apart.wait if apart is not None else None,
        )

    async def execute(self, flow: Flow[Any]) -> Any:
        return await run_flow_async(flow, self._answer)

    async def _publish(self, request: Publish) -> None:
        await self.bus.publish(self.bus.keys.of(request.key), request.message, request.message.source)

    async def _query(self, request: Query) -> EffectReply:
        return await ask(self.bus, request)


async def ask(bus: Bus, request: Query) -> EffectReply:
    """Ask the robot ``request`` over ``bus``: its reply, or a failed one saying why none came (recorded as is)."""
    try:
        sample = await bus.query(bus.keys.of(request.key), request.request, request.timeout_s)
        return decode(EffectReply, sample.payload, sample.key)
    except (BusError, InputError) as exc:
        return EffectReply(sim_time=request.request.sim_time, ok=False, cause=NO_ANSWER, message=str(exc))


async def run_loop(
    bus: Bus,
    env: EnvMap,
    settings: ArcusSettings,
    ready: asyncio.Event | None = None,
    *,
    clock: ports.Clock,
    apart: frozenset[str] = frozenset(),
) -> None:
    """Run the loop on ``bus`` until cancelled: robot telemetry in, decisions out, one input at a time.

    ``clock`` is the wall clock the composition root hands in (only ``*_wall_*`` fields and planning time read it).
    ``apart`` names the components running in processes of their own (:mod:`arcus.runtime.loop.apart`): the loop
    waits for them, and starts no mission while one is missing.

    ``ready`` is set once it subscribes and serves ``mission/start`` and ``model/snapshot``. An input that fails
    (it does not parse, or a component faults on it) is logged with its key and source and dropped; the loop goes
    on. On the way out, a graph of ours still running on the robot is cancelled.
    """
    loop = build_loop(env, settings, clock, apart)
    keys = bus.keys
    inputs: asyncio.Queue[tuple[str, Any, asyncio.Future[Any] | None]] = asyncio.Queue()
    outputs = ApartOutputs(apart, lambda name: inputs.put_nowait(("component-lost", name, None))) if apart else None
    driver = _LiveDriver(bus, loop, outputs)

    async def start_handler(sample: Sample) -> Message:
        try:
            request = decode(MissionStart, sample.payload, sample.key)
        except InputError as exc:  # one line per source for the first few, then counts: never one per request
            loop.refused_starts.rejected(START_KEY, sample_source(sample.payload), str(exc), now=loop.sim_time)
            return EffectReply(sim_time=loop.sim_time, ok=False, cause="bad-spec", message=str(exc))
        done: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        await inputs.put(("start", request, done))
        return await done  # type: ignore[no-any-return]

    async def snapshot_handler(_sample: Sample) -> Message:
        return loop.manager.snapshot()

    async def forward(telemetry: Any) -> None:
        async for sample in telemetry:
            await inputs.put(("sample", sample, None))

    async def watch(robot: Any) -> None:
        async for change in robot:
            if not change.alive:
                await inputs.put(("lost", None, None))

    async with contextlib.AsyncExitStack() as stack:
        await stack.enter_async_context(bus.alive(DAEMON))
        for name in loop.components:
            await stack.enter_async_context(bus.alive(name))
        telemetry = await stack.enter_async_context(bus.subscribe(keys.key("sim", "*")))
        robot = await stack.enter_async_context(bus.watch_alive(keys.alive(ROBOT)))
        await stack.enter_async_context(bus.serve(keys.of(START_KEY), start_handler))
        await stack.enter_async_context(bus.serve(keys.key("model", "snapshot"), snapshot_handler))
        if settings.fleet.sharing:
            await stack.enter_async_context(_hear_fleet(bus, settings.robot, inputs))
        group = await stack.enter_async_context(asyncio.TaskGroup())
        tasks = [group.create_task(forward(telemetry)), group.create_task(watch(robot))]
        if outputs is not None:
            following = asyncio.Event()
            tasks.append(group.create_task(follow_apart(bus, outputs, following.set)))
            await following.wait()
        if ready is not None:
            ready.set()
        rejections = RejectionLog(log, "input_rejected")
        try:
            await _consume(driver, inputs, rejections)
        finally:
            rejections.flush()
            loop.rejections.flush()
            loop.refused_starts.flush()
            for runner in loop.stages:
                runner.rejections.flush()
            for task in tasks:
                task.cancel()
            if loop.executor.running_graph or loop.executor.name in loop.apart:
                with contextlib.suppress(TimeoutError, asyncio.CancelledError, BusError):
                    async with asyncio.timeout(3.0):
                        await driver.execute(loop.stop())


def _hear_fleet(bus: Bus, robot: str, inputs: asyncio.Queue[Any]) -> contextlib.AbstractAsyncContextManager[None]:
    """Put the other robots' fleet facts into ``inputs`` as they are heard (the publishing thread for this session's
    own, Zenoh's for others': into the queue in the order heard); one that does not parse is logged and dropped."""
    running = asyncio.get_running_loop()
    rejections = RejectionLog(log, "fleet_fact_rejected")

    def heard(sample: Sample) -> None:
        fact = decoded(sample, FleetFact, rejections)
        if fact is not None and fact.robot != robot:
            running.call_soon_threadsafe(inputs.put_nowait, ("fleet", fact, None))

    return bus.listen(bus.keys.of(FLEET_KEY), heard)


async def _consume(
    driver: _LiveDriver,
    inputs: asyncio.Queue[tuple[str, Any, asyncio.Future[Any] | None]],
    rejections: RejectionLog,
) -> None:
    """Take inputs one at a time. In lockstep, the robot's messages are held until the marker that ends their tick
    comes: then the loop's queries reach the robot while it waits on that marker, and never race the harness's
    release of the one before."""
    loop = driver.loop
    keys = driver.bus.keys
    order = TelemetryOrder()
    lockstep = loop.settings.timing.mode == "lockstep"
    batch: list[tuple[str, Message]] = []
    facts: list[FleetFact] = []  # heard from the fleet, not yet due
    while True:
        kind, item, done = await inputs.get()
        try:
            if kind == "fleet":
                facts.append(item)
                if not lockstep:  # free timing: taken in as it comes (no tick to tie it to)
                    facts = await _take_facts(driver, facts, None)
                continue
            if kind == "start":
                missing = await driver.apart.present(JOIN_GRACE_S) if driver.apart is not None else []
                if missing:  # not recorded: the loop has not seen it
                    why = f"{', '.join(missing)} not running (arcus component NAME --run {keys.run_id})"
                    loop.refused_starts.rejected(START_KEY, item.source, why, now=loop.sim_time)
                    reply = EffectReply(sim_time=loop.sim_time, ok=False, cause="component-missing", message=why)
                else:
                    reply = await driver.execute(loop.start(item))
                if done is not None and not done.done():
                    done.set_result(reply)
                continue
            if kind == "lost":
                await driver.execute(loop.robot_lost())
                continue
            if kind == "component-lost":
                if driver.apart is not None and driver.apart.claim_loss(item):
                    await driver.execute(loop.component_lost(item))
                continue
            sample: Sample = item
            key = keys.relative(sample.key)
            cls = TELEMETRY.get(key)
            if cls is None:
                continue
            message = decoded(sample, cls, rejections, now=loop.sim_time)
            if message is None:
                continue
            if message.source != ROBOT:
                rejections.rejected(sample.key, message.source, "not the robot's", now=loop.sim_time)
                continue
            batch += order.push(key, message)
            ends = [i for i, (_, m) in enumerate(batch) if isinstance(m, Tick)] if lockstep else [len(batch) - 1]
            if not ends:
                continue
            ready, batch = batch[: ends[-1] + 1], batch[ends[-1] + 1 :]
            for n, (in_order_key, in_order) in enumerate(ready):
                if facts and lockstep and (n == 0 or isinstance(ready[n - 1][1], Tick)):  # a tick's first message
                    tick = next(m.tick for _, m in ready[n:] if isinstance(m, Tick))
                    facts = await _take_facts(driver, facts, tick)
                try:
                    await driver.execute(loop.feed(in_order_key, in_order))
                except Exception as exc:  # one input's failure, never the daemon's
                    log.exception("input_failed", key=in_order_key, seq=in_order.seq, error=f"{type(exc).__name__}")
        except Exception as exc:  # one input's failure, never the daemon's
            log.exception("input_failed", key=getattr(item, "key", kind), error=f"{type(exc).__name__}: {exc}")
            if done is not None and not done.done():
                done.set_exception(exc)


async def _take_facts(driver: _LiveDriver, facts: list[FleetFact], tick: int | None) -> list[FleetFact]:
    """Take in the fleet facts due before the robot's ``tick`` (all of them, None), in the fleet's order (tick,
    robot, seq); return those not yet due."""
    due = [f for f in facts if tick is None or f.tick + FACT_LAG_TICKS <= tick]
    for fact in sorted(due, key=lambda f: (f.tick, f.robot, f.seq)):
        await driver.execute(driver.loop.fleet_fact(fact))
    return [f for f in facts if f not in due]
