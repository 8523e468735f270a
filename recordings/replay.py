"""Replay onto the bus: re-publish a recording's samples at recorded sim timing scaled by a rate.

Controls as rosbag's: ``rate`` (0 = as fast as possible), ``start``/``until`` (sim seconds), a topic glob,
``loop``, ``paused`` (wait for Enter, or for :attr:`ReplayControl.resume`). Samples go out under a new run id
unless ``same_run``.
"""

from __future__ import annotations

import asyncio
import fnmatch
from collections.abc import Callable
from dataclasses import dataclass

from recordings.mcap_recorder import RecordedMessage, Recording
from runtime.messages import Keys

__all__ = ["ReplayOptions", "plan_replay", "replay"]


@dataclass(frozen=True)
class ReplayOptions:
    """What to replay and how fast."""

    rate: float = 1.0
    start_s: float = 0.0
    until_s: float | None = None
    topics: str = "*"
    loop: bool = False
    same_run: bool = False


def plan_replay(
    recording: Recording, options: ReplayOptions, new_keys: Keys | None
) -> list[tuple[float, str, RecordedMessage]]:
    """Return (sim seconds, key to publish on, message) in sim-time order (stable for equal times)."""
    old_run = recording.metadata.get("arcus", {}).get("run_id", "")
    out = []
    for message in sorted(recording.messages, key=lambda m: m.log_time_ns):
        t = message.log_time_ns / 1e9
        if t < options.start_s or (options.until_s is not None and t > options.until_s):
            continue
        topic = recording.file_topics.get(message.topic, message.topic)
        if not (fnmatch.fnmatchcase(message.topic, options.topics) or fnmatch.fnmatchcase(topic, options.topics)):
            continue  # the glob may name keys (``*/sim/*``) or the file's topics (``/sim/*``)
        key = message.topic
        if new_keys is not None and old_run and key.startswith(f"arcus/{old_run}/"):
            key = f"{new_keys.root}/{key[len(f'arcus/{old_run}/') :]}"
        out.append((t, key, message))
    return out


async def replay(
    plan: list[tuple[float, str, RecordedMessage]],
    publish: Callable[[str, bytes, str], None],
    options: ReplayOptions,
    *,
    resume: asyncio.Event | None = None,
) -> int:
    """Publish the planned samples with their recorded spacing divided by ``rate``; return how many were sent."""
    if resume is not None:
        await resume.wait()
    loop = asyncio.get_running_loop()
    sent = 0
    while True:
        if plan:
            origin_sim = plan[0][0]
            origin_wall = loop.time()
            for t, key, message in plan:
                if options.rate > 0:
                    delay = origin_wall + (t - origin_sim) / options.rate - loop.time()
                    if delay > 0:
                        await asyncio.sleep(delay)
                publish(key, message.data, message.schema)
                sent += 1
                if sent % 1000 == 0:
                    await asyncio.sleep(0)
        if not options.loop or not plan:
            return sent
