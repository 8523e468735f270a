"""``arcus harness run`` as a user runs it: a small campaign on a local Dask cluster of two workers.

Real runs (lockstep, the robot in the worker's process or its own, Zenoh on loopback, MCAP recordings read back),
CP1's own RoboTest spec (model 71, one target, an obstacle and three battery sets) plus a spec naming an unknown
waypoint.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from stuck import run_or_dump

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.evaluation.results import read_rows

pytestmark = [pytest.mark.integration, pytest.mark.timeout(600)]


def _arcus(*args: str) -> subprocess.CompletedProcess[str]:
    """The command, which has 540 s; past them, every process of it is asked for its stacks, which the failure shows."""
    return run_or_dump([sys.executable, "-m", "arcus", *args], timeout=540)


@pytest.fixture(scope="module")
def campaign(cp1_reference: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    specs = tmp_path_factory.mktemp("specs")
    shutil.copy(cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json", specs)
    bad = json.loads((cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json").read_text())
    bad["test_configuration"]["target-locs"] = ["l99"]
    (specs / "Bad_c.json").write_text(json.dumps(bad))
    out = tmp_path_factory.mktemp("campaign") / "results"
    # A run past 150 s (a run here takes a few) is given to a fresh worker: one stuck run is not the module's 540 s.
    done = _arcus(
        "harness", "run", str(specs), "--levels", "a,b,c", "--jobs", "2", "-o", str(out), "--run-timeout", "150"
    )
    assert done.returncode == 0, done.stderr
    return specs, out, done.stderr


def test_every_pair_has_a_row_and_a_readable_recording(campaign: tuple[Path, Path, str], cp1_reference: Path) -> None:
    """Each (test, level) ran once: the good test's three runs recorded, the bad spec one error row per level."""
    _, out, _ = campaign
    rows = read_rows(out)
    assert sorted((r.test, r.level) for r in rows) == [
        ("Bad", "a"), ("Bad", "b"), ("Bad", "c"),
        ("M71_B100_1T_EasyP", "a"), ("M71_B100_1T_EasyP", "b"), ("M71_B100_1T_EasyP", "c"),
    ]  # fmt: skip
    good = {r.level: r for r in rows if r.test == "M71_B100_1T_EasyP"}
    for level, row in good.items():
        assert row.status == "ok", row.error
        assert row.outcome in ("at-goal", "out-of-battery", "other-outcome")
        assert row.tasks_total == 1
        recording = read_recording(out / row.recording)
        assert recording.complete
        assert recording.metadata["arcus"]["spec"]  # the recording says what it ran
        assert json.loads(recording.metadata["arcus"]["spec"])["test_configuration"]["level"] == level
    assert good["a"].learning_key == good["b"].learning_key == ""  # the reactive levels learn nothing
    assert len(good["c"].learning_key) == 64  # the campaign learned c's front once, under this content key
    c_meta = read_recording(out / good["c"].recording).metadata["arcus"]
    assert c_meta["learning_key"] == good["c"].learning_key
    assert "shared learning" in c_meta["learning"]
    assert good["a"].perturbations == []
    assert good["b"].perturbations  # b and c were perturbed, by the same schedule
    assert good["c"].budget == 100
    classes = json.loads(
        (Path(__file__).parents[3].parent / "shared/reference/cp1/power_model_difficulty.json").read_text()
    )
    assert 71 in classes[good["c"].power_class]  # RoboTest's class of model 71
    assert good["c"].perturbation_kind == "mixed"
    assert good["a"].energy_mwh > 0


def test_a_bad_spec_is_an_error_row_naming_the_field(campaign: tuple[Path, Path, str]) -> None:
    """The spec with an unknown waypoint is reported as an error with its cause; the campaign went on."""
    _, out, _ = campaign
    bad = [r for r in read_rows(out) if r.test == "Bad"]
    assert {r.status for r in bad} == {"error"}
    assert all("l99" in r.error and "Bad_c.json" in r.error for r in bad)


def test_progress_lines_off_a_terminal(campaign: tuple[Path, Path, str]) -> None:
    """Off a terminal each finished pair is one plain line with the counts, and no terminal control codes."""
    _, _, stderr = campaign
    lines = [line for line in stderr.splitlines() if line.startswith("[")]
    assert len(lines) == 6
    assert lines[-1].startswith("[6/6]")
    assert "\x1b[" not in stderr


def test_a_second_run_skips_what_is_done(campaign: tuple[Path, Path, str]) -> None:
    """Resumable: running the same campaign again runs nothing and keeps every row."""
    specs, out, _ = campaign
    before = (out / "results.jsonl").read_text()
    again = _arcus("harness", "run", str(specs), "--levels", "a,b,c", "-o", str(out), "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["pairs"] == 0
    assert (out / "results.jsonl").read_text() == before


def test_results_of_another_campaign_are_refused(campaign: tuple[Path, Path, str], tmp_path: Path) -> None:
    """A results directory whose specs differ is refused with one line naming it, exit 2; nothing is written."""
    specs, out, _ = campaign
    other = tmp_path / "other"
    shutil.copytree(specs, other)
    (other / "Bad_c.json").write_text((other / "c_M71_B100_1T_EasyP.json").read_text())
    before = (out / "results.jsonl").read_text()
    refused = _arcus("harness", "run", str(other), "-o", str(out))
    assert refused.returncode == 2
    assert "another campaign" in refused.stderr
    assert str(out) in refused.stderr
    assert (out / "results.jsonl").read_text() == before


def test_a_scheduler_that_does_not_answer(tmp_path: Path) -> None:
    """--scheduler on a port nothing listens on: one clear line, exit 2."""
    specs = tmp_path / "specs"
    specs.mkdir()
    (specs / "x_c.json").write_text("{}")
    refused = _arcus("harness", "run", str(specs), "-o", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9")
    assert refused.returncode == 2
    assert "--scheduler" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


def test_the_same_campaign_on_a_running_scheduler(
    campaign: tuple[Path, Path, str], cp1_reference: Path, tmp_path: Path
) -> None:
    """--scheduler: a Dask scheduler and a worker started apart (as on a cluster) run the pair, here with the robot in
    a process of its own (--robot process); the recording comes back to the client's results directory, and the row
    is the local cluster's, whose runs had the robot in the worker's process."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    worker_cmd = [sys.executable, "-m", "distributed.cli.dask_worker"]
    scheduler = subprocess.Popen(
        [*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [*worker_cmd, address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1", "--local-directory",
         str(tmp_path / "worker")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )  # fmt: skip
    try:
        specs = tmp_path / "specs"
        specs.mkdir()
        shutil.copy(cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json", specs)
        out = tmp_path / "results"
        argv = ["harness", "run", str(specs), "--levels", "b", "--scheduler", address, "--robot", "process"]
        done = _arcus(*argv, "-o", str(out))
        assert done.returncode == 0, done.stderr
        [row] = read_rows(out)
        assert (row.test, row.level, row.status) == ("M71_B100_1T_EasyP", "b", "ok")
        assert read_recording(out / row.recording).complete
        [local] = [r for r in read_rows(campaign[1]) if (r.test, r.level) == (row.test, row.level)]
        assert row.perturbations  # perturbed: the comparison is not of a quiet run
        assert row.decided() == local.decided()
    finally:
        for process in (worker, scheduler):
            process.terminate()
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def test_the_dashboard_is_served_while_the_campaign_runs(cp1_reference: Path, tmp_path: Path) -> None:
    """--dashboard PORT: the link is printed once the local cluster is up, and Dask's dashboard answers there."""
    import socket

    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    specs = tmp_path / "specs"
    specs.mkdir()
    shutil.copy(cp1_reference / "test_specs" / "c_M71_B100_1T_EasyP.json", specs)
    argv = ["harness", "run", str(specs), "--levels", "a", "--jobs", "1", "--dashboard", str(port)]
    process = subprocess.Popen(
        [sys.executable, "-m", "arcus", *argv, "-o", str(tmp_path / "results")],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert process.stdout is not None
        first = process.stdout.readline()
        assert first.startswith("dashboard  http://127.0.0.1:"), first
        link = first.split()[1]
        assert f":{port}/" in link
        assert httpx.get(link, timeout=10.0, follow_redirects=True).status_code == 200
        process.wait(timeout=300)
        assert process.returncode == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()
