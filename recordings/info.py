"""``arcus info``: what a recording holds."""

from __future__ import annotations

import dataclasses
from typing import Any

from arcus.recordings.mcap_recorder import Recording

__all__ = ["describe"]


def describe(recording: Recording) -> dict[str, Any]:
    """Return channels (topics as the file names them) with counts and schema names, message total, sim duration,
    metadata and attachment sizes, and every damaged part found (with whether the file carries a data-section CRC)."""
    times = [m.log_time_ns for m in recording.messages]
    return {
        "complete": recording.complete,
        "messages": len(recording.messages),
        "duration_s": (max(times) - min(times)) / 1e9 if times else 0.0,
        "start_s": min(times) / 1e9 if times else 0.0,
        "channels": recording.channels(),
        "schemas": {recording.file_topics.get(m.topic, m.topic): m.schema for m in recording.messages},
        "metadata": recording.metadata,
        "attachments": {name: len(data) for name, data in recording.attachments.items()},
        "damage": [dataclasses.asdict(d) for d in recording.damage],
        "readable_after_damage": recording.beyond,
        "data_crc": recording.data_crc,
    }
