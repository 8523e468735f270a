"""A fleet in one run (``arcus run A.json B.json ...``, docs/fleet.md): each robot its own process, loop and
identity on one hub, one recording of them all, one tick, one world and, with sharing, one knowledge of blocked
edges."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from arcus.recordings.mcap_reader import read_recording
from arcus.recordings.regress import messages_of, regress, robots_of
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, free_endpoint, hub_settings, member_settings
from arcus.runtime.cli.fleet import FleetSummary, run_fleet
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import load_spec, parse_spec
from arcus.runtime.harness.levels import level_inputs
from arcus.runtime.messages import Clock, Keys
from arcus.runtime.settings import ArcusSettings

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[3]
#: The golden fleet: CP1's level-c sample (an obstacle on l5-l9) and a robot from l7 whose plan crosses l5-l9 later.
SHARED = json.loads((ROOT / "tests" / "golden" / "specs" / "fleet_shared.json").read_text())["fleet"]
ARCUS = [sys.executable, "-m", "arcus"]


def _fleet(specs: list[Any], out: Path, *, share: bool = True) -> FleetSummary:
    settings = ArcusSettings()
    settings = settings.model_copy(update={"fleet": settings.fleet.model_copy(update={"share": share})})
    givens = [level_inputs(spec, 0) for spec in specs]
    return asyncio.run(run_fleet(specs, cp1.default_map(), givens, settings, out_dir=out))


def _triggers(summary: FleetSummary, robot: str) -> list[tuple[str, float]]:
    recording = read_recording(summary.recording)
    return [
        (m.trigger, m.sim_time)
        for k, m in messages_of(recording, robot)
        if k == "plan/plans" and getattr(m, "trigger", "") != "new-mission"
    ]


def test_three_robots_of_three_cp1_specs_end_at_goal_in_one_recording_that_regresses(
    cp1_reference: Path, tmp_path: Path
) -> None:
    """CP1's three sample specs (levels a, c, d) on three robots: every robot at-goal, one recording with every
    robot's topics (``/bot2/sim/pose``) and frame, and ``arcus regress`` reproducing every robot's decisions."""
    names = ("a_M71_B100_1T.json", "c_M71_B100_1T_EasyP.json", "d_M71_B100_1T_EasyP.json")
    paths = [str(cp1_reference / "test_specs" / name) for name in names]
    done = subprocess.run(
        [*ARCUS, "run", *paths, "--out", str(tmp_path), "--json"],
        check=False,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert {r: s["outcome"] for r, s in summary["robots"].items()} == dict.fromkeys(("bot1", "bot2", "bot3"), "at-goal")
    assert summary["fleet"]["at_goal"] == 3
    recording = read_recording(summary["recording"])
    assert robots_of(recording) == ["bot1", "bot2", "bot3"]
    for robot in ("bot1", "bot2", "bot3"):
        keys = {k for k, _ in messages_of(recording, robot)}
        assert {"sim/pose", "loop/inputs", "mission/done"} <= keys, robot
        frames = {
            json.loads(m.data)["child_frame_id"] for m in recording.messages if m.topic.endswith(f"{robot}/view/tf")
        }
        assert frames == {f"{robot}/base_link"}
    info = subprocess.run([*ARCUS, "info", summary["recording"]], check=False, capture_output=True, text=True)
    assert "/bot3/sim/pose" in info.stdout
    assert "robots bot1, bot2, bot3" in info.stdout
    again = subprocess.run([*ARCUS, "regress", summary["recording"]], check=False, capture_output=True, text=True)
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("reproduced every recorded decision") == 3


def test_a_blocked_edge_one_robot_finds_reroutes_the_other_before_it_gets_there(tmp_path: Path) -> None:
    """An obstacle on l5-l9, which both robots' plans cross: with sharing, the second robot replans from the
    first's report (fleet-blocked-edge) long before it reaches it, and never runs into it; without, it replans
    only on reaching it (blocked-edge). Both runs end with both robots at-goal, and the run with sharing regresses
    and reruns (``arcus rerun``: the whole fleet again) with every robot's decisions as recorded."""
    specs = [parse_spec(raw, f"fleet[{n}]") for n, raw in enumerate(SHARED)]
    shared = _fleet(specs, tmp_path / "on")
    alone = _fleet(specs, tmp_path / "off", share=False)
    for summary in (shared, alone):
        assert {s.outcome for s in summary.robots.values()} == {"at-goal"}
    assert _triggers(shared, "bot1") == _triggers(alone, "bot1") == [("blocked-edge", pytest.approx(27.4, abs=0.3))]
    told = _triggers(shared, "bot2")
    hit = _triggers(alone, "bot2")
    assert [t for t, _ in told] == ["fleet-blocked-edge"]
    assert [t for t, _ in hit] == ["blocked-edge"]
    assert told[0][1] < 29.0 < hit[0][1] - 15.0  # told within a few ticks of bot1's finding; it met it 20 s later
    recording = read_recording(shared.recording)
    settings = ArcusSettings.model_validate_json(recording.metadata["arcus"]["settings"])
    for robot in ("bot1", "bot2"):
        report = regress(recording, cp1.default_map(), settings, robot_id=robot)
        assert report.ok, report.difference and report.difference.render()
    again = subprocess.run(
        [*ARCUS, "rerun", shared.recording, "--out", str(tmp_path / "again")],
        check=False,
        capture_output=True,
        text=True,
        timeout=240,
    )  # the whole fleet again: every robot's decisions and telemetry as recorded
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("the rerun made every recorded decision") == 2


def test_one_robots_credentials_cannot_publish_another_robots_telemetry() -> None:
    """On a fleet's hub, ``robot@bot1`` publishes bot1's ``sim/clock`` (delivered) but not bot2's (refused by the
    hub's access control: no subscriber ever sees it), and bot2's own identity may."""
    keys = Keys("fleet-acl", "bot1")
    credentials = RunCredentials.new(keys, fleet=("bot1", "bot2"))
    endpoint = free_endpoint()

    async def scenario() -> list[tuple[str, float]]:
        seen: list[tuple[str, float]] = []

        def member(identity: str) -> ZenohBus:
            own = credentials.only(identity)
            return ZenohBus(Keys("fleet-acl", own.robot), member_settings(own, identity, [endpoint]))

        async def until(inbox: Any, marker: float) -> None:
            async with asyncio.timeout(10.0):
                async for sample in inbox:
                    seen.append((sample.key.split("/")[2], json.loads(sample.payload)["sim_time"]))
                    if seen[-1][1] == marker:
                        return

        async def clock(bus: ZenohBus, robot: str, marker: float) -> None:
            key = f"arcus/fleet-acl/{robot}/sim/clock"
            assert await bus.has_subscribers(key, 10.0)
            await bus.publish(key, Clock(sim_time=marker, running=True), "robot_sim")

        async with (
            ZenohBus(keys, hub_settings(credentials, [endpoint])) as hub,
            hub.subscribe("arcus/fleet-acl/*/sim/clock") as inbox,
            member("robot@bot1") as bot1,
            member("robot@bot2") as bot2,
        ):
            await clock(bot1, "bot1", 1.0)
            await until(inbox, 1.0)
            await clock(bot1, "bot2", 2.0)  # another robot's telemetry: refused at the hub
            await clock(bot2, "bot2", 3.0)
            await until(inbox, 3.0)
        return seen

    seen = asyncio.run(scenario())
    assert seen == [("bot1", 1.0), ("bot2", 3.0)]


def test_a_fleet_of_specs_with_one_bad_spec_is_one_line_naming_it(tmp_path: Path, cp1_reference: Path) -> None:
    """A fleet whose second spec names a waypoint not on the map: one line naming that file, exit 2, nothing
    started (no recording)."""
    bad = tmp_path / "bad.json"
    raw = json.loads((cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json").read_text())
    raw["test_configuration"]["target-locs"] = ["l99"]
    bad.write_text(json.dumps(raw))
    good = str(cp1_reference / "test_specs" / "a_M71_B100_1T.json")
    done = subprocess.run(
        [*ARCUS, "run", good, str(bad), "--out", str(tmp_path / "runs")], check=False, capture_output=True, text=True
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert "bad.json" in done.stderr
    assert not (tmp_path / "runs").exists()
    assert load_spec(good).level == "a"


def test_a_fleets_live_view_shows_every_robot(tmp_path: Path) -> None:
    """``--live`` with several specs: a Foxglove WebSocket client connected before the run sees every robot's
    channels advertised at once (``/bot1/sim/pose``, ``/bot2/sim/pose``, the fleet's facts) and gets each robot's
    poses."""
    import contextlib
    import socket
    import struct

    import websockets

    from arcus.recordings.live import FoxgloveLiveView
    from arcus.runtime.cli.fleet import fleet_channels

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    live = FoxgloveLiveView(port, advertise=fleet_channels(["bot1", "bot2"]))
    live.open()
    specs = [parse_spec(raw, f"fleet[{n}]") for n, raw in enumerate(SHARED)]
    settings = ArcusSettings()
    givens = [level_inputs(spec, 0) for spec in specs]

    async def watch() -> tuple[set[str], set[str]]:
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
            advertised: dict[int, str] = {}
            posed: set[str] = set()
            async for frame in ws:
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message["op"] == "advertise":
                        fresh = {c["id"]: c["topic"] for c in message["channels"]}
                        advertised |= fresh
                        poses = [i for i, t in fresh.items() if t.endswith("/sim/pose")]
                        subscriptions = [{"id": i, "channelId": i} for i in poses]
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                elif frame[0] == 1:  # MessageData: opcode, subscription id, log time, payload
                    _, subscription, _ = struct.unpack_from("<BIQ", frame)
                    posed.add(advertised[subscription].split("/")[1])
                    if posed == {"bot1", "bot2"}:
                        return set(advertised.values()), posed
        raise AssertionError("the live view closed before both robots' poses came")

    async def main() -> tuple[set[str], set[str]]:
        seen = asyncio.create_task(asyncio.wait_for(watch(), 60))
        run = asyncio.create_task(
            run_fleet(specs, cp1.default_map(), givens, settings, out_dir=tmp_path, observers=[live])
        )
        try:
            return await seen
        finally:  # seen enough: the run is interrupted, and stops what it started
            run.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await run

    topics, posed = asyncio.run(main())
    assert {"/bot1/sim/pose", "/bot2/sim/pose", "/bot1/sim/scene", "/fleet/blocked"} <= topics
    assert posed == {"bot1", "bot2"}
