"""`arcus perturb` from a shell, against a running mission: a battery drop, a refused drop, an obstacle on the path."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from pathlib import Path

import pytest
from sim_clock import until_sim_time

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.bus.zenoh_bus import ZenohSettings, free_endpoint
from arcus.runtime.messages import Keys

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]


def _perturb(endpoint: str, *args: str) -> tuple[int, dict[str, object]]:
    result = subprocess.run(
        [*ARCUS, "perturb", "--run", "pert", "--connect", endpoint, *args],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    return result.returncode, json.loads(result.stdout) if result.stdout.strip() else {"stderr": result.stderr}


def _wait_for_sim_time(endpoint: str, sim_time: float, timeout_s: float = 120.0) -> None:
    """Block until the robot's clock on the bus reaches ``sim_time`` (a sim-time condition, not a wall-clock sleep)."""

    asyncio.run(until_sim_time(ZenohSettings(connect=[endpoint]), Keys("pert", "bot"), sim_time, timeout_s))


def test_perturbations_reach_a_running_mission(tmp_path: Path) -> None:
    """Mid-mission: a battery drop is applied, one above the charge refused (exit 2), and an obstacle placed
    on the path stops the robot, which (with no adaptation yet) ends the mission other-outcome. The recording holds
    each of the three on perturb/applied."""
    endpoint = free_endpoint()
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", "pert", "--listen", endpoint], stdout=subprocess.PIPE, text=True
    )
    robot = subprocess.Popen(
        # At twice real time the ~66 sim s mission leaves ~20 wall s for the three perturbations after the wait.
        [*ARCUS, "sim", "--run", "pert", "--connect", endpoint, "--rtf", "2"],
        stderr=subprocess.DEVNULL,
    )
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"start-loc": "l1", "target-locs": ["l4"]}))
    mission = subprocess.Popen(
        [*ARCUS, "run", str(spec), "--attach", "pert", "--connect", endpoint, "--out", str(tmp_path), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert daemon.stdout is not None
        assert "arcus daemon" in daemon.stdout.readline()
        _wait_for_sim_time(endpoint, 25.0)  # past l2, on the way to l3
        code, out = _perturb(endpoint, "battery", "--ratio", "0.5")
        assert code == 0, out
        assert out["reply"]["ok"] is True  # type: ignore[index]
        code, out = _perturb(endpoint, "battery", "--charge", "1000000")
        assert code == 2
        assert out["reply"]["cause"] == "bad-charge"  # type: ignore[index]
        code, out = _perturb(endpoint, "obstacle", "--on-path", "0.5")
        assert code == 0, out
        assert str(out["reply"]["obstacle_id"]).startswith("obstacle-")  # type: ignore[index]
        stdout, stderr = mission.communicate(timeout=60)
        assert mission.returncode == 0, stderr
        summary = json.loads(stdout)
        assert summary["outcome"] == "other-outcome"
        assert "obstacle-ahead" in summary["reason"]
        assert summary["final_charge_mwh"] < 32560 / 2 + 3255
        recording = read_recording(tmp_path / "pert.mcap")
        applied = [json.loads(m.data) for m in recording.messages if m.topic == "arcus/pert/bot/perturb/applied"]
        assert [(a["source"], a["label"], a["ok"]) for a in applied] == [
            ("perturber", "cli_battery", True),
            ("perturber", "cli_battery", False),
            ("perturber", "cli_obstacle", True),
        ]
    finally:
        for process in (mission, robot, daemon):
            if process.poll() is None:
                process.terminate()
        for process in (mission, robot, daemon):
            process.wait(15)
        if daemon.stdout is not None:
            daemon.stdout.close()
