"""Disk full mid-run (issue 22, finding 7): one line naming the path, the summary of what was reached, a recording
readable up to there, exit 1; no traceback. The limit is the process's own file-size limit (RLIMIT_FSIZE with
SIGXFSZ ignored), so a write past it fails with EFBIG as a full disk fails with ENOSPC: the same OSError path."""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from arcus.recordings.mcap_recorder import read_recording

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]
_LIMIT_BYTES = 100_000  # the whole recording of this mission is about 240 kB; its first message is at 7 kB


def _small_files() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (_LIMIT_BYTES, _LIMIT_BYTES))


def test_a_full_disk_mid_run_is_one_line_a_summary_and_exit_1(tmp_path: Path) -> None:
    """The recording fails 100 kB in: the mission still runs to its outcome (nothing running is lost), the summary
    is printed, then `arcus: cannot write PATH: File too large; the recording is readable up to there`, exit 1; the
    file reads back cut short with the messages written before the failure."""
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"level": "a", "start-loc": "l1", "target-locs": ["l2", "l4"]}))
    done = subprocess.run(
        [*ARCUS, "run", str(spec), "--run-id", "full", "--out", str(tmp_path / "runs"), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        preexec_fn=_small_files,  # sets a limit and a signal in the child only
    )
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    recording = tmp_path / "runs" / "full.mcap"
    assert done.stderr.strip().splitlines()[-1] == (
        f"arcus: cannot write {recording}: File too large; the recording is readable up to there"
    )
    summary = json.loads(done.stdout)
    assert summary["outcome"] == "at-goal"
    assert summary["tasks_reached"] == 2
    back = read_recording(recording)
    assert not back.complete
    assert back.damage == []  # cut short, not damaged
    assert len(back.messages) > 100
