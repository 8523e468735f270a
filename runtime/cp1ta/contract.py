"""The bodies of CP1's two REST contracts, field for field: the test adapter's (``cp1-ta.yaml``, served) and the test
harness's (``cp1-th.yaml``, called).

Field names are the contract's (``sim-time``, ``obstacleid``, ``tasks-finished``); Python names use underscores and
the models are dumped by alias. Requests are strict (a string is not a number, a boolean is not a number, no field
the contract does not name); what real harnesses rely on beyond the Swagger text (``plan`` on status messages and
``/observe``, a ``cause`` on every 400) is added, and written in ``docs/cp1-adapter.md``.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "BatteryError",
    "BatteryParams",
    "BatteryReply",
    "DoneParams",
    "ErrorParams",
    "ErrorReply",
    "Observation",
    "PlaceError",
    "PlaceParams",
    "PlaceReply",
    "ReadyReply",
    "RemoveError",
    "RemoveParams",
    "RemoveReply",
    "StartReply",
    "StatusCode",
    "StatusParams",
    "TaskFinished",
]

StatusCode = Literal[
    "learning-started",
    "learning-done",
    "adapt-started",
    "adapt-done",
    "charging-started",
    "charging-done",
    "at-waypoint",
    "live",
]


class _Request(BaseModel):
    """A body the harness sends: strict, nothing the contract does not name."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, populate_by_name=True)


class _Reply(BaseModel):
    """A body Arcus sends."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    def body(self) -> dict[str, Any]:
        """The JSON body, under the contract's names, without the optional fields left empty."""
        return self.model_dump(by_alias=True, exclude_none=True)


# --- the test adapter's API (served) -----------------------------------------------------------------------------


class PlaceParams(_Request):
    """``/perturb/place-obstacle``: where to put the obstacle's centre."""

    x: float = Field(allow_inf_nan=False, description="the x-coordinate of the centre of the obstacle placement")
    y: float = Field(allow_inf_nan=False, description="the y-coordinate of the centre of the obstacle placement")


class PlaceReply(_Reply):
    """The obstacle placed: its id and the sim second it landed at."""

    obstacleid: str = Field(description="a unique identifier for this obstacle, to remove it with")
    sim_time: int = Field(
        validation_alias="sim-time",
        serialization_alias="sim-time",
        description="the simulation time when the obstacle was placed",
    )


class RemoveParams(_Request):
    """``/perturb/remove-obstacle``: which obstacle."""

    obstacleid: str = Field(description="the id /perturb/place-obstacle gave")


class RemoveReply(_Reply):
    """The obstacle removed."""

    sim_time: int = Field(
        validation_alias="sim-time",
        serialization_alias="sim-time",
        description="the simulation time when the obstacle was removed",
    )


class BatteryParams(_Request):
    """``/perturb/battery``: the charge to set, mWh (may be fractional)."""

    charge: float = Field(ge=0, allow_inf_nan=False, description="the level to set the battery to, in mWh")


class BatteryReply(_Reply):
    """The battery set; ``message`` says when the asked charge was clamped to the charge the battery had."""

    sim_time: int = Field(
        validation_alias="sim-time",
        serialization_alias="sim-time",
        description="the simulation time when the battery was set",
    )
    message: str | None = Field(default=None, description="what was set, when it differs from what was asked")


class StartReply(_Reply):
    """The mission started."""

    message: str = "the mission has started"


class Observation(_Reply):
    """``/observe``: the robot now, and the plan it follows to its next target."""

    x: float = Field(description="the current x coordinate of the bot")
    y: float = Field(description="the current y coordinate of the bot")
    battery: int = Field(ge=0, description="the current charge of the battery, in mWh")
    sim_time: int = Field(
        validation_alias="sim-time",
        serialization_alias="sim-time",
        ge=0,
        description="the simulation time of this observation",
    )
    plan: list[str] = Field(default_factory=list, description="waypoints of the plan to the next target")


class ErrorReply(_Reply):
    """Every 400 (and every other 4xx): why, and what went wrong; nothing was changed."""

    cause: str = Field(description="a reason for the error condition")
    message: str = Field(description="human readable info about what went wrong")


class PlaceError(_Reply):
    """A 400 of ``/perturb/place-obstacle`` (the contract spells ``bad-coordiantes`` so)."""

    cause: Literal["bad-coordiantes", "other-error"] = Field(description="a reason for the error condition")
    message: str = Field(description="human readable info about what went wrong")


class RemoveError(_Reply):
    """A 400 of ``/perturb/remove-obstacle``: ``bad-obstacleid`` for an id place-obstacle did not give out."""

    cause: Literal["bad-obstacleid", "other-error"] = Field(description="a reason for the error condition")
    message: str = Field(description="human readable info about what went wrong")


class BatteryError(_Reply):
    """A 400 of ``/perturb/battery`` (the contract has only ``message``; ``cause`` is Arcus's, as on the others)."""

    message: str = Field(description="human readable info about what went wrong")
    cause: Literal["bad-charge", "other-error"] = Field(description="a reason for the error condition")


# --- the test harness's API (called) -----------------------------------------------------------------------------


class ReadyReply(BaseModel):
    """The harness's answer to ``/ready``: the test configuration (unknown fields are tolerated and ignored)."""

    model_config = ConfigDict(extra="ignore", strict=True, frozen=True, populate_by_name=True)

    level: Literal["a", "b", "c", "d"]
    start_loc: str = Field(validation_alias="start-loc", serialization_alias="start-loc")
    target_locs: list[str] = Field(validation_alias="target-locs", serialization_alias="target-locs", min_length=1)
    power_model: int = Field(default=0, validation_alias="power-model", serialization_alias="power-model", ge=0, le=99)
    discharge_budget: int = Field(
        default=10, validation_alias="discharge-budget", serialization_alias="discharge-budget", ge=2, le=1048576
    )


class StatusParams(_Reply):
    """``/status``: one status code, the robot at that sim second, and the plan to the next target."""

    status: StatusCode
    x: float
    y: float
    charge: int = Field(ge=0)
    sim_time: int = Field(validation_alias="sim-time", serialization_alias="sim-time", ge=0)
    plan: list[str] | None = Field(default=None, description="live, at-waypoint, adapt-done: the plan's waypoints")


class TaskFinished(_Reply):
    """One target reached: where the robot was and when."""

    x: float
    y: float
    sim_time: int = Field(validation_alias="sim-time", serialization_alias="sim-time")
    name: str


class DoneParams(_Reply):
    """``/done``: the robot at the end, the outcome, every task finished."""

    x: float
    y: float
    charge: int = Field(ge=0)
    sim_time: int = Field(validation_alias="sim-time", serialization_alias="sim-time", ge=0)
    tasks_finished: list[TaskFinished] = Field(validation_alias="tasks-finished", serialization_alias="tasks-finished")
    outcome: Literal["at-goal", "out-of-battery"]
    message: str = ""


class ErrorParams(_Reply):
    """``/error``: a non-recoverable error; the harness ends the test."""

    error: Literal["parsing-error", "learning-error", "other-error"]
    message: str = ""
