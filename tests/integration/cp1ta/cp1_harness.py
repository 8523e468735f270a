"""The CP1 test harness written for the tests (``ScriptedHarness``), shared by the conftest's fixtures and the tests
that start one themselves. Imported by name: pytest puts this folder on sys.path (the repository's root is not on
it, so ``tests.`` is no package to import from).
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler
from typing import Any

__all__ = ["WAIT_S", "ScriptedHarness", "free_port", "handler_for"]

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


def handler_for(harness: ScriptedHarness) -> type[BaseHTTPRequestHandler]:
    """The request handler of a server that plays ``harness``."""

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
