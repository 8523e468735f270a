"""`arcus daemon --credentials`: the run's bus admits `arcus sim` and `arcus perturb` holding the file, no one else."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from runtime.zenoh_bus import free_endpoint

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "runtime.cli"]


def _perturb(endpoint: str, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*ARCUS, "perturb", "--run", "locked", "--connect", endpoint, *args],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
        env=env,
    )


def test_only_holders_of_the_run_credentials_reach_the_robot(tmp_path: Path) -> None:
    """The daemon writes its credentials 0600 and prints no password; the robot joins with them; a perturbation
    with them reaches the robot (it obeys), one without them finds nobody to answer."""
    endpoint = free_endpoint()
    credentials = tmp_path / "locked.credentials"
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", "locked", "--listen", endpoint, "--credentials", str(credentials)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    robot: subprocess.Popen[str] | None = None
    try:
        assert daemon.stdout is not None
        line = daemon.stdout.readline()
        assert f"credentials in {credentials}" in line
        assert credentials.stat().st_mode & 0o777 == 0o600
        passwords = json.loads(credentials.read_text())["passwords"]
        assert not any(p in line for p in passwords.values())
        env = {**os.environ, "ARCUS_CREDENTIALS": str(credentials)}  # sim reads the path from the environment
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", "locked", "--connect", endpoint],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
        )
        deadline = time.monotonic() + 60
        while True:  # wait for the robot process to come up: its queryable answers
            held = _perturb(endpoint, "--credentials", str(credentials), "battery", "--charge", "100")
            if held.stdout.strip() or time.monotonic() > deadline:
                break
        assert json.loads(held.stdout)["reply"]["ok"] is True, held.stderr  # the robot answered and obeyed
        outsider = _perturb(endpoint, "battery", "--charge", "0")
        assert outsider.returncode == 1
        assert "no answer on arcus/locked/bot/perturb/set_battery" in outsider.stderr
    finally:
        for process in (robot, daemon):
            if process is not None:
                process.terminate()
        for process in (robot, daemon):
            if process is not None:
                process.wait(15)
        daemon.stdout.close()  # type: ignore[union-attr]


def test_a_mission_runs_on_a_secured_daemon(tmp_path: Path) -> None:
    """Daemon and robot as processes on a secured run, the harness joining as `harness`: l1 -> l2 at-goal, recorded.
    (What `arcus run --attach --credentials FILE` is to do.)"""
    import asyncio

    from runtime.app import run_mission
    from runtime.domain import cp1
    from runtime.domain.spec import MissionSpec
    from runtime.harness.levels import truth_of
    from runtime.security import RunCredentials
    from runtime.settings import ArcusSettings
    from runtime.zenoh_bus import member_settings

    endpoint = free_endpoint()
    credentials = tmp_path / "mission.credentials"
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", "mission", "--listen", endpoint, "--credentials", str(credentials)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    robot: subprocess.Popen[str] | None = None
    try:
        assert daemon.stdout is not None
        assert "credentials in" in daemon.stdout.readline()
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", "mission", "--connect", endpoint, "--credentials", str(credentials)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        spec = MissionSpec(start="l1", targets=("l2",))
        harness = member_settings(RunCredentials.read(credentials), "harness", [endpoint])
        summary = asyncio.run(
            run_mission(
                spec,
                cp1.default_map(),
                truth_of(spec),
                ArcusSettings(),
                run_id="mission",
                out_dir=tmp_path,
                attach=harness,
            )
        )
        assert summary.outcome == "at-goal"
        assert summary.messages_recorded > 100
    finally:
        for process in (robot, daemon):
            if process is not None:
                process.terminate()
        for process in (robot, daemon):
            if process is not None:
                process.wait(15)
        daemon.stdout.close()  # type: ignore[union-attr]
