"""Lockstep markers and the loop's own records (inputs, effect exchanges, logs, heartbeats): what replay needs."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.messages.base import Frozen, Message
from arcus.runtime.messages.effects import EffectReply
from arcus.runtime.messages.foxglove import Time
from arcus.runtime.messages.mission import MissionStart

__all__ = [
    "FLEET_REASON",
    "EffectExchange",
    "FleetFact",
    "Frontier",
    "Heartbeat",
    "LogRecord",
    "LoopInput",
    "Produced",
    "Tick",
    "Turn",
    "TurnCall",
]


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
    reply: EffectReply | None = Field(
        default=None, description="the executor's answer to a mission start (turn/executor, call start)"
    )


#: What a turn asks (:class:`Turn`): a probe's or gauge's step, or one of the executor's handlers.
TurnCall = Literal["step", "start", "lost", "change", "plan", "stop"]


class Turn(Message):
    """The loop's word to a component apart that takes its inputs in turns (a probe, a gauge, the executor):
    handle the input ``input_seq`` of ``input_source`` on ``input_key`` now (``turn/<component>``). The loop gives
    such a component only what it routes to it, in the loop's order, so one whose input the loop may drop (a
    robot message after the mission's end) or must be told more of (the executor: the loop's time, which call)
    decides as it would inside. Its frontier names the turn as what it consumed."""

    SCHEMA: ClassVar[str] = "arcus.Turn"
    call: TurnCall = Field(
        description="step: a probe's or gauge's input; the executor's start, lost, change, plan, stop"
    )
    input_key: str = Field(default="", description="the input's key, relative (sim/battery); empty for stop")
    input_source: str = ""
    input_seq: int = Field(default=0, ge=0)
    now: float = Field(description="the loop's sim time as it hands the input over (s)")


class EffectExchange(Message):
    """One query the loop made of the robot and the reply it got (recorded: replay answers from it)."""

    SCHEMA: ClassVar[str] = "arcus.EffectExchange"
    effect: str = Field(description="the queryable, relative: effect/run_graph, effect/cancel")
    request: dict[str, Any]
    reply: EffectReply


#: How a blocked edge another robot of the fleet found is named in the model (``OpBlockEdge.reason`` starts so).
FLEET_REASON = "fleet:"


class FleetFact(Message):
    """What one robot's loop found that every other robot of its fleet should know (``arcus/<run>/fleet/blocked``):
    an edge of the shared map it found blocked, and when (docs/fleet.md)."""

    SCHEMA: ClassVar[str] = "arcus.FleetFact"
    robot: str = Field(description="the robot whose loop found it")
    tick: int = Field(ge=0, description="that robot's lockstep tick when it found it")
    kind: Literal["blocked-edge"] = "blocked-edge"
    a: str
    b: str
    reason: str = ""


class LoopInput(Message):
    """An input the loop consumed that is not robot telemetry, and where in the telemetry it came (recorded)."""

    SCHEMA: ClassVar[str] = "arcus.LoopInput"
    kind: Literal["mission-start", "robot-lost", "component-lost", "fleet-fact"]
    after: int = Field(ge=0, description="robot messages the loop had consumed before this one")
    start: MissionStart | None = None
    component: str | None = Field(default=None, description="component-lost: the component apart that went away")
    fact: FleetFact | None = Field(default=None, description="fleet-fact: what another robot's loop found")


class LogRecord(Message):
    """A log line (foxglove.Log)."""

    SCHEMA: ClassVar[str] = "foxglove.Log"
    timestamp: Time
    level: int = Field(description="foxglove.Log level: 1 debug, 2 info, 3 warning, 4 error, 5 fatal")
    message: str
    name: str
    file: str = ""
    line: int = 0
