"""The planner in a process of its own (``arcus run --apart planner``, ``arcus component planner``): the same
decisions as the single process that recorded the goldens, and a mission that ends with the reason when it dies."""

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
from arcus.recordings.regress import decisions, messages_of, regress
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import free_endpoint, member_settings
from arcus.runtime.cli.app import run_at_level
from arcus.runtime.cli.children import stop_children
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import level_inputs
from arcus.runtime.messages import Keys
from arcus.runtime.settings import ArcusSettings

ROOT = Path(__file__).resolve().parents[3]
GOLDEN = ROOT / "tests" / "golden"
PLANNER = frozenset({"planner"})
ARCUS = [sys.executable, "-m", "arcus"]


def _spec(name: str) -> Any:
    raw = json.loads((GOLDEN / "specs" / f"{name}.json").read_text())
    model = raw["test_configuration"].get("power-model")
    if isinstance(model, str) and not model.isdigit():
        raw["test_configuration"]["power-model"] = str(GOLDEN / "specs" / model)
    return parse_spec(raw)


def _unwalled(data: Any) -> Any:
    """``data`` without what the wall clock says (``*_wall_s``, ``*_wall_ns``), at any depth, nor the checkout's
    path to a spec's power-model file (the mission start carries the spec)."""
    if isinstance(data, dict):
        return {
            k: _unwalled(v)
            for k, v in data.items()
            if not k.endswith(("_wall_s", "_wall_ns")) and not (k == "power-model" and isinstance(v, str))
        }
    if isinstance(data, list):
        return [_unwalled(v) for v in data]
    return data


def _decided(recording: Path) -> list[tuple[Any, ...]]:
    """Every decision of ``recording``, per source in its order, wall times aside."""
    stream = decisions(messages_of(read_recording(recording)))
    return sorted((e.source, e.seq, e.key, e.sim_time, json.dumps(_unwalled(e.payload))) for e in stream)


def _run(name: str, apart: frozenset[str], out: Path, **options: Any) -> Any:
    """The golden spec ``name`` run at its level with the components ``apart`` in processes of their own."""
    spec = _spec(name)
    settings = ArcusSettings()
    return asyncio.run(
        run_at_level(
            spec, cp1.default_map(), level_inputs(spec, 0), settings, out_dir=out, seed=0, apart=apart, **options
        )
    )


@pytest.mark.parametrize(
    ("name", "apart"),
    [
        ("c_battery_charge", PLANNER),
        ("d_drift_relearn", PLANNER),
        ("c_battery_charge", frozenset({"analysis", "model_manager"})),
        ("d_drift_relearn", frozenset({"analysis", "model_manager"})),
    ],
)
def test_components_apart_make_the_decisions_of_one_process(name: str, apart: frozenset[str], tmp_path: Path) -> None:
    """Levels c and d with the planner (and, in another run, the analysis and the model manager) in processes of
    their own: every decision equals the golden's (recorded in one process), frontiers aside, and the recording
    regresses with all components in one."""
    summary = _run(name, apart, tmp_path)
    assert summary.outcome == "at-goal"
    recording = read_recording(summary.recording)
    keys = {k for k, _ in messages_of(recording)}
    assert {f"frontier/{n}" for n in apart} <= keys  # each did answer over the bus
    assert _decided(summary.recording) == _decided(GOLDEN / f"{name}.mcap")
    report = regress(recording, cp1.default_map(), ArcusSettings())
    assert report.ok, report.difference and report.difference.render()


class _KillPlannerAt:
    """A recorder observer that kills the run's planner process (a child of this test) once sim time passes ``at``."""

    def __init__(self, at_s: float) -> None:
        self.at_ns = int(at_s * 1e9)
        self.killed: int | None = None

    def open(self) -> None:
        pass

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        if self.killed is None and log_ns >= self.at_ns:
            pid = _planner_child()
            if pid is not None:
                os.kill(pid, signal.SIGKILL)
                self.killed = pid

    def close(self) -> None:
        pass


def _planner_child() -> int | None:
    """The pid of this process's ``arcus component planner`` child, if one runs."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        if parent == os.getpid() and b"component" in cmdline and b"planner" in cmdline:
            return int(entry.name)
    return None


def test_a_planner_that_dies_mid_mission_ends_it_with_the_reason(tmp_path: Path) -> None:
    """The planner process killed at sim 20 s: the mission ends other-outcome saying the planner went away, the
    robot's graph is cancelled, the recording holds the loss as a loop input and regresses."""
    killer = _KillPlannerAt(20.0)
    summary = _run("c_battery_charge", PLANNER, tmp_path, observers=[killer])
    assert killer.killed is not None
    assert summary.outcome == "other-outcome"
    assert "the planner process went away" in summary.reason
    assert summary.sim_seconds < 227.5  # it did not drive on to the end
    recording = read_recording(summary.recording)
    lost = [m for k, m in messages_of(recording) if k == "loop/inputs" and getattr(m, "kind", "") == "component-lost"]
    assert [m.component for m in lost] == ["planner"]
    report = regress(recording, cp1.default_map(), ArcusSettings())
    assert report.ok, report.difference and report.difference.render()


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["run", "--apart", "analyzers"], "--apart"),
        (["daemon", "--without", "planner,executor"], "--without"),
    ],
)
def test_a_component_that_cannot_run_apart_is_one_line_and_exit_2(argv: list[str], said: str) -> None:
    """Naming a component that cannot run apart: one line naming the flag, exit 2, nothing started."""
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
        assert "planner.credentials for arcus component planner" in _line(daemon, "arcus daemon")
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
            [*ARCUS, "component", "planner,analysis", "--run", run, "--connect", endpoint],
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
