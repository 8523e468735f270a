"""Receiving typed messages: every component's subscription loop, with bad payloads logged and skipped.

Rejections are logged through a :class:`~arcus.runtime.bus.ratelimit.RejectionLimiter` (one per subscription unless one
is given): the first few per key and source in full, then counts, so a flood of bad samples writes a few lines.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Any, TypeVar

from arcus.runtime.bus.ratelimit import RejectionLimiter, RejectionLog
from arcus.runtime.errors import InputError
from arcus.runtime.messages import Message, decode
from arcus.runtime.ports import Sample, Subscription

__all__ = ["decoded", "received", "sample_source"]

M = TypeVar("M", bound=Message)


def sample_source(payload: bytes) -> str:
    """Return the ``source`` a payload claims (``""`` when it is not a JSON object with a string ``source``)."""
    try:
        data = json.loads(payload)
    except ValueError:
        return ""
    source = data.get("source") if isinstance(data, dict) else None
    return source[:64] if isinstance(source, str) else ""


def decoded(sample: Sample, cls: type[M], rejections: RejectionLog, now: float | None = None) -> M | None:
    """``sample`` as ``cls``; None when it does not parse, the rejection logged with its key and claimed source."""
    try:
        return decode(cls, sample.payload, sample.key)
    except InputError as exc:
        rejections.rejected(sample.key, sample_source(sample.payload), str(exc), now=now)
        return None


async def received(
    inbox: Subscription[Sample], cls: type[M], log: Any, limiter: RejectionLimiter | None = None
) -> AsyncIterator[tuple[Sample, M]]:
    """Yield ``(sample, message)`` for each sample that parses as ``cls``; log the others (rate-limited)."""
    rejections = RejectionLog(log, "message_rejected", limiter)
    try:
        async for sample in inbox:
            try:
                message = decode(cls, sample.payload, sample.key)
            except InputError as exc:
                rejections.rejected(sample.key, sample_source(sample.payload), str(exc), schema=cls.SCHEMA)
                continue
            yield sample, message
    finally:
        rejections.flush(schema=cls.SCHEMA)
