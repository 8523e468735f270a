"""Components in processes of their own (``arcus run --apart``): the same decisions as the single process that
recorded the goldens, and a mission that ends with the reason when one dies (joined by hand: test_apart_cli.py)."""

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
from stuck import children

from arcus.recordings.live import MARKER_SCHEMA
from arcus.recordings.mcap_inspect import summarize
from arcus.recordings.mcap_reader import read_recording
from arcus.recordings.regress import decisions, messages_of, regress
from arcus.runtime.cli.app import run_at_level
from arcus.runtime.cli.commands import apart_channels
from arcus.runtime.cli.component_command import apart_names
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import level_inputs
from arcus.runtime.loop.dataflow import TURNED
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
        ("c_battery_charge", frozenset(apart_names("probes,gauges", "--apart"))),
        ("d_drift_relearn", frozenset({"executor"})),
    ],
)
def test_components_apart_make_the_decisions_of_one_process(name: str, apart: frozenset[str], tmp_path: Path) -> None:
    """Levels c and d with the planner (and, in other runs, the analysis and the model manager; the probes and
    gauges; the executor) in processes of their own: every decision equals the golden's (recorded in one process),
    frontiers and turns aside, and the recording regresses with all components in one."""
    summary = _run(name, apart, tmp_path)
    assert summary.outcome == "at-goal"
    recording = read_recording(summary.recording)
    keys = {k for k, _ in messages_of(recording)}
    answered = {k.split("/", 1)[1] for k in keys if k.startswith("frontier/")}
    handed = {k.split("/", 1)[1] for k in keys if k.startswith("turn/")}
    assert answered == handed | (apart - TURNED)  # each did answer over the bus, each turn taker what it was handed
    assert apart - {"obstacle_gauge"} <= answered  # (no obstacle on these missions)
    # A live view of such a run (arcus run --apart --live) advertises every channel it writes before its data flows.
    channels = {c.topic: c.schema for c in summarize(summary.recording).channels if c.schema != MARKER_SCHEMA}
    assert channels.items() <= apart_channels(apart).items()
    assert _decided(summary.recording) == _decided(GOLDEN / f"{name}.mcap")
    report = regress(recording, cp1.default_map(), ArcusSettings())
    assert report.ok, report.difference and report.difference.render()
    if apart == PLANNER and name.startswith("c_"):  # rerun, all in one process, makes the same decisions
        again = subprocess.run(
            [*ARCUS, "rerun", str(summary.recording), "--out", str(tmp_path / "rerun")],
            check=False,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert again.returncode == 0, again.stdout + again.stderr
        assert "the rerun made every recorded decision" in again.stdout


class _KillAt:
    """A recorder observer that kills the run's component ``name`` (a child of this test) once sim time passes
    ``at``."""

    def __init__(self, name: str, at_s: float) -> None:
        self.name = name.encode()
        self.at_ns = int(at_s * 1e9)
        self.killed: int | None = None

    def open(self) -> None:
        pass

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        if self.killed is None and log_ns >= self.at_ns:
            found = children(os.getpid(), b"component", self.name)  # this run's `arcus component NAME`
            if found:
                os.kill(found[0], signal.SIGKILL)
                self.killed = found[0]

    def close(self) -> None:
        pass


def test_a_planner_that_dies_mid_mission_ends_it_with_the_reason(tmp_path: Path) -> None:
    """The planner process killed at sim 20 s: the mission ends other-outcome saying the planner went away, the
    robot's graph is cancelled, the recording holds the loss as a loop input and regresses."""
    killer = _KillAt("planner", 20.0)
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


def test_an_executor_that_dies_mid_mission_has_the_loop_end_it(tmp_path: Path) -> None:
    """The executor process killed at sim 20 s: nobody is left to end the mission, so the loop ends it itself
    other-outcome saying the executor went away, mission/done comes (the run does not hang), and the recording
    regresses with every component in one process."""
    killer = _KillAt("executor", 20.0)
    summary = _run("c_battery_charge", frozenset({"executor"}), tmp_path, observers=[killer])
    assert killer.killed is not None
    assert summary.outcome == "other-outcome"
    assert "the executor process went away" in summary.reason
    recording = read_recording(summary.recording)
    done = [m for k, m in messages_of(recording) if k == "mission/done"]
    assert [m.source for m in done] == ["daemon"]
    report = regress(recording, cp1.default_map(), ArcusSettings())
    assert report.ok, report.difference and report.difference.render()
