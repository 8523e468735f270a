"""Replay onto the bus: a subscriber on another session receives the recording whole."""

from __future__ import annotations

import asyncio
import subprocess
import sys

import pytest

from recordings.mcap_recorder import read_recording
from recordings.replay import ReplayOptions, plan_replay, replay
from runtime.app import RunSummary
from runtime.messages import Keys
from runtime.settings import ArcusSettings
from runtime.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint

pytestmark = pytest.mark.integration


async def _collect(bus: ZenohBus, expected: int, seconds: float) -> list[str]:
    got: list[str] = []
    async with bus.subscribe(bus.keys.all()) as inbox:
        await asyncio.sleep(0.3)
        yield_point = asyncio.Event()
        yield_point.set()
        async with asyncio.timeout(seconds):
            while len(got) < expected:
                sample = await inbox.inbox.get()
                assert sample is not None
                got.append(sample.key)
    return got


class TestReplay:
    async def test_replay_is_received_whole_under_a_new_run_id(self, short_mission: RunSummary) -> None:
        """Every recorded sample is re-published under the new run id and received by a subscriber."""
        recording = read_recording(short_mission.recording)
        keys = Keys("short-replay")
        options = ReplayOptions(rate=0.0)
        plan = plan_replay(recording, options, keys)
        assert len(plan) == len(recording.messages)
        endpoint = free_endpoint()
        async with (
            ZenohBus(keys, ZenohSettings(listen=[endpoint])) as listener,
            ZenohBus(keys, ZenohSettings(connect=[endpoint])) as player,
        ):
            collector = asyncio.create_task(_collect(listener, len(plan), 20.0))
            await asyncio.sleep(0.6)
            sent = await replay(plan, player.publish_raw, options)
            got = await collector
        assert sent == len(plan)
        assert sorted(got) == sorted(key for _, key, _ in plan)
        assert all(key.startswith("arcus/short-replay/bot/") for key in got)
        relative = {keys.relative(key) for key in got}
        assert {"view/tf", "view/track", "log/daemon", "sim/scene"} <= relative  # what viewers draw, replayed too

    def test_filters_select_topics_and_times(self, short_mission: RunSummary) -> None:
        """--topics, --start and --until select what is replayed, in sim-time order."""
        recording = read_recording(short_mission.recording)
        options = ReplayOptions(topics="*/sim/pose", start_s=2.0, until_s=5.0)
        plan = plan_replay(recording, options, None)
        times = [t for t, _, _ in plan]
        assert plan
        assert all(key.endswith("/sim/pose") for _, key, _ in plan)
        assert min(times) >= 2.0
        assert max(times) <= 5.0
        assert times == sorted(times)
        hz = ArcusSettings().sim.pose_hz
        assert len(plan) == pytest.approx(3 * hz + 1, abs=2)  # 3 s of poses at the robot's rate

    async def test_rate_scales_recorded_timing(self, short_mission: RunSummary) -> None:
        """At rate 20, 2 sim seconds of poses take about 0.1 wall seconds."""
        recording = read_recording(short_mission.recording)
        options = ReplayOptions(rate=20.0, topics="*/sim/pose", start_s=1.0, until_s=3.0)
        plan = plan_replay(recording, options, None)
        loop = asyncio.get_running_loop()
        start = loop.time()
        await replay(plan, lambda *_: None, options)
        assert 0.09 <= loop.time() - start < 0.5

    def test_cli_replay_runs_and_reports(self, short_mission: RunSummary) -> None:
        """`arcus replay --rate 0` publishes the whole file and says how many messages it sent."""
        endpoint = free_endpoint()
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "runtime.cli",
                "replay",
                short_mission.recording,
                "--rate",
                "0",
                "--listen",
                endpoint,
            ],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert result.returncode == 0, result.stderr
        count = len(read_recording(short_mission.recording).messages)
        assert f"replayed {count} messages under run short-replay" in result.stdout
