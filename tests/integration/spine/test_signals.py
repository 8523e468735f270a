"""A run stopped mid-mission leaves a readable recording: finished on SIGTERM, cut at a chunk on SIGKILL."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from stuck import children, running

from arcus.recordings.mcap_recorder import read_recording

pytestmark = pytest.mark.integration


def _start(tmp_path: Path) -> tuple[subprocess.Popen[str], Path, list[int]]:
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"start-loc": "l1", "target-locs": ["l8", "l4", "l8"]}))
    out = tmp_path / "runs"
    process = subprocess.Popen(
        [sys.executable, "-m", "arcus", "run", str(spec), "--out", str(out), "--run-id", "sig"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    path = out / "sig.mcap"
    deadline = time.monotonic() + 60
    # Wait until the run is well under way: the recording holds a few chunks.
    while time.monotonic() < deadline and (not path.exists() or path.stat().st_size < 60_000):
        time.sleep(0.1)
    assert process.poll() is None, process.communicate()
    robots = children(process.pid, b"arcus.robot_sim")  # the run's robot process, by pid
    assert robots, "the run has no robot process"
    return process, path, robots


class TestSignals:
    def test_sigusr1_writes_every_threads_stack_and_the_run_goes_on(self, tmp_path: Path) -> None:
        """kill -USR1 mid-mission (what a user does to see where a command is stuck): every thread's stack on stderr,
        and the run goes on to its end, recorded whole."""
        process, path, _ = _start(tmp_path)
        process.send_signal(signal.SIGUSR1)
        stdout, stderr = process.communicate(timeout=120)
        assert process.returncode == 0, (stdout, stderr[-3000:])
        assert "most recent call first" in stderr
        assert "/arcus/" in stderr  # frames of its own code
        assert "at-goal" in stdout
        assert read_recording(path).complete

    @pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
    def test_sigterm_and_sigint_finish_the_recording(self, tmp_path: Path, signum: int) -> None:
        """SIGTERM or SIGINT mid-mission: exit 130, the robot process stopped, and a complete, indexed file."""
        process, path, robots = _start(tmp_path)
        process.send_signal(signum)
        stdout, stderr = process.communicate(timeout=30)
        assert process.returncode == 130, (stdout, stderr[-3000:])
        assert "interrupted" in stderr
        recording = read_recording(path)
        assert recording.complete
        assert any(m.topic.endswith("sim/pose") for m in recording.messages)
        assert not any(running(pid) for pid in robots), "the robot process outlived the run"
        ends = [json.loads(m.data) for m in recording.messages if m.topic.endswith("mission/done")]
        assert [(d["outcome"], d["reason"].split(":")[0]) for d in ends] == [("other-outcome", "interrupted")]
        logged = [json.loads(m.data)["message"] for m in recording.messages if m.topic.endswith("log/daemon")]
        assert any(line.startswith("run_interrupted") for line in logged)
        assert not any(line.startswith("robot_lost") for line in logged)

    def test_sigkill_leaves_complete_chunks_readable(self, tmp_path: Path) -> None:
        """SIGKILL mid-mission: the file has no summary but its complete chunks read back; the robot exits too."""
        process, path, robots = _start(tmp_path)
        time.sleep(1.2)  # at least one more timed chunk flush
        process.kill()
        process.communicate(timeout=10)
        deadline = time.monotonic() + 10
        while any(running(pid) for pid in robots) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(running(pid) for pid in robots), "the orphaned robot process did not exit"
        recording = read_recording(path)
        assert not recording.complete
        assert len(recording.messages) > 100
        assert recording.metadata["arcus"]["run_id"] == "sig"
