"""RunStatusLine: one line on a terminal that follows a run as the recorder writes it.

``t 123.4 s  tasks 2/5  charge 28516 mWh (88%)  config 1047552  last tactic_enacted``, redrawn in place at most a few
times a wall second (the wall clock paces the drawing only; what it shows is the recorded messages' content). A
recorder observer (``McapRecorder(observers=...)``); ``arcus run`` adds one when stderr is a terminal.

The line is rich's live display: while it is up, whatever is written to stderr (the log lines ``-v`` shows, the
robot's relayed events) is printed above it, each on its own line, and the line is drawn again below.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any, TextIO

from arcus.runtime.verbosity import console_kwargs

__all__ = ["RunStatusLine"]

_REDRAW_S = 0.2


class RunStatusLine:
    """Follows sim time, tasks, charge, configuration and the last log event; draws them on ``stream``."""

    def __init__(self, stream: TextIO | None = None, *, redraw_s: float = _REDRAW_S) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self._redraw_s = redraw_s
        self._drawn_at: float | None = None
        self._live: Any = None
        self.draws = 0
        self.sim_time = 0.0
        self.tasks: tuple[int, int] | None = None
        self.charge: tuple[float, float] | None = None
        self.config: int | None = None
        self.last_event = ""

    def open(self) -> None:
        """Start the live display (stderr written meanwhile goes above it)."""
        if self._live is not None:
            return
        from rich.console import Console
        from rich.live import Live
        from rich.text import Text

        console = Console(file=self._stream, **console_kwargs())
        self._live = Live(
            Text(self.render()), console=console, auto_refresh=False, redirect_stdout=False, redirect_stderr=True
        )
        self._live.start()

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        """Fold one recorded message into the line; redraw it if the last drawing is old enough."""
        self.sim_time = max(self.sim_time, log_ns / 1e9)
        name = topic.rsplit("/", 2)
        kind = "/".join(name[-2:])
        if kind in ("sim/battery", "mission/status", "mission/done", "log/daemon"):
            self._fold(kind, json.loads(payload))
        now = time.monotonic()
        if self._drawn_at is None or now - self._drawn_at >= self._redraw_s:
            self._drawn_at = now
            self._draw()

    def _fold(self, kind: str, body: dict[str, Any]) -> None:
        if kind == "sim/battery":
            self.charge = (float(body["charge_mwh"]), float(body["capacity_mwh"]))
            self.config = int(body["config"])
        elif kind in ("mission/status", "mission/done"):
            tasks = body["tasks"]
            self.tasks = (sum(1 for t in tasks if t["reached_at"] is not None), len(tasks))
        else:
            self.last_event = str(body["message"]).split(" ", 1)[0]

    def render(self) -> str:
        """Return the status line as it would be drawn now."""
        parts = [f"t {self.sim_time:7.1f} s"]
        if self.tasks is not None:
            parts.append(f"tasks {self.tasks[0]}/{self.tasks[1]}")
        if self.charge is not None:
            charge, capacity = self.charge
            parts.append(f"charge {charge:.0f} mWh ({100 * charge / capacity:.0f}%)")
        if self.config is not None:
            parts.append(f"config {self.config}")
        if self.last_event:
            parts.append(f"last {self.last_event}")
        return "  ".join(parts)

    def _draw(self) -> None:
        if self._live is None:
            self.open()
        from rich.text import Text

        self._live.update(Text(self.render()), refresh=True)
        self.draws += 1

    def close(self) -> None:
        """Draw the final state and end the display, so what follows starts on a fresh line."""
        self._draw()
        self._live.stop()
        self._live = None
