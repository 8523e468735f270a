"""The robot's telemetry back in the order it was published (its ``seq``, one count across keys)."""

from __future__ import annotations

import structlog

from arcus.runtime.messages import Message

__all__ = ["TelemetryOrder"]

log = structlog.get_logger(component="daemon")


class TelemetryOrder:
    """Puts the robot's messages back in the order it published them (its ``seq``, one count across keys).

    Zenoh keeps the order of one key's samples, not across keys, so a ``sim/tick`` marker may overtake the
    ``sim/ig`` event before it. A message ahead of a gap waits until the gap is filled; a robot that starts again
    (its count goes back) starts a new order; a gap that stays open past ``limit`` messages is skipped, logged.
    """

    def __init__(self, limit: int = 10_000) -> None:
        self._next: int | None = None
        self._waiting: dict[int, tuple[str, Message]] = {}
        self._limit = limit

    def push(self, key: str, message: Message) -> list[tuple[str, Message]]:
        """Take one message; return those now in order (possibly none)."""
        seq = message.seq
        if self._next is None or seq < self._next - 1_000:  # the first message, or a new robot process
            self._next = seq
            self._waiting.clear()
        if seq < self._next:
            return []  # a duplicate of one already given out
        self._waiting[seq] = (key, message)
        if len(self._waiting) > self._limit:
            log.warning("telemetry_gap_skipped", missing=self._next, waiting=len(self._waiting))
            self._next = min(self._waiting)
        out = []
        while self._next in self._waiting:
            out.append(self._waiting.pop(self._next))
            self._next += 1
        return out
