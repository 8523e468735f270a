"""A CP1 test harness written for the tests: it serves ``cp1-th.yaml`` on a free 127.0.0.1 port, one request at a
time (as RoboTest's Flask harness does), and records every request the test adapter makes.

The test itself plays the harness's driver thread: it waits for statuses (``wait_for``) and calls the adapter's API.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from http.server import HTTPServer
from pathlib import Path
from typing import Any

import httpx
import pytest
from cp1_harness import WAIT_S, ScriptedHarness, free_port, handler_for


@pytest.fixture
def scripted_harness() -> Iterator[Callable[[dict[str, Any]], ScriptedHarness]]:
    """Start harnesses on free ports (one request at a time); stopped at the end of the test."""
    servers: list[HTTPServer] = []

    def start(config: dict[str, Any]) -> ScriptedHarness:
        harness = ScriptedHarness(config)
        server = HTTPServer(("127.0.0.1", 0), handler_for(harness))
        harness.port = server.server_address[1]
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return harness

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


@dataclass
class Adapter:
    """``arcus serve-cp1`` running as its own process, and a client of its API."""

    process: subprocess.Popen[bytes]
    url: str
    client: httpx.Client
    log: Path

    def wait(self, timeout: float = WAIT_S) -> int:
        """Its exit code (waiting for it)."""
        return self.process.wait(timeout)

    def output(self) -> str:
        """What it printed."""
        return self.log.read_text()


@pytest.fixture
def serve_cp1(tmp_path: Path) -> Iterator[Callable[..., Adapter]]:
    """Start ``arcus serve-cp1`` against a harness; killed (by pid) if still running at the end."""
    started: list[Adapter] = []

    def start(harness_url: str, *args: str) -> Adapter:
        port = free_port()
        log = tmp_path / f"serve-{port}.log"
        command = [sys.executable, "-m", "arcus", "serve-cp1", "--th", harness_url, "--port", str(port)]
        command += ["--out", str(tmp_path / "runs"), *args]
        with log.open("wb") as out:
            process = subprocess.Popen(
                command,
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                cwd=tmp_path,
                env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])},
            )
        adapter = Adapter(
            process, f"http://127.0.0.1:{port}", httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30.0), log
        )
        started.append(adapter)
        return adapter

    yield start
    for adapter in started:
        adapter.client.close()
        if adapter.process.poll() is None:
            adapter.process.kill()
            adapter.process.wait(10)
