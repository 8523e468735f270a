"""Replay onto the bus: a subscriber on another session receives the recording whole."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.replay import ReplayOptions, plan_replay, replay
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint
from arcus.runtime.cli.app import RunSummary
from arcus.runtime.messages import Keys
from arcus.runtime.settings import ArcusSettings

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
                "arcus.runtime.cli.main",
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


GOLDEN_B = Path(__file__).parents[2] / "golden" / "b_obstacle_fails.mcap"


class TestPlaybackControls:
    async def test_pause_step_and_resume_from_the_bus(self) -> None:
        """arcus replay --paused publishes nothing until told; each step on replay/control publishes one message;
        a resume plays the rest; the state says paused, the rate and how many of how many were sent."""
        from arcus.recordings.playback import PlaybackCommand, PlaybackState
        from arcus.runtime.messages import decode

        endpoint = free_endpoint()
        process = await asyncio.create_subprocess_exec(
            *[sys.executable, "-m", "arcus", "replay", str(GOLDEN_B), "--paused", "--rate", "0"],
            *["--topics", "/sim/pose", "--topics", "/mission/*", "--run", "ctl", "--listen", endpoint],
            stdin=asyncio.subprocess.PIPE,  # open and silent: off a terminal, only the bus resumes it
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        keys = Keys("ctl")
        control = keys.key("replay", "control")
        try:
            async with ZenohBus(keys, ZenohSettings(connect=[endpoint])) as bus, bus.subscribe(keys.all()) as inbox:

                async def ask(command: str) -> PlaybackState:
                    for _ in range(100):  # the replay's session may not be up yet
                        try:
                            reply = await bus.query(control, PlaybackCommand(command=command), timeout=2.0)
                            return decode(PlaybackState, reply.payload)
                        except Exception:
                            await asyncio.sleep(0.1)
                    raise AssertionError("no answer from replay/control")

                state = await ask("status")
                assert (state.paused, state.sent, state.rate) == (True, 0, 0.0)
                total = state.total
                assert total > 100
                for _ in range(3):
                    await ask("step")
                got = [await asyncio.wait_for(inbox.__aiter__().__anext__(), 10) for _ in range(3)]
                assert [s.key for s in got] == [keys.key("sim", "pose")] * 3
                assert (await ask("status")).sent == 3
                assert inbox.drain() == []  # paused: nothing more than the steps
                resumed = await ask("resume")
                assert not resumed.paused
                rest = []
                async with asyncio.timeout(30):
                    while len(rest) < total - 3:
                        rest.append(await inbox.__aiter__().__anext__())
                assert {keys.relative(s.key) for s in rest} == {"sim/pose", "mission/done"}
            out, err = await asyncio.wait_for(process.communicate(), 30)
        finally:
            if process.returncode is None:
                process.kill()
                await process.wait()
        assert process.returncode == 0, err.decode()
        assert f"replayed {total} messages under run ctl" in out.decode()

    def test_a_replay_that_would_publish_nothing_is_refused(self) -> None:
        """A --topics glob matching no channel, --start past the end, --until before --start: one line, exit 2."""
        cases = {
            ("--topics", "/sim/*", "--topics", "/nope/*"): "'/nope/*' matches no channel",
            ("--start", "400"): "400.0 s is past the recording's end at 54.8 s",
            ("--start", "10", "--until", "5"): "--until",
        }
        for extra, said in cases.items():
            result = subprocess.run(
                [sys.executable, "-m", "arcus", "replay", str(GOLDEN_B), *extra],
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
            assert result.returncode == 2, (extra, result.stderr)
            assert said in result.stderr, result.stderr
            assert len(result.stderr.strip().splitlines()) == 1, result.stderr

    def test_keys_drive_the_same_controls(self) -> None:
        """Space pauses and resumes, the right arrow steps while paused, the arrows change the rate by 10 %."""
        from arcus.recordings.playback import KeyboardControls, PlaybackControl

        async def main() -> None:
            control = PlaybackControl(2.0)
            keys = KeyboardControls(control, stream=None)
            keys._pending = b" \x1b[C\x1b[A"
            for key in keys._keys():
                keys.press(key)
            assert control.paused
            assert await control.wait_turn() is True  # the step
            assert control.rate == pytest.approx(2.2)
            keys.press("down")
            assert control.rate == pytest.approx(2.0)
            keys.press("space")
            assert not control.paused

        asyncio.run(main())
