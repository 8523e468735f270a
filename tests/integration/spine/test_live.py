"""The live view: a real run served over the Foxglove WebSocket protocol delivers poses to a WebSocket client."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
from pathlib import Path
from typing import Any

import pytest
import websockets

from recordings.live import FoxgloveLiveView
from runtime.app import run_mission
from runtime.domain import cp1
from runtime.domain.spec import MissionSpec
from runtime.harness.levels import truth_of
from runtime.settings import ArcusSettings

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
    from recordings.live import feed_live
    from runtime.memory_bus import MemoryBus
    from runtime.messages import Keys, Pose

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
