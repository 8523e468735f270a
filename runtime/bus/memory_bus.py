"""MemoryBus: an in-process bus for unit tests of one component. Live runs and integration tests use ZenohBus."""

from __future__ import annotations

import asyncio
import contextlib
import fnmatch
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

from arcus.runtime.bus.inbox import Inbox, Subscription
from arcus.runtime.errors import BusError
from arcus.runtime.messages import Keys, Message
from arcus.runtime.ports import LivelinessChange, QueryHandler, Sample

__all__ = ["MemoryBus", "key_matches"]


def key_matches(key_expr: str, key: str) -> bool:
    """Return whether ``key`` matches a Zenoh key expression (``*`` one chunk, ``**`` any number)."""
    pattern, names = key_expr.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(pattern):
            return j == len(names)
        if pattern[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(names) + 1))
        return j < len(names) and fnmatch.fnmatchcase(names[j], pattern[i]) and match(i + 1, j + 1)

    return match(0, 0)


class MemoryBus:
    """Delivers every publish to matching subscribers in the same process, in publish order."""

    def __init__(self, keys: Keys) -> None:
        self.keys = keys
        self._subs: list[tuple[str, Subscription[Any]]] = []
        self._listeners: list[tuple[str, Callable[[Sample], None]]] = []
        self._servers: dict[str, QueryHandler] = {}
        self._tokens: set[str] = set()
        self._watchers: list[tuple[str, Subscription[Any]]] = []
        self._seq: dict[str, int] = {}
        self.published: list[Sample] = []

    async def __aenter__(self) -> MemoryBus:
        return self

    async def __aexit__(self, *exc: object) -> None:
        return None

    async def publish(self, key: str, message: Message, source: str) -> Message:
        """Deliver ``message`` to every matching subscriber (``seq`` as ``ZenohBus`` sets it)."""
        return self.publish_now(key, message, source)

    def publish_now(self, key: str, message: Message, source: str) -> Message:
        """:meth:`publish` from any thread."""
        seq = message.seq or self._seq.get(source, 0) + 1
        self._seq[source] = max(seq, self._seq.get(source, 0))
        sent = message.model_copy(update={"seq": seq, "source": source})
        sample = Sample(key, sent.to_bytes(), type(message).SCHEMA, time.time_ns())
        self.published.append(sample)
        for expr, sub in self._subs:
            if key_matches(expr, key):
                sub.inbox.put(sample)
        for expr, callback in list(self._listeners):
            if key_matches(expr, key):
                callback(sample)
        return sent

    @contextlib.asynccontextmanager
    async def listen(self, key_expr: str, callback: Callable[[Sample], None]) -> AsyncIterator[None]:
        """Call ``callback`` with every published sample matching ``key_expr`` (in the publisher's thread)."""
        entry = (key_expr, callback)
        self._listeners.append(entry)
        try:
            yield
        finally:
            self._listeners.remove(entry)

    @contextlib.asynccontextmanager
    async def subscribe(self, key_expr: str, *more: str) -> AsyncIterator[Subscription[Any]]:
        """Receive published samples matching ``key_expr`` or any of ``more``, in one stream."""
        sub = Subscription(Inbox[Sample](asyncio.get_running_loop()))
        entries = [(expr, sub) for expr in (key_expr, *more)]
        self._subs.extend(entries)
        try:
            yield sub
        finally:
            for entry in entries:
                self._subs.remove(entry)
            await sub.aclose()

    async def query(self, key: str, message: Message, timeout: float = 5.0) -> Sample:
        """Call the handler served on ``key``.

        Raises:
            BusError: when nothing serves ``key``.
        """
        handler = self._servers.get(key)
        if handler is None:
            raise BusError(f"no answer on {key}")
        request = Sample(key, message.to_bytes(), type(message).SCHEMA, time.time_ns())
        reply = await asyncio.wait_for(handler(request), timeout)
        return Sample(key, reply.to_bytes(), type(reply).SCHEMA, time.time_ns())

    @contextlib.asynccontextmanager
    async def serve(self, key: str, handler: QueryHandler) -> AsyncIterator[None]:
        """Answer queries on ``key``."""
        self._servers[key] = handler
        try:
            yield
        finally:
            self._servers.pop(key, None)

    @contextlib.asynccontextmanager
    async def alive(self, component: str) -> AsyncIterator[None]:
        """Hold a liveliness token."""
        key = self.keys.alive(component)
        self._tokens.add(key)
        self._notify(key, alive=True)
        try:
            yield
        finally:
            self._tokens.discard(key)
            self._notify(key, alive=False)

    def _notify(self, key: str, *, alive: bool) -> None:
        for expr, sub in self._watchers:
            if key_matches(expr, key):
                sub.inbox.put(LivelinessChange(key, alive))

    @contextlib.asynccontextmanager
    async def watch_alive(self, key_expr: str) -> AsyncIterator[Subscription[Any]]:
        """Receive liveliness changes, present tokens first."""
        entry = (key_expr, Subscription(Inbox[LivelinessChange](asyncio.get_running_loop())))
        for key in sorted(self._tokens):
            if key_matches(key_expr, key):
                entry[1].inbox.put(LivelinessChange(key, True))
        self._watchers.append(entry)
        try:
            yield entry[1]
        finally:
            self._watchers.remove(entry)
            await entry[1].aclose()
