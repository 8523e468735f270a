"""Start-up failures in a second (issue 22, finding 6): a robot that dies while starting is noticed at once and its
own message said; non-finite numbers are refused at the parser before anything starts."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arcus.runtime.errors import InputError

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]
#: Far under the 60 s the run used to wait for a robot that had already died.
_NOTICED_WITHIN_S = 30.0


class TestNonFiniteArgumentsAreRefused:
    @pytest.mark.parametrize(
        "argv",
        [
            ["run", "--rtf", "nan"],
            ["run", "--rtf", "inf"],
            ["sim", "--run", "x", "--rtf=-inf"],
            ["replay", "x.mcap", "--rate", "nan"],
            ["regress", "x.mcap", "--tolerance", "inf"],
            ["serve-cp1", "--rtf", "nan"],
        ],
    )
    def test_at_the_parser(self, argv: list[str], tmp_path: Path) -> None:
        """One usage error naming the flag, exit 2, in well under a second of work: nothing is started."""
        started = time.monotonic()
        done = subprocess.run([*ARCUS, *argv], capture_output=True, text=True, timeout=60, check=False, cwd=tmp_path)
        assert done.returncode == 2, done.stderr
        assert "expected a finite number" in done.stderr.splitlines()[-1]
        assert time.monotonic() - started < _NOTICED_WITHIN_S
        assert not (tmp_path / "runs").exists()

    def test_a_settings_file_with_nan(self, tmp_path: Path) -> None:
        """``real_time_factor = nan`` in arcus.toml (TOML has nan): refused naming the setting, exit 2."""
        config = tmp_path / "arcus.toml"
        config.write_text("[sim]\nreal_time_factor = nan\n")
        done = subprocess.run(
            [*ARCUS, "run", "--config", str(config)], capture_output=True, text=True, timeout=60, check=False
        )
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines() == [
            f"arcus: {config}: sim.real_time_factor: Input should be a finite number"
        ]


def test_a_robot_that_dies_while_starting_is_noticed_at_once(tmp_path: Path) -> None:
    """Settings the robot process refuses (a NaN that reached it as JSON null): the run raises the robot's own
    refusal as bad input within seconds, not a TimeoutError after 60 s; the recording is still finished."""
    from arcus.recordings.mcap_recorder import read_recording
    from arcus.runtime.cli.app import run_mission
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.spec import MissionSpec
    from arcus.runtime.harness.levels import truth_of
    from arcus.runtime.settings import ArcusSettings

    settings = ArcusSettings()
    broken = settings.model_copy(
        update={"sim": settings.sim.model_copy(update={"real_time_factor": float("nan")})}  # as --rtf nan did
    )
    spec = MissionSpec(start="l1", targets=("l2",))
    started = time.monotonic()
    with pytest.raises(InputError) as raised:
        asyncio.run(run_mission(spec, cp1.default_map(), truth_of(spec), broken, run_id="dies", out_dir=tmp_path))
    assert time.monotonic() - started < _NOTICED_WITHIN_S
    assert "the robot_sim process" in str(raised.value)
    assert "real_time_factor" in str(raised.value)
    assert read_recording(tmp_path / "dies.mcap").complete
