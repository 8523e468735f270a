"""Replay onto the bus: re-publish a recording's samples at recorded sim timing scaled by a rate.

Controls as rosbag's: ``rate`` (0 = as fast as possible), ``start``/``until`` (sim seconds), topic globs (a message
goes if any matches), ``loop``; while it plays, a :class:`arcus.recordings.playback.PlaybackControl` pauses, resumes,
steps and changes the rate (from the keyboard or the bus). Samples go out under a new run id unless ``same_run``.
"""

from __future__ import annotations

import asyncio
import fnmatch
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from arcus.recordings.mcap_recorder import RecordedMessage, Recording
from arcus.recordings.playback import PlaybackControl
from arcus.runtime.errors import InputError
from arcus.runtime.messages import Keys

__all__ = ["ReplayOptions", "check_plan", "plan_replay", "replay"]


@dataclass(frozen=True)
class ReplayOptions:
    """What to replay and how fast."""

    rate: float = 1.0
    start_s: float = 0.0
    until_s: float | None = None
    topics: str | tuple[str, ...] = "*"
    loop: bool = False
    same_run: bool = False

    @property
    def globs(self) -> tuple[str, ...]:
        """The topic globs (one given as a string is one glob)."""
        return (self.topics,) if isinstance(self.topics, str) else self.topics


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
        if not any(fnmatch.fnmatchcase(message.topic, g) or fnmatch.fnmatchcase(topic, g) for g in options.globs):
            continue  # a glob may name keys (``*/sim/*``) or the file's topics (``/sim/*``)
        key = message.topic
        if new_keys is not None and old_run and key.startswith(f"arcus/{old_run}/"):
            key = f"{new_keys.root}/{key[len(f'arcus/{old_run}/') :]}"
        out.append((t, key, message))
    return out


def check_plan(recording: Recording, options: ReplayOptions, plan: Sequence[object], source: str) -> None:
    """Refuse, naming what was wrong, a replay that would publish nothing, or a glob that matches no channel.

    Raises:
        InputError: a glob that matches no channel, a ``--start`` past the end, ``--until`` before ``--start``.
    """
    if options.until_s is not None and options.until_s < options.start_s:
        raise InputError("arguments", "--until", f"{options.until_s} is before --start {options.start_s}")
    topics = sorted(set(recording.file_topics.values()) | set(recording.file_topics))
    for glob in options.globs:
        if not any(fnmatch.fnmatchcase(t, glob) for t in topics):
            shown = ", ".join(sorted(set(recording.file_topics.values()))[:6])
            raise InputError(source, "--topics", f"{glob!r} matches no channel (it has {shown}, ...; see arcus info)")
    if plan:
        return
    times = [m.log_time_ns / 1e9 for m in recording.messages]
    if times and options.start_s > max(times):
        raise InputError(source, "--start", f"{options.start_s} s is past the recording's end at {max(times):.1f} s")
    raise InputError(source, "arguments", "no message lies in the window and topics given")


async def replay(
    plan: list[tuple[float, str, RecordedMessage]],
    publish: Callable[[str, bytes, str], None],
    options: ReplayOptions,
    *,
    control: PlaybackControl | None = None,
    on_progress: Callable[[PlaybackControl], None] | None = None,
) -> int:
    """Publish the planned samples with their recorded spacing divided by the rate; return how many were sent.

    ``control`` (default: one at ``options.rate``, playing) is consulted between messages: paused, it publishes only
    what is stepped; a resume, a step or a new rate re-anchors the timing at the message in hand. ``on_progress``
    is called after each message sent.
    """
    if control is None:
        control = PlaybackControl(options.rate)
    control.load([t for t, _, _ in plan])
    loop = asyncio.get_running_loop()
    sent = 0
    while True:
        epoch = -1
        origin_sim = origin_wall = 0.0
        for t, key, message in plan:
            stepped = await control.wait_turn()
            while not stepped and control.rate > 0:
                if control.epoch != epoch:  # (re-)anchor: this message goes now, the rest at the recorded spacing
                    epoch, origin_sim, origin_wall = control.epoch, t, loop.time()
                delay = origin_wall + (t - origin_sim) / control.rate - loop.time()
                if delay <= 0:
                    break
                await control.sleep(delay)
                if control.paused:
                    stepped = await control.wait_turn()
            if stepped:
                epoch = -1  # a stepped message has no recorded timing to keep: re-anchor at the next
            publish(key, message.data, message.schema)
            sent += 1
            control.sent = sent
            control.sim_time = t
            if on_progress is not None:
                on_progress(control)
            if sent % 1000 == 0:
                await asyncio.sleep(0)
        if not options.loop or not plan:
            control.done = True
            return sent
