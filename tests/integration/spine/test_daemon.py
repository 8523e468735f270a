"""`arcus daemon` and `arcus sim` as separate processes, and a mission run against them with `arcus run --attach`."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.bus.zenoh_bus import free_endpoint

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]


def test_daemon_and_sim_run_a_mission_over_zenoh(tmp_path: Path) -> None:
    """A daemon, a robot process and a harness, three processes meeting on loopback, run l1 -> l2 to at-goal."""
    endpoint = free_endpoint()
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", "trio", "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    robot = subprocess.Popen(
        [*ARCUS, "sim", "--run", "trio", "--connect", endpoint], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        assert daemon.stdout is not None
        line = daemon.stdout.readline()
        assert "arcus daemon: run trio" in line
        spec = tmp_path / "spec.json"
        spec.write_text(json.dumps({"start-loc": "l1", "target-locs": ["l2"]}))
        result = subprocess.run(
            [*ARCUS, "run", str(spec), "--attach", "trio", "--connect", endpoint, "--out", str(tmp_path), "--json"],
            capture_output=True,
            text=True,
            timeout=90,
            check=False,
        )
        assert result.returncode == 0, result.stderr
        summary = json.loads(result.stdout)
        assert summary["outcome"] == "at-goal"
        assert summary["tasks_reached"] == 1
        recording = read_recording(tmp_path / "trio.mcap")
        assert any(m.topic == "arcus/trio/bot/mission/done" for m in recording.messages)
    finally:
        for process in (robot, daemon):
            process.terminate()
        deadline = time.monotonic() + 15
        for process in (robot, daemon):
            process.wait(max(0.1, deadline - time.monotonic()))
        if daemon.stdout is not None:
            daemon.stdout.close()
    assert robot.returncode == 0
    assert daemon.returncode == 0
