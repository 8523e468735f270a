"""Following the model from outside the loop: a replica kept by applying every announced change with ``apply``."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable

import structlog

from runtime.messages import ModelChange
from runtime.model.knowledge import Knowledge, apply
from runtime.ports import Bus
from runtime.receive import received

__all__ = ["Replica", "follow_model"]

ChangeHandler = Callable[[Knowledge, ModelChange], Awaitable[None]]


class Replica:
    """A copy of the model rebuilt from ``model/changes`` (in version order, each at its operation's time)."""

    def __init__(self) -> None:
        self.model = Knowledge()

    def apply(self, change: ModelChange) -> Knowledge:
        """Apply one announced change; return the model after it."""
        self.model = apply(self.model, change.operation, change.op_sim_time)
        return self.model


async def follow_model(bus: Bus, component: str, on_change: ChangeHandler, ready: asyncio.Event | None = None) -> None:
    """Call ``on_change(replica, change)`` for every ``model/changes`` message, in order, until cancelled."""
    log = structlog.get_logger(component=component)
    replica = Replica()
    async with bus.subscribe(bus.keys.key("model", "changes")) as inbox:
        if ready is not None:
            ready.set()
        async for _, change in received(inbox, ModelChange, log):
            await on_change(replica.apply(change), change)
