"""A thread-to-loop mailbox: other threads put items, one asyncio task takes them.

Producers (zenoh's callback threads, the physics thread) never block: they append under a lock and wake the loop
with ``call_soon_threadsafe`` only when the consumer may be waiting, so a burst of samples costs one wake-up.
A :class:`Subscription` is what both buses hand a subscriber: an inbox to iterate, drain and close.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections import deque
from collections.abc import AsyncIterator
from typing import Generic, TypeVar

__all__ = ["Inbox", "Subscription"]

T = TypeVar("T")


class Inbox(Generic[T]):
    """An unbounded queue fed from any thread and drained by one task on ``loop``."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._items: deque[T] = deque()
        self._lock = threading.Lock()
        self._signalled = False
        self._event = asyncio.Event()
        self._closed = False

    def put(self, item: T) -> None:
        """Add an item; safe from any thread, never blocks on the loop."""
        with self._lock:
            if self._closed:
                return
            self._items.append(item)
            wake = not self._signalled
            self._signalled = True
        if wake:  # a closed loop raises RuntimeError: we are shutting down and nobody will read this
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._event.set)

    def close(self) -> None:
        """Stop accepting items and wake the consumer so its iteration ends."""
        with self._lock:
            self._closed = True
        with contextlib.suppress(RuntimeError):
            self._loop.call_soon_threadsafe(self._event.set)

    async def get(self) -> T | None:
        """Return the next item, waiting for one; None once closed and drained."""
        while True:
            with self._lock:
                if self._items:
                    return self._items.popleft()
                if self._closed:
                    return None
                self._signalled = False
                self._event.clear()
            await self._event.wait()

    def __len__(self) -> int:
        """How many items wait (from any thread: a producer may hold back while it is long)."""
        with self._lock:
            return len(self._items)

    def drain(self) -> list[T]:
        """Return every item waiting now, without waiting."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
            return items

    async def __aiter__(self) -> AsyncIterator[T]:
        while (item := await self.get()) is not None:
            yield item


class Subscription(Generic[T]):
    """A subscriber's stream on either bus: iterate it, take what waits (``drain``), close it (``aclose``)."""

    def __init__(self, inbox: Inbox[T]) -> None:
        self.inbox = inbox

    def __aiter__(self) -> AsyncIterator[T]:
        return self.inbox.__aiter__()

    def drain(self) -> list[T]:
        """Return every item waiting now, without waiting."""
        return self.inbox.drain()

    async def aclose(self) -> None:
        """End the stream: its iteration stops once what waits is taken."""
        self.inbox.close()
