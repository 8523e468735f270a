"""Where the robot runs (issue 28): a robot process started cold, one from a spare (already imported and waiting), or
in the run's own process on its hub session (a campaign's): the same run, every message of the recording but the
logs, field for field."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import signal
from pathlib import Path
from typing import Any

import pytest

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.regress import messages_of
from arcus.runtime.cli import robot_process
from arcus.runtime.cli.app import RobotPlacement, RunSummary, run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import truth_of
from arcus.runtime.settings import ArcusSettings

pytestmark = [pytest.mark.integration, pytest.mark.timeout(300)]


def _run(spec: Any, out: Path, run_id: str, *, warm: bool = False, robot: RobotPlacement | None = None) -> RunSummary:
    placement: RobotPlacement = robot or ("spare" if warm else "process")
    return asyncio.run(
        run_mission(
            spec, cp1.default_map(), truth_of(spec), ArcusSettings(), run_id=run_id, out_dir=out, robot=placement
        )
    )


def _content(summary: RunSummary) -> list[tuple[str, dict[str, Any]]]:
    """Every message of the run's own keys but its logs, without wall-clock fields, per publisher in its order (how
    the publishers' messages interleave in the file is arrival order, which no two runs share)."""

    def strip(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if not k.endswith(("_wall_s", "_wall_ns"))}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    messages = messages_of(read_recording(summary.recording))
    kept = [(key, m) for key, m in messages if not key.startswith("log/")]
    return [(key, strip(m.model_dump())) for key, m in sorted(kept, key=lambda km: (km[1].source, km[1].seq, km[0]))]


@pytest.fixture(scope="module")
def spec(cp1_reference: Path) -> Any:
    """CP1's own RoboTest spec at level b: an obstacle and three battery drops on one target, nothing to learn."""
    data = json.loads((cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json").read_text())
    return dataclasses.replace(parse_spec(data, "c_M71_B100_1T_EasyP.json"), level="b")


def test_a_run_on_a_spare_is_the_run_on_a_cold_robot(spec: Any, tmp_path: Path) -> None:
    """Cold, then a run that leaves a spare, then one on that spare: the three recordings hold the same messages."""
    robot_process._drop_spare()
    cold = _run(spec, tmp_path, "cold", warm=False)
    assert not robot_process._spares  # a cold run leaves nothing behind
    first = _run(spec, tmp_path, "warm1", warm=True)
    [spare] = robot_process._spares
    on_spare = _run(spec, tmp_path, "warm2", warm=True)
    assert spare.poll() is not None  # the spare ran that mission and has exited
    robot_process._drop_spare()
    assert cold.perturbations  # the comparison covers perturbations, not a quiet run
    assert _content(first) == _content(cold)
    assert _content(on_spare) == _content(cold)
    assert on_spare.outcome == cold.outcome


def test_a_spare_that_died_is_not_used(spec: Any, tmp_path: Path) -> None:
    """A spare killed while it waited: the next run starts a robot of its own and reaches its outcome."""
    robot_process._drop_spare()
    _run(spec, tmp_path, "before", warm=True)
    [spare] = robot_process._spares
    spare.send_signal(signal.SIGKILL)
    spare.wait()
    after = _run(spec, tmp_path, "after", warm=False)
    assert after.outcome in ("at-goal", "out-of-battery", "other-outcome")
    assert not robot_process._spares


def test_a_robot_in_process_is_the_robot_process(spec: Any, tmp_path: Path) -> None:
    """In the run's own process, on its hub session: the messages of a robot process's run, field for field, and no
    robot process started (no robot log beside the recording)."""
    robot_process._drop_spare()
    cold = _run(spec, tmp_path, "cold")
    inside = _run(spec, tmp_path, "inside", robot="in-process")
    assert not robot_process._spares
    assert not (tmp_path / "inside.robot.log").exists()
    assert cold.perturbations
    assert _content(inside) == _content(cold)
    assert (inside.outcome, inside.tasks) == (cold.outcome, cold.tasks)
