"""The live view: a real run served over the Foxglove WebSocket protocol delivers poses to a WebSocket client."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import websockets
from one_config import default_config_front

from arcus.recordings.live import FoxgloveLiveView
from arcus.runtime.cli.app import run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.harness.levels import truth_of
from arcus.runtime.settings import ArcusSettings

pytestmark = pytest.mark.integration

_SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


async def _connect(port: int, run: asyncio.Task[Any]) -> Any:
    """Connect once the run's recorder serves (it opens before the robot starts)."""
    while not run.done():
        try:
            return await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=_SUBPROTOCOLS)
        except OSError:
            await asyncio.sleep(0.05)  # the server is not listening yet
    raise AssertionError("the run ended before its live view could be reached")


async def _first_pose(port: int, run: asyncio.Task[Any]) -> tuple[dict[str, Any], int, dict[str, Any]]:
    """Subscribe to sim/pose when it is advertised; return its channel, the first message's log time and payload."""
    ws = await _connect(port, run)
    async with ws:
        channel: dict[str, Any] | None = None
        async for frame in ws:
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "advertise" and channel is None:
                    channel = next((c for c in message["channels"] if c["topic"].endswith("/sim/pose")), None)
                    if channel is not None:
                        subscribe = {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel["id"]}]}
                        await ws.send(json.dumps(subscribe))
            elif frame[0] == 1 and channel is not None:  # MessageData: opcode, subscription id, log time, payload
                _, subscription, log_ns = struct.unpack_from("<BIQ", frame)
                assert subscription == 1
                return channel, log_ns, json.loads(frame[13:])
    raise AssertionError("the live view closed before a pose came")


def test_live_view_delivers_poses(tmp_path: Path) -> None:
    """With a live view observing the recorder, a WebSocket client sees sim/pose advertised with Foxglove's schema
    and receives poses whose log time is their sim time."""
    port = _free_port()
    live = FoxgloveLiveView(port)
    spec = MissionSpec(start="l1", targets=("l2",))
    settings = ArcusSettings()
    settings = settings.model_copy(update={"sim": settings.sim.model_copy(update={"real_time_factor": 4.0})})

    async def main() -> tuple[dict[str, Any], int, dict[str, Any]]:
        run = asyncio.create_task(
            run_mission(
                spec, cp1.default_map(), truth_of(spec), settings, run_id="live", out_dir=tmp_path, observers=[live]
            )
        )
        try:
            return await asyncio.wait_for(_first_pose(port, run), 60)
        finally:
            summary = await run
            assert summary.outcome == "at-goal"

    channel, log_ns, pose = asyncio.run(main())
    assert channel["topic"] == "/sim/pose"  # the recording's topic: the run id is in its metadata
    assert channel["schemaName"] == "foxglove.PoseInFrame"
    assert channel["schemaEncoding"] == "jsonschema"
    assert json.loads(channel["schema"])["title"] == "foxglove.PoseInFrame"
    assert log_ns == round(pose["sim_time"] * 1e9)
    assert set(pose["pose"]) == {"position", "orientation"}


def test_daemon_feed_serves_bus_samples_and_derived_channels() -> None:
    """feed_live (arcus daemon --live) serves a pose published on the bus, and advertises its transform beside it."""
    from arcus.recordings.live import feed_live
    from arcus.runtime.bus.memory_bus import MemoryBus
    from arcus.runtime.messages import Keys, Pose

    port = _free_port()

    async def main() -> tuple[set[str], dict[str, Any]]:
        async with MemoryBus(Keys("d1")) as bus:
            ready = asyncio.Event()
            feed = asyncio.create_task(feed_live(bus, FoxgloveLiveView(port), ready))
            await ready.wait()
            await bus.publish(bus.keys.key("sim", "pose"), Pose.at(2.5, 1.0, 2.0, 0.0, 0.5), "robot")
            try:
                async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=_SUBPROTOCOLS) as ws:
                    topics: set[str] = set()
                    pose_channel = None
                    async for frame in ws:
                        if isinstance(frame, str):
                            message = json.loads(frame)
                            if message["op"] == "advertise":
                                topics |= {c["topic"] for c in message["channels"]}
                                pose_channel = next(c for c in message["channels"] if c["topic"].endswith("sim/pose"))
                                if "/view/tf" in topics:
                                    return topics, pose_channel
                    raise AssertionError("closed before the transform was advertised")
            finally:
                feed.cancel()
                await asyncio.wait({feed}, timeout=5.0)

    topics, pose_channel = asyncio.run(asyncio.wait_for(main(), 30))
    assert {"/sim/pose", "/view/tf", "/view/track"} <= topics  # as a recording names them
    assert pose_channel["schemaName"] == "foxglove.PoseInFrame"


class _Viewer(threading.Thread):
    """A Foxglove WebSocket client on its own thread, as a viewer in another process would be: it subscribes to every
    channel as it is advertised and counts what arrives per topic, noting when each topic's first message came."""

    def __init__(self, port: int, *, on_message: Any = None) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.on_message = on_message
        self.advertised: dict[int, str] = {}
        self.counts: Counter[str] = Counter()
        self.first_at: dict[str, float] = {}
        self.subscribed_at = 0.0
        self.error: BaseException | None = None

    def run(self) -> None:
        from websockets.sync.client import connect

        try:
            with connect(f"ws://127.0.0.1:{self.port}", subprotocols=_SUBPROTOCOLS, max_size=None) as ws:  # type: ignore[arg-type]
                for frame in ws:
                    if isinstance(frame, str):
                        message = json.loads(frame)
                        if message["op"] == "advertise":
                            channels = message["channels"]
                            self.advertised |= {c["id"]: c["topic"] for c in channels}
                            subscriptions = [{"id": c["id"], "channelId": c["id"]} for c in channels]
                            self.subscribed_at = self.subscribed_at or time.monotonic()
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                    elif frame[0] == 1:  # MessageData: opcode, subscription id (= channel id here), log time
                        _, subscription, _ = struct.unpack_from("<BIQ", frame)
                        topic = self.advertised[subscription]
                        self.counts[topic] += 1
                        self.first_at.setdefault(topic, time.monotonic())
                        if self.on_message is not None:
                            self.on_message(topic)
        except BaseException as exc:  # the test reports it
            self.error = exc


def _level_c_run() -> tuple[Any, Any, Any, Any]:
    """A level c mission with an obstacle and a battery drop, planned over a one-configuration front."""
    from arcus.runtime.domain.spec import parse_spec

    raw = {
        "test_configuration": {"level": "c", "start-loc": "l1", "target-locs": ["l2", "l4"], "power-model": 0},
        "perturbation": {
            "perturbSeqs": {"Target2": [{"type": "op_easy", "ratio": 0.5}, {"type": "bp_easy", "ratio": 0.2}]}
        },
    }
    spec = parse_spec(raw, "live-c")
    truth = truth_of(spec)
    front = default_config_front(truth)
    settings = ArcusSettings()
    settings = settings.model_copy(update={"sim": settings.sim.model_copy(update={"real_time_factor": 8.0})})
    return spec, truth, front, settings


def test_live_view_is_complete_from_the_first_message(tmp_path: Path) -> None:
    """A viewer connected before a level c run receives, per channel, as many messages as the recording holds
    (lockstep's markers aside); one that connects halfway (a task reached, a plan out) receives the scene, the
    mission's status and the current plan within a second of subscribing."""
    from arcus.recordings.live import MARKER_SCHEMA, RUN_CHANNELS
    from arcus.recordings.mcap_recorder import read_recording

    port = _free_port()
    subscribed: Counter[str] = Counter()
    all_subscribed = threading.Event()
    halfway = threading.Event()
    seen: set[str] = set()
    wake: list[Any] = []  # how to wake the test's loop from the viewer's thread

    def on_message(topic: str) -> None:
        seen.add(topic)
        if {"/plan/plans", "/mission/status"} <= seen and not halfway.is_set():  # a task reached, a plan out
            halfway.set()
            for callback in wake:
                callback()

    def on_subscribe(topic: str) -> None:
        subscribed[topic] += 1
        if len(subscribed) == len(RUN_CHANNELS):
            all_subscribed.set()

    live = FoxgloveLiveView(port, on_subscribe=on_subscribe)
    live.open()
    early = _Viewer(port, on_message=on_message)
    early.start()
    assert all_subscribed.wait(30), "the early viewer did not subscribe to every advertised channel"
    late = _Viewer(port)
    spec, truth, front, settings = _level_c_run()

    async def main() -> Any:
        reached = asyncio.Event()
        loop = asyncio.get_running_loop()
        wake.append(lambda: loop.call_soon_threadsafe(reached.set))
        if halfway.is_set():
            reached.set()
        run = asyncio.create_task(
            run_mission(
                spec,
                cp1.default_map(),
                truth,
                settings,
                front=front,
                run_id="livec",
                out_dir=tmp_path,
                observers=[live],
            )
        )
        waiting = asyncio.create_task(reached.wait())
        await asyncio.wait({run, waiting}, return_when=asyncio.FIRST_COMPLETED)
        waiting.cancel()
        assert halfway.is_set(), f"the run ended before a task was reached and a plan was out: {seen}"
        late.start()
        return await run

    summary = asyncio.run(asyncio.wait_for(main(), 100))
    early.join(10)
    late.join(10)
    assert early.error is None, early.error
    assert late.error is None, late.error
    recording = read_recording(summary.recording)
    recorded: Counter[str] = Counter()
    for message in recording.messages:
        if message.schema != MARKER_SCHEMA:
            recorded[recording.file_topics.get(message.topic, message.topic)] += 1
    assert dict(early.counts) == dict(recorded)
    assert set(recorded) <= set(RUN_CHANNELS)  # every channel was advertised before the run's data flowed
    for topic in ("/sim/scene", "/mission/status", "/plan/plans"):
        assert topic in late.first_at, topic
        assert late.first_at[topic] - late.subscribed_at < 1.0, topic
    assert "/lockstep/consumed" not in early.advertised.values()


def test_the_channels_advertised_up_front_are_every_golden_recordings() -> None:
    """Every channel of every golden recording of one robot (lockstep's markers aside) is in RUN_CHANNELS with its
    schema, so a viewer connected before a run of any level sees it advertised before its first message (a fleet's
    run has no live view yet: docs/fleet.md)."""
    from arcus.recordings.live import MARKER_SCHEMA, RUN_CHANNELS
    from arcus.recordings.mcap_inspect import summarize

    for path in sorted((Path(__file__).parents[2] / "golden").glob("*.mcap")):
        if path.stem.startswith("fleet_"):
            continue
        channels = {c.topic: c.schema for c in summarize(path).channels if c.schema != MARKER_SCHEMA}
        assert channels.items() <= RUN_CHANNELS.items(), path.name
