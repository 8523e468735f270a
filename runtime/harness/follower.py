"""What every harness of a run shares: follow the daemon's model over one subscription, and hold lockstep markers.

A harness (the spec's :class:`~arcus.runtime.harness.driver.PerturbationDriver`, ``serve-cp1``'s gates) keeps a replica
of the model from ``model/changes``, hears the analyzers' problems and the planner's plans, and, in lockstep, takes each
``lockstep/consumed`` marker: once the replica holds the version the marker names, it applies what is due
(:meth:`RunFollower.at_marker`) and only then publishes ``lockstep/release``. So a perturbation lands at the very tick
(and round) at which it was applied, whatever the wall clock did. Zenoh keeps the order of one key's samples, not across
keys: a marker may arrive before the last changes of its tick, so it waits for them (the next tick's changes cannot come
before the release).
"""

from __future__ import annotations

import asyncio

import structlog

from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import decoded
from arcus.runtime.messages import (
    Message,
    ModelChange,
    OpInstruction,
    OpSetCharge,
    Perturbed,
    PlanMessage,
    Problem,
    Tick,
)
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.replica import Replica
from arcus.runtime.ports import Bus

__all__ = ["COMPONENT", "FleetGate", "RunFollower"]

log = structlog.get_logger(component="harness")

COMPONENT = "harness"

_CONSUMES: dict[str, type[Message]] = {
    "model/changes": ModelChange,
    "analysis/problems": Problem,
    "plan/plans": PlanMessage,
    "lockstep/consumed": Tick,
}


class FleetGate:
    """One tick for a fleet (docs/fleet.md): a robot's marker at tick T is released only once every other robot of
    the fleet has been consumed to tick T too (or has left: its mission ended). So no robot steps past a tick before
    the others' loops have decided on it, and what one robot's loop or harness decides at tick T has reached every
    other by a fixed later tick, whatever the wall clock did: an obstacle mirrored into their worlds by their tick
    T + 2 (``FleetWorld``), a fleet fact by their tick T + 3 (``live.FACT_LAG_TICKS``; docs/fleet.md).

    Every robot is a member from the start, at tick -1: the first release waits until every robot has been placed.
    A robot that does not move (no graph) holds the others back: a mission ends, or gives its robot a graph.
    """

    def __init__(self, robots: list[str]) -> None:
        self._at: dict[str, float] = dict.fromkeys(robots, -1.0)
        self._moved = asyncio.Condition()

    async def reach(self, robot: str, tick: int) -> None:
        """``robot``'s loop has consumed ``tick``: return once every other member has too (or left)."""
        async with self._moved:
            self._at[robot] = max(self._at[robot], tick)
            self._moved.notify_all()
            await self._moved.wait_for(lambda: all(t >= tick for r, t in self._at.items() if r != robot))

    async def leave(self, robot: str) -> None:
        """``robot`` takes no further part (its mission ended, or it never started): it holds no one back."""
        async with self._moved:
            self._at[robot] = float("inf")
            self._moved.notify_all()


class RunFollower:
    """Follows a run's model; subclasses act in the hooks. ``applied``: what was published on ``perturb/applied``.

    With a ``gate`` (a fleet), each lockstep release waits for the fleet's tick (:class:`FleetGate`)."""

    def __init__(self, bus: Bus, gate: FleetGate | None = None) -> None:
        self._bus = bus
        self._gate = gate
        self.replica = Replica()
        self._marker: Tick | None = None  # a consumed marker whose changes have not all arrived yet
        self.charge_at = 0.0  # op sim time of the change that last set the model's charge
        self.applied: list[Perturbed] = []
        self.release_sent = asyncio.Event()  # set at each lockstep release

    # --- hooks ---------------------------------------------------------------------------------------------------

    async def at_marker(self, marker: Tick, model: Knowledge) -> None:
        """Apply what is due at this marker (``model`` is at the version it names)."""

    async def on_change(self, model: Knowledge, change: ModelChange) -> None:
        """One model change (``model`` after it)."""

    async def on_problem(self, model: Knowledge, problem: Problem) -> None:
        """A problem the analyzers raised."""

    async def on_plan(self, model: Knowledge, plan: PlanMessage) -> None:
        """A plan the planner made."""

    # --- what subclasses share -----------------------------------------------------------------------------------

    async def record(self, record: Perturbed) -> None:
        """Publish what was done (or skipped) on ``perturb/applied``, and keep it in ``applied``."""
        self.applied.append(record)
        await self._bus.publish(self._bus.keys.key("perturb", "applied"), record, COMPONENT)

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Follow the run until cancelled (``ready`` is set once subscribed)."""
        keys = self._bus.keys
        rejections = RejectionLog(log, "message_rejected")
        try:
            async with self._bus.subscribe(*(keys.key(*k.split("/")) for k in _CONSUMES)) as inbox:
                if ready is not None:
                    ready.set()
                async for sample in inbox:
                    key = keys.relative(sample.key)
                    cls = _CONSUMES.get(key)
                    if cls is None:
                        continue
                    message = decoded(sample, cls, rejections)
                    if message is not None:
                        await self._on_message(key, message)
        finally:
            rejections.flush()

    async def _on_message(self, key: str, message: Message) -> None:
        if isinstance(message, ModelChange):
            model = self.replica.apply(message)
            if isinstance(message.operation, OpSetCharge | OpInstruction):
                self.charge_at = message.op_sim_time
            await self.on_change(model, message)
        elif isinstance(message, Problem):
            await self.on_problem(self.replica.model, message)
        elif isinstance(message, PlanMessage):
            await self.on_plan(self.replica.model, message)
        elif isinstance(message, Tick) and key == "lockstep/consumed":
            self._marker = message
        marker = self._marker
        if marker is not None and self.replica.model.version >= marker.version:
            self._marker = None
            await self.at_marker(marker, self.replica.model)
            if self._gate is not None:
                await self._gate.reach(self._bus.keys.robot, marker.tick)
            release = Tick(sim_time=marker.sim_time, tick=marker.tick, round=marker.round)
            await self._bus.publish(self._bus.keys.key("lockstep", "release"), release, COMPONENT)
            self.release_sent.set()
