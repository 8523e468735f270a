"""Lockstep markers and the loop's own records (inputs, effect exchanges, logs, heartbeats): what replay needs."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.messages.base import Frozen, Message
from arcus.runtime.messages.effects import EffectReply
from arcus.runtime.messages.foxglove import Time
from arcus.runtime.messages.mission import MissionStart

__all__ = ["EffectExchange", "Frontier", "Heartbeat", "LogRecord", "LoopInput", "Produced", "Tick"]


class Heartbeat(Message):
    """A component saying it is alive, with counts of what it did."""

    SCHEMA: ClassVar[str] = "arcus.Heartbeat"
    received: int = 0
    rejected: int = 0


class Tick(Message):
    """A lockstep marker: on ``sim/tick`` the robot has published everything up to ``sim_time`` and waits; on
    ``lockstep/consumed`` the daemon has consumed it all and has no decision in flight; on ``lockstep/release``
    the harness has also acted on it, and the robot may step on. ``round`` counts markers at one tick."""

    SCHEMA: ClassVar[str] = "arcus.Tick"
    tick: int = Field(ge=0, description="ticks stepped since the reset")
    round: int = Field(ge=0, description="markers sent at this tick (effects made while waiting add one)")
    version: int = Field(default=0, ge=0, description="lockstep/consumed: the model version the loop is at")
    adapting: bool = Field(
        default=False, description="lockstep/consumed: a problem about the running plan is not yet answered"
    )


class Produced(Frozen):
    """One message a component published: where, as whom, its number."""

    key: str = Field(description="relative: plan/plans, analysis/problems, model/changes")
    source: str
    seq: int = Field(ge=1)


class Frontier(Message):
    """How far a component in a process of its own has consumed (``frontier/<component>``): it has handled the
    input ``consumed_seq`` of ``consumed_source`` on ``consumed_key`` and published ``outputs`` for it, in their
    order (none: it had nothing to say). The loop passes no further until it has the frontier and every output."""

    SCHEMA: ClassVar[str] = "arcus.Frontier"
    consumed_key: str = Field(description="the input's key, relative (analysis/problems)")
    consumed_source: str = Field(description="the input's source")
    consumed_seq: int = Field(ge=0, description="the input's seq")
    outputs: list[Produced] = Field(default_factory=list, description="what the component published for it")


class EffectExchange(Message):
    """One query the loop made of the robot and the reply it got (recorded: replay answers from it)."""

    SCHEMA: ClassVar[str] = "arcus.EffectExchange"
    effect: str = Field(description="the queryable, relative: effect/run_graph, effect/cancel")
    request: dict[str, Any]
    reply: EffectReply


class LoopInput(Message):
    """An input the loop consumed that is not robot telemetry, and where in the telemetry it came (recorded)."""

    SCHEMA: ClassVar[str] = "arcus.LoopInput"
    kind: Literal["mission-start", "robot-lost", "component-lost"]
    after: int = Field(ge=0, description="robot messages the loop had consumed before this one")
    start: MissionStart | None = None
    component: str | None = Field(default=None, description="component-lost: the component apart that went away")


class LogRecord(Message):
    """A log line (foxglove.Log)."""

    SCHEMA: ClassVar[str] = "foxglove.Log"
    timestamp: Time
    level: int = Field(description="foxglove.Log level: 1 debug, 2 info, 3 warning, 4 error, 5 fatal")
    message: str
    name: str
    file: str = ""
    line: int = 0
