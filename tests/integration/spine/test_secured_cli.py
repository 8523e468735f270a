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
