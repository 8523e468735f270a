"""How a recording names its topics: the run's prefix left out on writing, given back on reading.

The key ``arcus/<run>/<robot>/sim/pose`` is recorded on the topic ``/sim/pose`` (the run id and robot are in the
file's metadata), so one Foxglove layout fits every recording; keys of another robot keep their full name.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["key_of", "run_prefix", "topic_of"]


def run_prefix(metadata: Mapping[str, str]) -> str:
    """The key prefix a recording's topics leave out, ``arcus/<run>/<robot>/`` (a fleet's: ``arcus/<run>/``, so
    its topics name their robot, ``/bot2/sim/pose``); "" when the metadata names no run."""
    run = metadata.get("run_id", "")
    if not run:
        return ""
    return f"arcus/{run}/" if metadata.get("robots") else f"arcus/{run}/{metadata.get('robot', 'bot')}/"


def topic_of(key: str, prefix: str) -> str:
    """The topic a key is recorded on: ``/layer/name`` for a key under ``prefix``, any other key as it is."""
    return "/" + key[len(prefix) :] if prefix and key.startswith(prefix) else key


def key_of(topic: str, prefix: str) -> str:
    """The key a recorded topic came from (a topic that holds its whole key, as older files do, is that key)."""
    return prefix + topic[1:] if prefix and topic.startswith("/") else topic
