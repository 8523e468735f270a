"""The robot process: PyBullet on its own thread, telemetry out and effects in over the bus.

``serve_robot`` runs until cancelled. All PyBullet calls happen on one dedicated thread, which steps while a
graph runs and waits for orders otherwise; the event loop only moves messages.

In lockstep (``timing.mode``, the default of ``arcus run``) the thread steps one tick (``timing.tick_s``) at a
time: after each tick, and after any effect that published something, it publishes a ``sim/tick`` marker behind
its telemetry and steps no further until the marker comes back released (``lockstep/release``, or the daemon's
``lockstep/consumed`` when no harness takes part). It still executes effects and perturbations while it waits, in
the order they come, so where a decision or a perturbation lands in sim time depends on the messages only. In free
timing it steps as fast as it can (or at ``real_time_factor``), as a robot would.

The physics thread publishes its telemetry itself (``Bus.publish_now``), and lockstep's release reaches it straight
from the bus's receiving thread (``Bus.listen``): a tick costs no hop through the event loop, whose thread serves the
effect and perturbation queryables and the liveliness tokens.

The robot watches the daemon's liveliness token (``alive/daemon``): once seen, if it goes (the daemon stopped,
crashed or was killed), the robot cancels its graph and stops (reason ``daemon-lost``) rather than drive on
unsupervised; it stays up and obeys the next daemon. Every perturbation request it answers is reported on
``perturb/report`` with who asked (``arcus.runtime.bus.security.requester_of``: the key it was asked on names the
requester, and on a secured run the hub has checked it).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import structlog

from arcus.robot_sim import COMPONENT, DAEMON, QUERYABLES, REPORTER
from arcus.robot_sim.engine import Output, SimEngine
from arcus.robot_sim.pybullet_world import PyBulletWorld
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import sample_source
from arcus.runtime.bus.security import requester_of
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.errors import InputError
from arcus.runtime.messages import (
    Cancel,
    EffectReply,
    Message,
    PerturbReport,
    PlaceObstacle,
    RemoveObstacle,
    SetBattery,
    Tick,
    decode,
)
from arcus.runtime.ports import Bus, Sample
from arcus.runtime.settings import SimSettings, TimingSettings

__all__ = ["COMPONENT", "serve_robot"]

_STEPS_PER_BATCH = 20
_IDLE_WAIT_S = 0.05

log = structlog.get_logger(component=COMPONENT)


_Command = tuple[str, Message, "concurrent.futures.Future[EffectReply] | None"]
#: Each command's name -> the engine's method that runs it (its reply, and what it wants published).
_Handlers = dict[str, Callable[[Any], tuple[EffectReply, list[Output]]]]
_RELEASE = "release"
_DAEMON_LOST = "daemon_lost"
#: The reason on the instruction the robot cancels when the daemon's token goes.
DAEMON_LOST_REASON = "daemon-lost"


class _Pace:
    """Holds sim time to at most ``factor`` times the wall clock (0: no cap). Pacing only: no decision reads it."""

    def __init__(self, factor: float) -> None:
        self._factor = factor
        self._origin: tuple[float, float] | None = None  # (sim, wall) when the current stretch of running began

    def hold(self, sim_time: float, running: bool) -> None:
        if self._factor <= 0:
            return
        if not running:
            self._origin = None
            return
        if self._origin is None:
            self._origin = (sim_time, time.monotonic())
        ahead = self._origin[1] + (sim_time - self._origin[0]) / self._factor - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)


@dataclass
class _Markers:
    """Lockstep's markers on the physics thread: the tick, the markers sent at it, the one not yet released, and
    whether effects published something since the last one."""

    tick: int = 0
    rounds: int = 0  # markers sent at this tick
    waiting: tuple[int, int] | None = None  # the marker not yet released
    dirty: bool = False  # published something since the last marker


class _PhysicsThread(threading.Thread):
    """Owns the world and the engine; takes commands from a queue and publishes what they and the steps output."""

    def __init__(
        self,
        env: EnvMap,
        settings: SimSettings,
        publish: Callable[[list[Output]], None],
        timing: TimingSettings | None,
    ) -> None:
        super().__init__(name="physics", daemon=True)
        self._env = env
        self._settings = settings
        self._publish = publish
        self._lockstep = timing is not None and timing.mode == "lockstep"
        self._tick_steps = max(1, round((timing.tick_s if timing else 0.1) / settings.time_step_s))
        self.commands: queue.Queue[_Command] = queue.Queue()
        self.stopping = threading.Event()
        self.started_ok = concurrent.futures.Future[None]()
        self.finished = concurrent.futures.Future[None]()  # its exception is the thread's fault (a publish failed)

    def run(self) -> None:
        try:
            world = PyBulletWorld(self._env, self._settings.time_step_s, walls=self._settings.walls)
        except Exception as exc:
            self.started_ok.set_exception(exc)
            return
        try:
            self._serve(world)
        except Exception as exc:
            outcome: BaseException | None = exc
        else:
            outcome = None
        finally:
            world.close()
        if self.finished.set_running_or_notify_cancel():  # False: serve_robot was cancelled and stopped waiting
            if outcome is None:
                self.finished.set_result(None)
            else:
                self.finished.set_exception(outcome)

    def _serve(self, world: PyBulletWorld) -> None:
        engine = SimEngine(world, self._env, self._settings)
        handlers: _Handlers = {
            "reset": engine.reset,
            "run_graph": engine.run_graph,
            "set_config": engine.set_config,
            "cancel": engine.cancel,
            "place_obstacle": engine.place_obstacle,
            "remove_obstacle": engine.remove_obstacle,
            "set_battery": engine.set_battery,
            _DAEMON_LOST: lambda request: engine.cancel(request, DAEMON_LOST_REASON),
        }
        self.started_ok.set_result(None)
        pace = _Pace(self._settings.real_time_factor)
        marks = _Markers()
        while not self.stopping.is_set():
            can_step = engine.running and marks.waiting is None
            try:
                command = self.commands.get(timeout=0 if can_step else _IDLE_WAIT_S)
            except queue.Empty:
                command = None
            while command is not None:
                self._obey(command, handlers, marks)
                try:
                    command = self.commands.get_nowait()
                except queue.Empty:
                    command = None
            if self._lockstep:
                self._step_tick(engine, pace, marks)
            else:
                self._step_batch(engine, pace)

    def _obey(
        self,
        command: _Command,
        handlers: _Handlers,
        marks: _Markers,
    ) -> None:
        """One command: a release frees the marker it names; an effect runs, publishes and answers its future."""
        name, request, future = command
        if name == _RELEASE:
            assert isinstance(request, Tick)
            if marks.waiting == (request.tick, request.round):
                marks.waiting = None
            return
        assert future is not None
        try:
            reply, outputs = handlers[name](request)
        except Exception as exc:  # a fault in one command is that command's error, not the robot's
            log.exception("effect_failed", effect=name)
            future.set_exception(exc)
            return
        if name == "reset":
            marks.tick, marks.rounds, marks.waiting = 0, 0, None
        if outputs:
            try:
                self._publish(outputs)
            except Exception as exc:  # the bus is gone: the robot cannot go on (serve_robot raises)
                future.set_exception(exc)
                raise
            marks.dirty = True
        future.set_result(reply)

    def _step_tick(self, engine: SimEngine, pace: _Pace, marks: _Markers) -> None:
        """Lockstep: a marker after effects that published, else one tick of steps and its marker (none while a
        marker waits for its release, or no graph runs)."""
        if marks.waiting is not None:
            return
        if marks.dirty:  # effects published something: the loop sees it before the robot steps on
            marks.waiting, marks.rounds, marks.dirty = (marks.tick, marks.rounds), marks.rounds + 1, False
            self._publish([("sim/tick", Tick(sim_time=engine.sim_time, tick=marks.tick, round=marks.waiting[1]))])
            return
        if not engine.running:
            return
        for _ in range(self._tick_steps):
            if not engine.running:
                break
            # Each step's telemetry leaves as it is made, not at the tick's end: the loop decodes (and the
            # recorder writes) it while the rest of the tick steps, on the other core. The loop still acts
            # only once the marker behind it arrives, so nothing it decides moves.
            if outputs := engine.step():
                self._publish(outputs)
        marks.tick, marks.rounds = marks.tick + 1, 1
        marks.waiting = (marks.tick, 0)
        self._publish([("sim/tick", Tick(sim_time=engine.sim_time, tick=marks.tick, round=0))])
        pace.hold(engine.sim_time, engine.running)

    def _step_batch(self, engine: SimEngine, pace: _Pace) -> None:
        """Free timing: up to a batch of steps, published together."""
        batch = []
        for _ in range(_STEPS_PER_BATCH):
            if not engine.running:
                break
            batch += engine.step()
        if batch:
            self._publish(batch)
        pace.hold(engine.sim_time, engine.running)
        if batch:
            time.sleep(0)  # free timing: let the queryables' thread take effects in between batches


async def serve_robot(
    bus: Bus,
    env: EnvMap,
    settings: SimSettings,
    ready: asyncio.Event | None = None,
    timing: TimingSettings | None = None,
) -> None:
    """Run the robot on ``bus`` until cancelled; sets ``ready`` once its queryables answer.

    ``timing`` None (or mode free) steps freely; in lockstep the robot waits at each tick for ``timing.release_on``.
    A bus that says it is ``secured`` (a member of a run's hub) has had each perturbation's requester checked.
    """
    keys = bus.keys
    physics = _PhysicsThread(env, settings, _publisher(bus), timing)
    physics.start()
    await asyncio.wrap_future(physics.started_ok)
    answers = _Answers(bus, physics)
    try:
        async with contextlib.AsyncExitStack() as stack:
            for layer, name, cls in QUERYABLES:
                key = keys.key(layer, name)
                if layer == "perturb":
                    handler = answers.perturbation(name, cls)
                    await stack.enter_async_context(bus.serve(key, handler))
                    await stack.enter_async_context(bus.serve(f"{key}/*", handler))  # perturb/<name>/<identity>
                else:
                    await stack.enter_async_context(bus.serve(key, answers.effect(name, cls)))
            if timing is not None and timing.mode == "lockstep":
                await stack.enter_async_context(bus.listen(keys.key("lockstep", timing.release_on), answers.release))
            daemon = await stack.enter_async_context(bus.watch_alive(keys.alive(DAEMON)))
            watcher = asyncio.create_task(answers.supervised(daemon))
            await stack.enter_async_context(bus.alive(COMPONENT))
            try:
                log.info("robot_ready", run=keys.run_id)
                if ready is not None:
                    ready.set()
                await asyncio.wrap_future(physics.finished)  # until cancelled, or the physics thread fails
            finally:
                watcher.cancel()
                await asyncio.gather(watcher, return_exceptions=True)
                answers.rejections.flush()
    finally:
        physics.stopping.set()
        await asyncio.to_thread(physics.join, 5.0)


def _publisher(bus: Bus) -> Callable[[list[Output]], None]:
    """What the physics thread publishes with (it calls it on its own thread)."""
    keys = bus.keys
    full_keys: dict[str, str] = {}

    def publish(batch: list[Output]) -> None:
        """On the physics thread: each output under the run's keys, in order (one seq count for the robot)."""
        for relative, message in batch:
            key = full_keys.get(relative)
            if key is None:
                key = full_keys[relative] = keys.key(*relative.split("/", 1))
            bus.publish_now(key, message, COMPONENT)

    return publish


class _Answers:
    """What the robot's queryables and listeners do with a sample: decode it (a bad one is rejected and logged), hand
    it to the physics thread and await its reply, report each perturbation it answered, and cancel the graph when
    the daemon's token goes."""

    def __init__(self, bus: Bus, physics: _PhysicsThread) -> None:
        self._bus = bus
        self._keys = bus.keys
        self._physics = physics
        self._checked = bool(getattr(bus, "secured", False))
        self.rejections = RejectionLog(log, "effect_rejected")

    async def _execute(self, name: str, request: Message) -> EffectReply:
        future = concurrent.futures.Future[EffectReply]()
        self._physics.commands.put((name, request, future))
        return await asyncio.wrap_future(future)

    def _decoded(self, cls: type[Message], sample: Sample) -> Message | EffectReply:
        try:
            return decode(cls, sample.payload, sample.key)
        except InputError as exc:
            self.rejections.rejected(sample.key, sample_source(sample.payload), str(exc))
            return EffectReply(sim_time=0.0, ok=False, cause="bad-request", message=str(exc))

    def effect(self, name: str, cls: type[Message]) -> Callable[[Sample], Any]:
        """The handler of effect ``name``'s queryable."""

        async def handle(sample: Sample) -> EffectReply:
            request = self._decoded(cls, sample)
            return request if isinstance(request, EffectReply) else await self._execute(name, request)

        return handle

    def perturbation(self, name: str, cls: type[Message]) -> Callable[[Sample], Any]:
        """The handler of perturbation ``name``'s queryables (``perturb/<name>`` and ``perturb/<name>/<identity>``)."""

        async def handle(sample: Sample) -> EffectReply:
            return await self._perturb(name, cls, sample)

        return handle

    async def _perturb(self, name: str, cls: type[Message], sample: Sample) -> EffectReply:
        relative = self._keys.relative(sample.key)
        requester = requester_of(relative)
        if requester is None or relative.split("/")[1] != name:
            error = f"ask on perturb/{name} or perturb/{name}/<identity>, not {relative}"
            self.rejections.rejected(sample.key, sample_source(sample.payload), error)
            return EffectReply(sim_time=0.0, ok=False, cause="bad-request", message=f"{sample.key}: {error}")
        request = self._decoded(cls, sample)
        if isinstance(request, EffectReply):
            return request
        reply = await self._execute(name, request)
        report = _report(name, request, reply, requester, self._checked)
        try:
            await self._bus.publish(self._keys.key("perturb", "report"), report, REPORTER)
        except Exception:  # the perturbation was applied; a report that cannot leave is logged, not raised
            log.exception("perturb_report_failed", effect=name, requester=requester)
        log.info("perturbed", effect=name, requester=requester, checked=self._checked, ok=reply.ok, cause=reply.cause)
        return reply

    def release(self, sample: Sample) -> None:
        """On the bus's receiving thread: a release goes straight to the physics thread (no hop to the loop)."""
        try:
            marker = decode(Tick, sample.payload, sample.key)
        except InputError as exc:
            self.rejections.rejected(sample.key, sample_source(sample.payload), str(exc))
            return
        self._physics.commands.put((_RELEASE, marker, None))

    async def supervised(self, daemon: Any) -> None:
        """Cancel the graph whenever the daemon's token goes (it is back when it comes again)."""
        async for change in daemon:
            if change.alive:
                continue
            log.warning("daemon_lost", token=change.key)
            with contextlib.suppress(Exception):
                await self._execute(_DAEMON_LOST, Cancel(sim_time=0.0))


def _report(name: str, request: Message, reply: EffectReply, requester: str, checked: bool) -> PerturbReport:
    """The robot's record of one perturbation it answered: what was asked, by whom, and its answer."""
    where: dict[str, Any] = {}
    if isinstance(request, PlaceObstacle):
        where = {"x": request.x, "y": request.y, "obstacle_id": reply.obstacle_id}
    elif isinstance(request, RemoveObstacle):
        where = {"obstacle_id": request.obstacle_id}
    elif isinstance(request, SetBattery):
        where = {"charge_mwh": request.charge_mwh}
    return PerturbReport(
        sim_time=reply.sim_time,
        requester=requester,
        checked=checked,
        effect=name,  # type: ignore[arg-type]
        kind="battery" if name == "set_battery" else "obstacle",
        ok=reply.ok,
        cause=reply.cause,
        message=reply.message,
        **where,
    )
