"""A mission's start, status and end (``mission/*``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.messages.base import Frozen, Message
from arcus.runtime.messages.plans import FrontEntry, LearningState, TacticOutcome

__all__ = ["MissionDone", "MissionStart", "MissionStatus", "TaskResult"]


class MissionStart(Message):
    """Start a mission (a CP1/RoboTest spec, as JSON)."""

    SCHEMA: ClassVar[str] = "arcus.MissionStart"
    spec: dict[str, Any]
    front: list[FrontEntry] = Field(default_factory=list, description="the learned front, for levels c and d")
    learning: LearningState | None = Field(default=None, description="level d: the offline measurements")


class TaskResult(Frozen):
    """One task: its target and the sim time it was reached (None if never)."""

    target: str
    reached_at: float | None = None


class MissionStatus(Message):
    """Progress: a task was reached."""

    SCHEMA: ClassVar[str] = "arcus.MissionStatus"
    tasks: list[TaskResult]
    charge_mwh: float


class MissionDone(Message):
    """The mission's end: outcome, tasks, final charge."""

    SCHEMA: ClassVar[str] = "arcus.MissionDone"
    outcome: Literal["at-goal", "out-of-battery", "other-outcome"]
    reason: str
    tasks: list[TaskResult]
    charge_mwh: float
    adaptations: list[TacticOutcome] = Field(default_factory=list, description="every plan enacted after the first")
