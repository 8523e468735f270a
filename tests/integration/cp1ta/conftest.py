"""A CP1 test harness written for the tests: it serves ``cp1-th.yaml`` on a free 127.0.0.1 port, one request at a
time (as RoboTest's Flask harness does), and records every request the test adapter makes.

The test itself plays the harness's driver thread: it waits for statuses (``wait_for``) and calls the adapter's API.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path
from typing import Any

import httpx
import pytest

#: Wall seconds a test waits for the adapter to say something before it fails.
WAIT_S = 60.0


def free_port() -> int:
    """A port nothing listens on now, on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class ScriptedHarness:
    """The harness side: answers ``/ready`` with ``config``, acknowledges the rest, keeps what came in order."""

    config: dict[str, Any]
    received: list[dict[str, Any]] = field(default_factory=list)
    on_done: Callable[[], None] | None = None  # called while /done is being handled (the adapter is still up)
    ready_answers: bool = True
    changed: threading.Condition = field(default_factory=threading.Condition)
    port: int = 0

    def wait_for(self, pred: Callable[[dict[str, Any]], bool], what: str, timeout: float = WAIT_S) -> dict[str, Any]:
        """The first request received that satisfies ``pred`` (waiting for it)."""
        deadline = time.monotonic() + timeout
        with self.changed:
            while True:
                for item in self.received:
                    if pred(item):
                        return item
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"the adapter never sent {what}; got {[r['path'] for r in self.received]}")
                self.changed.wait(left)

    def statuses(self, code: str | None = None) -> list[dict[str, Any]]:
        """Every /status received (of one code)."""
        with self.changed:
            return [r for r in self.received if r["path"] == "/status" and (code is None or r["status"] == code)]

    @property
    def url(self) -> str:
        """Where the harness listens."""
        return f"http://127.0.0.1:{self.port}"


def _handler(harness: ScriptedHarness) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:  # quiet
            pass

        def _reply(self, code: int, body: Any) -> None:
            data = json.dumps(body).encode()
            self.send_response(code)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def do_POST(self) -> None:
            length = int(self.headers.get("Content-Length") or 0)
            raw = self.rfile.read(length) if length else b""
            body = json.loads(raw) if raw else {}
            with harness.changed:
                harness.received.append({"path": self.path, **body})
                harness.changed.notify_all()
            if self.path == "/ready":
                if not harness.ready_answers:
                    self._reply(503, {"message": "not yet"})
                    return
                self._reply(200, harness.config)
            elif self.path == "/done" and harness.on_done is not None:
                harness.on_done()
                self._reply(200, {"ack": True})
            else:
                self._reply(200, {"ack": True})

    return Handler


@pytest.fixture
def scripted_harness() -> Iterator[Callable[[dict[str, Any]], ScriptedHarness]]:
    """Start harnesses on free ports (one request at a time); stopped at the end of the test."""
    servers: list[HTTPServer] = []

    def start(config: dict[str, Any]) -> ScriptedHarness:
        harness = ScriptedHarness(config)
        server = HTTPServer(("127.0.0.1", 0), _handler(harness))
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
        command = [sys.executable, "-m", "runtime.cli", "serve-cp1", "--th", harness_url, "--port", str(port)]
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
