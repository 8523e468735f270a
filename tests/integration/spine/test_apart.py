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

from arcus.recordings.mcap_reader import read_recording
from arcus.recordings.regress import decisions, messages_of, regress
from arcus.runtime.cli.app import run_at_level
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import level_inputs
from arcus.runtime.settings import ArcusSettings

ROOT = Path(__file__).resolve().parents[3]
GOLDEN = ROOT / "tests" / "golden"
PLANNER = frozenset({"planner"})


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


@pytest.mark.parametrize("name", ["c_battery_charge", "d_drift_relearn"])
def test_the_planner_apart_makes_the_decisions_of_one_process(name: str, tmp_path: Path) -> None:
    """Levels c and d with the planner in its own process: every decision equals the golden's (recorded in one
    process), frontiers aside, and the recording regresses with all components in one."""
    spec = _spec(name)
    summary = asyncio.run(
        run_at_level(
            spec,
            cp1.default_map(),
            level_inputs(spec, 0),
            ArcusSettings(),
            run_id=f"apart-{name}",
            out_dir=tmp_path,
            seed=0,
            apart=PLANNER,
        )
    )
    assert summary.outcome == "at-goal"
    recording = read_recording(summary.recording)
    keys = {k for k, _ in messages_of(recording)}
    assert "frontier/planner" in keys  # the planner did answer over the bus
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
    spec = _spec("c_battery_charge")
    killer = _KillPlannerAt(20.0)
    summary = asyncio.run(
        run_at_level(
            spec,
            cp1.default_map(),
            level_inputs(spec, 0),
            ArcusSettings(),
            run_id="apart-killed",
            out_dir=tmp_path,
            seed=0,
            apart=PLANNER,
            observers=[killer],
        )
    )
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
