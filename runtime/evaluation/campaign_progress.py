"""How far a campaign has got, and how it shows: the counts of ``arcus harness run`` and its progress display.

:class:`CampaignCounts` is what :func:`arcus.runtime.evaluation.campaign.run_campaign` returns and hands its
``progress`` after each finished pair; :class:`CampaignProgress` draws it, live on a terminal, a line a pair otherwise.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from arcus.runtime.evaluation.results import ResultRow
from arcus.runtime.progress import is_terminal

__all__ = ["CampaignCounts", "CampaignProgress"]


@dataclass
class CampaignCounts:
    """What a campaign has done so far."""

    total: int
    done: int = 0
    failed: int = 0
    running: int = 0
    outcomes: Counter[str] = field(default_factory=Counter)

    def to_json(self) -> dict[str, Any]:
        """Return the counts as JSON."""
        return {
            "pairs": self.total,
            "done": self.done,
            "errors": self.failed,
            "outcomes": dict(sorted(self.outcomes.items())),
        }


class CampaignProgress:
    """Shows a campaign as it runs: a live line on a terminal (rich), one plain line per finished pair otherwise.

    Not :func:`arcus.runtime.progress.progress`: the total is known only once the campaign has read its specs, and off a
    terminal every finished pair gets its line (with the running and failed counts), not one per tenth.
    """

    def __init__(self, stream: Any = None) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self._start = time.monotonic()
        self._live: Any = None
        self._task: Any = None
        self._announced = False
        if is_terminal(self._stream):
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            from arcus.runtime.verbosity import console_kwargs

            self._live = Progress(
                TextColumn("campaign"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("running {task.fields[running]}  failed {task.fields[failed]}"),
                TimeElapsedColumn(),
                TextColumn("eta"),
                TimeRemainingColumn(),
                console=Console(file=self._stream, **console_kwargs()),
                transient=False,
            )

    def __enter__(self) -> CampaignProgress:
        if self._live is not None:
            self._live.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.stop()

    def update(self, counts: CampaignCounts, row: ResultRow | None) -> None:
        """Redraw (terminal) or print the finished pair (plain)."""
        if self._live is not None:
            if self._task is None:
                self._task = self._live.add_task("campaign", total=counts.total, running=0, failed=0)
            self._live.update(self._task, completed=counts.done, running=counts.running, failed=counts.failed)
            if row is not None and row.status == "error":
                self._live.console.print(f"error  {row.test} {row.level}: {row.error}")
            return
        if row is None:
            if not self._announced:
                self._announced = True
                print(f"campaign: {counts.total} runs to do", file=self._stream, flush=True)
            return
        elapsed = time.monotonic() - self._start
        eta = elapsed / counts.done * (counts.total - counts.done)
        what = f"{row.outcome} {row.tasks_reached}/{row.tasks_total}" if row.status == "ok" else f"error: {row.error}"
        print(
            f"[{counts.done}/{counts.total}] {row.test} {row.level}: {what} ({row.wall_seconds:.1f} wall s)  "
            f"running {counts.running}  failed {counts.failed}  elapsed {elapsed:.0f} s  eta {eta:.0f} s",
            file=self._stream,
            flush=True,
        )
