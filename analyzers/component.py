"""The analysis component: runs the analyzers on the model after each change; returns problems and operations."""

from __future__ import annotations

from collections.abc import Sequence

import structlog

from arcus.analyzers.base import Analyzer
from arcus.runtime.loop.flow import Emit
from arcus.runtime.messages import ModelChange, ModelOp
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.ports import Clock

__all__ = ["COMPONENT", "AnalysisComponent"]

COMPONENT = "analysis"
log = structlog.get_logger(component=COMPONENT)


class AnalysisComponent:
    """``model/changes`` -> ``analysis/problems`` and ``analysis/ops`` (each signed by its analyzer)."""

    name = COMPONENT

    def __init__(self, analyzers: Sequence[Analyzer], clock: Clock) -> None:
        self._analyzers = tuple(analyzers)
        self._clock = clock  # stamps when a problem was seen (``seen_wall_ns``), which nothing decides on

    def on_change(self, model: Knowledge, change: ModelChange) -> list[Emit]:
        """Return what the analyzers find in ``model`` after ``change``: operations first, then the problem."""
        out: list[Emit] = []
        for analyzer in self._analyzers:
            for finding in analyzer.on_change(model, change):
                for operation in finding.operations:
                    op = ModelOp(sim_time=change.sim_time, operation=operation)
                    out.append(Emit("analysis/ops", op, analyzer.name))
                problem = finding.problem(model, change.sim_time, seen_wall_ns=self._clock.wall_ns())
                log.info("symptom_detected", analyzer=analyzer.name, kind=finding.kind, detail=finding.detail)
                out.append(Emit("analysis/problems", problem, analyzer.name))
        return out
