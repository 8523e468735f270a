"""Running a pure step function: step, count, heartbeat; bad input is logged and counted, never fatal.

Probes and gauges are both stages: a synchronous ``step(message) -> list[(layer/name, message)]`` with no I/O,
fed every message on one key in order. :class:`StageRunner` wraps one for the loop (``runtime/loop/dataflow.py``), which
feeds it live and in replay alike; ``run_stage`` feeds one alone from a bus (tests of a single stage).
"""

from __future__ import annotations

import asyncio
from typing import Protocol

import structlog

from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.errors import InputError
from arcus.runtime.messages import Heartbeat, Message, decode
from arcus.runtime.ports import Bus

__all__ = ["HEARTBEAT_PERIOD_S", "Stage", "StageRunner", "run_stage"]

#: Sim seconds between a stage's heartbeats.
HEARTBEAT_PERIOD_S = 10.0


class Stage(Protocol):
    """A pure component fed by one input key (see ``probes/base.py`` for the lifecycle)."""

    @property
    def name(self) -> str:
        """The component's name (its ``source`` on the bus)."""
        ...

    @property
    def layer(self) -> str:
        """The layer it publishes in (``probe``, ``gauge``)."""
        ...

    @property
    def input_key(self) -> str:
        """The ``layer/name`` it consumes."""
        ...

    @property
    def input_type(self) -> type[Message]:
        """The message type of its input."""
        ...

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Return what to publish for one input (``layer/name`` relative keys); raise InputError if bad."""
        ...


class StageRunner:
    """One stage with its counts: a rejected input (InputError, or any fault of the step) is logged and dropped.

    Every ``HEARTBEAT_PERIOD_S`` sim seconds it adds a heartbeat with received and rejected counts.
    """

    def __init__(self, stage: Stage) -> None:
        self.stage = stage
        self.name = stage.name
        self.received = 0
        self.rejected = 0
        self._next_heartbeat = 0.0
        self._log = structlog.get_logger(component=stage.name)
        self.rejections = RejectionLog(self._log, "input_rejected")

    def reject(self, key: str, source: str, error: str) -> None:
        """Count and log (rate-limited) an input that could not be used (it did not parse, or the step refused it)."""
        self.rejected += 1
        self.rejections.rejected(key, source, error)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Return the stage's outputs for ``message`` (none if it is rejected), then a heartbeat when one is due."""
        self.received += 1
        key = self.stage.input_key
        try:
            outputs = list(self.stage.step(message))
        except InputError as exc:
            self.reject(key, message.source, str(exc))
            return []
        except Exception as exc:  # a fault on one input is that input's failure, never the loop's
            self._log.exception("step_failed", key=key, source=message.source, seq=message.seq)
            self.reject(key, message.source, f"{type(exc).__name__}: {exc}")
            return []
        if message.sim_time >= self._next_heartbeat:
            self._next_heartbeat = message.sim_time + HEARTBEAT_PERIOD_S
            beat = Heartbeat(sim_time=message.sim_time, received=self.received, rejected=self.rejected)
            outputs.append((f"{self.stage.layer}/heartbeat", beat))
        return outputs


async def run_stage(bus: Bus, stage: Stage, ready: asyncio.Event | None = None) -> None:
    """Feed ``stage`` alone from ``bus`` until cancelled (the daemon runs stages inside the loop instead)."""
    runner = StageRunner(stage)
    key_expr = bus.keys.of(stage.input_key)
    async with bus.alive(stage.name), bus.subscribe(key_expr) as inbox:
        if ready is not None:
            ready.set()
        async for sample in inbox:
            try:
                message = decode(stage.input_type, sample.payload, sample.key)
            except InputError as exc:
                runner.received += 1
                runner.reject(sample.key, "", str(exc))
                continue
            for relative, out in runner.step(message):
                await bus.publish(bus.keys.of(relative), out, stage.name)
