"""``arcus harness run --run-timeout``: a run past its bound ends its worker, is tried on a fresh one, and twice over
is an error row naming every thread's stack it left; the campaign goes on and says so (a real local Dask cluster)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from stuck import run_or_dump

from arcus.runtime.evaluation.results import read_rows

pytestmark = [pytest.mark.integration, pytest.mark.timeout(300)]


def _arcus(*args: str) -> subprocess.CompletedProcess[str]:
    return run_or_dump([sys.executable, "-m", "arcus", *args], timeout=240)


def test_a_run_past_its_bound_twice_is_an_error_row_with_its_stacks(cp1_reference: Path, tmp_path: Path) -> None:
    """CP1's level-c run takes seconds; bound to 1.5 s it is ended on its worker, tried on a fresh one, ended again,
    and reported: exit 0, one error row naming the bound and the two stack files, each showing the run under way."""
    specs = tmp_path / "specs"
    specs.mkdir()
    shutil.copy(cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json", specs)
    out = tmp_path / "results"
    done = _arcus("harness", "run", str(specs), "--levels", "c", "--jobs", "1", "-o", str(out), "--run-timeout", "1.5")
    assert done.returncode == 0, done.stderr
    [row] = read_rows(out)
    assert row.status == "error"
    assert "passed its 1.5 s bound (--run-timeout) 2 times" in row.error
    reports = sorted((out / "hung").glob("*/M71_B100_1T_EasyP_c.*.txt"))
    assert len(reports) == 2  # one per try, each from a worker of its own
    for report in reports:
        assert str(report.relative_to(out)) in row.error
        text = report.read_text()
        assert "Timeout (" in text
        assert "/arcus/" in text  # frames of the run's own code, where its bound found it
    assert "1 error" in done.stdout


@pytest.mark.parametrize("bound", ["0", "-5", "nan"])
def test_a_bound_that_is_no_bound_is_refused(tmp_path: Path, bound: str) -> None:
    """--run-timeout 0, negative or not a number: one line naming it, exit 2, nothing written."""
    specs = tmp_path / "specs"
    specs.mkdir()
    (specs / "x_c.json").write_text("{}")
    refused = _arcus("harness", "run", str(specs), "-o", str(tmp_path / "out"), f"--run-timeout={bound}")
    assert refused.returncode == 2
    assert "--run-timeout" in refused.stderr
    assert not (tmp_path / "out").exists()
