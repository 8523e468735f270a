"""Components joined by hand (``arcus daemon --without``, ``arcus component``): refused while one is missing, the
mission adapts once it joins, one that dies mid-mission ends the mission with the reason; bad names are one line."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from sim_clock import until_sim_time

from arcus.recordings.mcap_reader import read_recording
from arcus.recordings.regress import messages_of
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import free_endpoint, member_settings
from arcus.runtime.cli.children import stop_children
from arcus.runtime.messages import Keys

ROOT = Path(__file__).resolve().parents[3]
GOLDEN = ROOT / "tests" / "golden"
ARCUS = [sys.executable, "-m", "arcus"]


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["run", "--apart", "analyser"], "--apart: analyser is not a component; only "),
        (["component", "planner", "--components", "planner", "--run", "r"], "NAME"),
        (["daemon", "--without", "planner,monitor"], "--without: monitor is not a component; only "),
        (["run", "--apart", ","], "--apart: names no component"),
    ],
)
def test_a_component_that_cannot_run_apart_is_one_line_and_exit_2(argv: list[str], said: str) -> None:
    """Naming a component that cannot run apart: one line naming the flag and the name, exit 2, nothing started."""
    argv = [sys.executable, "-m", "arcus", *argv]
    done = subprocess.run(argv, check=False, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert said in lines[0]


def _line(process: subprocess.Popen[str], starts: str) -> str:
    assert process.stdout is not None
    line = process.stdout.readline()
    assert line.startswith(starts), line
    return line


def _attach(run: str, endpoint: str, out: Path, credentials: Path, spec: Path) -> subprocess.Popen[str]:
    harness = ["--credentials", str(credentials / "harness.credentials")]
    argv = [*ARCUS, "run", str(spec), "--attach", run, "--connect", endpoint, "--out", str(out), "--json", *harness]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _summary(mission: subprocess.Popen[str]) -> dict[str, Any]:
    try:
        stdout, stderr = mission.communicate(timeout=120)
    finally:
        stop_children(mission)
    assert mission.returncode == 0, stderr
    summary: dict[str, Any] = json.loads(stdout)
    return summary


def test_a_daemon_without_its_planner_and_arcus_component_planner(tmp_path: Path) -> None:
    """A secured daemon started without its planner refuses a mission until `arcus component planner` (its own
    credentials file) joins; then a battery-drop mission adapts and ends at-goal; the planner SIGKILLed (by pid)
    during the next mission ends that one other-outcome saying the planner went away."""
    run, endpoint, credentials = "apart-cli", free_endpoint(), tmp_path / "credentials"
    spec = tmp_path / "spec.json"
    spec.write_text((GOLDEN / "specs" / "c_battery_charge.json").read_text())
    daemon = subprocess.Popen(
        [
            *ARCUS,
            "daemon",
            "--run",
            run,
            "--listen",
            endpoint,
            "--credentials",
            str(credentials),
            "--without",
            "planner",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    robot = planner = None
    try:
        assert "<name>.credentials for arcus component <name>" in _line(daemon, "arcus daemon")
        assert (credentials / "planner.credentials").is_file()
        own = ["--connect", endpoint, "--credentials"]
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", run, *own, str(credentials / "robot.credentials"), "--rtf", "20"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        refused = _attach(run, endpoint, tmp_path, credentials, spec)
        _, said = refused.communicate(timeout=120)
        assert refused.returncode != 0
        assert "planner not running" in said, said
        planner = subprocess.Popen(
            [*ARCUS, "component", "planner", "--run", run, *own, str(credentials / "planner.credentials")],
            stdout=subprocess.PIPE,
            text=True,
        )
        _line(planner, "arcus component planner")
        first = _summary(_attach(run, endpoint, tmp_path, credentials, spec))
        assert first["outcome"] == "at-goal", first
        assert [a["trigger"] for a in first["adaptations"]] == ["new-mission", "energy"]
        second = _attach(run, endpoint, tmp_path, credentials, spec)
        harness = member_settings(RunCredentials.read(str(credentials / "harness.credentials")), "harness", [endpoint])
        asyncio.run(until_sim_time(harness, Keys(run), 10.0))
        os.kill(planner.pid, signal.SIGKILL)
        ended = _summary(second)
        assert ended["outcome"] == "other-outcome", ended
        assert "the planner process went away" in ended["reason"]
    finally:
        stop_children(planner, robot, daemon)


def test_two_components_in_one_process_on_an_open_daemon(tmp_path: Path) -> None:
    """`arcus component analysis,planner`: both in one process (one open session, a token each) join a daemon
    started without them; a battery-drop mission adapts from the analysis's problem to the planner's plan."""
    run, endpoint = "apart-group", free_endpoint()
    spec = tmp_path / "spec.json"
    spec.write_text((GOLDEN / "specs" / "c_battery_charge.json").read_text())
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", run, "--listen", endpoint, "--without", "analysis,planner"],
        stdout=subprocess.PIPE,
        text=True,
    )
    robot = group = None
    try:
        _line(daemon, "arcus daemon")
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", run, "--connect", endpoint], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        group = subprocess.Popen(
            [*ARCUS, "component", "--components", "planner,analyzers", "--run", run, "--connect", endpoint],
            stdout=subprocess.PIPE,
            text=True,
        )
        _line(group, "arcus component analysis,planner")
        argv = [*ARCUS, "run", str(spec), "--attach", run, "--connect", endpoint, "--out", str(tmp_path), "--json"]
        summary = _summary(subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        assert summary["outcome"] == "at-goal", summary
        assert [a["trigger"] for a in summary["adaptations"]] == ["new-mission", "energy"]
        recording = read_recording(summary["recording"])
        sources = {m.source for k, m in messages_of(recording) if k.startswith("frontier/")}
        assert sources == {"analysis", "planner"}
    finally:
        stop_children(group, robot, daemon)
