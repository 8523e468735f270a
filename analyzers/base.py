"""What an analyzer is, and its lifecycle.

An analyzer watches the model (a replica kept from ``model/changes``) and reports a :class:`Finding` when the
mission needs a new plan; it may also ask for model operations (an edge is blocked).

- ``__init__``: configuration (thresholds); no bus.
- per change: ``on_change(model, change)`` is pure and fast; it sees the model after the change and the change
  itself, and nothing else (no clock), so a replay gives the same findings.
- shutdown: nothing to release.

Analyzers act only in the adaptive levels (c, d); in a and b the runtime is the reactive baseline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from arcus.runtime.messages import ModelChange, Operation, Problem, ProblemKind
from arcus.runtime.model.knowledge import Knowledge

__all__ = ["Analyzer", "Finding"]


@dataclass(frozen=True)
class Finding:
    """A problem for the planner, and the model operations that record what was found."""

    kind: ProblemKind
    detail: str
    operations: tuple[Operation, ...] = field(default=())

    def problem(self, model: Knowledge, sim_time: float, seen_wall_ns: int = 0) -> Problem:
        """The problem this finding raises on ``model`` (the live loop and the replay build it the same way)."""
        return Problem(
            sim_time=sim_time,
            kind=self.kind,
            graph_id=model.mission.graph_id,
            detail=self.detail,
            version=model.version,
            operations=list(self.operations),
            seen_wall_ns=seen_wall_ns,
        )


class Analyzer(Protocol):
    """A pure check of the model."""

    @property
    def name(self) -> str:
        """The analyzer's name."""
        ...

    def on_change(self, model: Knowledge, change: ModelChange) -> list[Finding]:
        """Return what this change reveals."""
        ...
