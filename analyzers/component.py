"""The analysis component: runs the analyzers over a replica of the model; publishes problems and operations."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence

import structlog

from analyzers.base import Analyzer
from runtime.messages import ModelChange, ModelOp
from runtime.model.knowledge import Knowledge
from runtime.model.replica import follow_model
from runtime.ports import Bus

__all__ = ["COMPONENT", "AnalysisComponent"]

COMPONENT = "analysis"
log = structlog.get_logger(component=COMPONENT)


class AnalysisComponent:
    """``model/changes`` -> ``analysis/problems`` and ``analysis/ops``."""

    def __init__(self, bus: Bus, analyzers: Sequence[Analyzer]) -> None:
        self._bus = bus
        self._analyzers = tuple(analyzers)

    async def _on_change(self, model: Knowledge, change: ModelChange) -> None:
        keys = self._bus.keys
        for analyzer in self._analyzers:
            for finding in analyzer.on_change(model, change):
                for operation in finding.operations:
                    op = ModelOp(sim_time=change.sim_time, operation=operation)
                    await self._bus.publish(keys.key("analysis", "ops"), op, analyzer.name)
                problem = finding.problem(model, change.sim_time, seen_wall_ns=time.time_ns())
                log.info("symptom_detected", analyzer=analyzer.name, kind=finding.kind, detail=finding.detail)
                await self._bus.publish(keys.key("analysis", "problems"), problem, analyzer.name)

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Analyze until cancelled."""
        async with self._bus.alive(COMPONENT):
            await follow_model(self._bus, COMPONENT, self._on_change, ready)
