"""``arcus serve-cp1`` under a connection flood (issue 22, finding 2): idle sockets are closed, at most
``--max-connections`` are held, a body over ``--max-body`` is refused as it streams in, and the harness still gets
every status and ``/done``. The adapter runs with a file-descriptor limit of 256 (soft and hard), so a flood of 600
idle sockets would exhaust it if they were kept (they were: accept spun, the adapter's own client lost the harness
and the process died with "too many open files")."""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from cp1_harness import ScriptedHarness, free_port

pytestmark = pytest.mark.integration

Start = Callable[[dict[str, Any]], ScriptedHarness]
_FD_LIMIT = 256
_FLOOD = 600


def _few_files() -> None:
    resource.setrlimit(resource.RLIMIT_NOFILE, (_FD_LIMIT, _FD_LIMIT))


@pytest.fixture
def flood() -> Iterator[list[socket.socket]]:
    """Sockets the test opens against the adapter; closed at the end."""
    sockets: list[socket.socket] = []
    yield sockets
    for s in sockets:
        s.close()


def _open_fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def test_a_flood_of_idle_sockets_and_a_huge_body_do_not_cost_the_mission(
    scripted_harness: Start, tmp_path: Path, flood: list[socket.socket]
) -> None:
    """600 idle sockets against an adapter allowed 256 descriptors: it holds at most --max-connections of them and
    closes idle ones after --idle-timeout; a 1 MB chunked body is a 400 naming --max-body; /start still gets in, and
    the mission ends with /done at the harness and exit 0, with no traceback and no line per refused socket."""
    harness = scripted_harness({"level": "a", "start-loc": "l1", "target-locs": ["l2"]})
    port = free_port()
    log = tmp_path / "serve.log"
    command = [sys.executable, "-m", "arcus", "serve-cp1", "--th", harness.url, "--port", str(port)]
    command += ["--out", str(tmp_path / "runs"), "--rtf", "0", "--idle-timeout", "1", "--max-connections", "16"]
    with log.open("wb") as out:
        adapter = subprocess.Popen(
            command,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            preexec_fn=_few_files,  # noqa: PLW1509 - a limit only
        )
    try:
        harness.wait_for(lambda r: r.get("status") == "live", "live")
        for _ in range(_FLOOD):
            flood.append(socket.create_connection(("127.0.0.1", port)))
        held = max(_open_fds(adapter.pid) for _ in range(5) if not time.sleep(0.2))
        assert held < _FD_LIMIT - 100, held  # the flood is not kept
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as client:
            huge = client.post("/perturb/battery", content=(b"x" * 65536 for _ in range(16)))
            assert huge.status_code == 400
            assert "--max-body" in huge.json()["message"]
            started = client.post("/start")
            assert started.status_code == 200, started.text
        done = harness.wait_for(lambda r: r["path"] == "/done", "/done")
        assert done["outcome"] == "at-goal"
        assert adapter.wait(60) == 0, log.read_text()
    finally:
        if adapter.poll() is None:
            adapter.kill()
            adapter.wait(10)
    output = log.read_text()
    assert "Traceback" not in output
    assert len(output.splitlines()) < 20, output[-2000:]
    assert [r["status"] for r in harness.statuses()][:1] == ["live"]
    assert "at-waypoint" in [r["status"] for r in harness.statuses()]
