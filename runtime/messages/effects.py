"""Requests to the robot's queryables (``effect/*``, ``perturb/*``: CP1's test-adapter API) and their replies."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.messages.base import Message

__all__ = [
    "Cancel",
    "EffectReply",
    "PerturbReport",
    "Perturbed",
    "PlaceObstacle",
    "RemoveObstacle",
    "Reset",
    "RunGraph",
    "SetBattery",
    "SetConfig",
]


class RunGraph(Message):
    """Run an instruction graph (CP1 text), cancelling the one running."""

    SCHEMA: ClassVar[str] = "arcus.RunGraph"
    graph_id: str
    graph: str


class SetConfig(Message):
    """Switch the robot to a configuration."""

    SCHEMA: ClassVar[str] = "arcus.SetConfig"
    config: int = Field(ge=0)


class Cancel(Message):
    """Cancel the running graph; the robot stops."""

    SCHEMA: ClassVar[str] = "arcus.Cancel"


class Reset(Message):
    """Place the robot (harness only): at a waypoint, with a heading, a charge, a configuration and a true model."""

    SCHEMA: ClassVar[str] = "arcus.Reset"
    x: float
    y: float
    yaw: float = 0.0
    charge_mwh: float | None = Field(default=None, ge=0.0, description="None: full")
    config: int = Field(ge=0)
    power_model: dict[str, Any] = Field(description="the true power model, Arcus JSON form")
    speed_model: dict[str, Any] | None = Field(
        default=None, description="the true speed model (m/s); moves are capped at it. None: no cap"
    )


class PlaceObstacle(Message):
    """Place an obstacle (CP1: a 1.8 m box) centred at (x, y)."""

    SCHEMA: ClassVar[str] = "arcus.PlaceObstacle"
    x: float = Field(allow_inf_nan=False)
    y: float = Field(allow_inf_nan=False)


class RemoveObstacle(Message):
    """Remove an obstacle placed earlier."""

    SCHEMA: ClassVar[str] = "arcus.RemoveObstacle"
    obstacle_id: str


class SetBattery(Message):
    """Set the battery's charge; never above the current charge (CP1's rule)."""

    SCHEMA: ClassVar[str] = "arcus.SetBattery"
    charge_mwh: float = Field(ge=0.0, allow_inf_nan=False)


class Perturbed(Message):
    """The harness's record of one perturbation it applied (or tried): what, where, and the robot's answer."""

    SCHEMA: ClassVar[str] = "arcus.Perturbed"
    label: str = Field(description="RoboTest's type: op_easy, bp_hard, ...")
    kind: Literal["obstacle", "battery"]
    ratio: float
    leg: int = Field(ge=0, description="index of the target the robot was heading to")
    ok: bool
    cause: str = ""
    message: str = ""
    x: float | None = None
    y: float | None = None
    charge_mwh: float | None = None
    obstacle_id: str = ""


class PerturbReport(Message):
    """The robot's own record of one perturbation request it answered (``perturb/report``, the robot's alone).

    ``requester`` is the identity the request came from, read from the key it asked on (``perturb/<name>`` is the
    harness's, ``perturb/<name>/<identity>`` that identity's). On a secured run the hub admits each identity only on
    its own keys, so ``checked`` is true and the name is proven; on an open run it is what the key claims.
    """

    SCHEMA: ClassVar[str] = "arcus.PerturbReport"
    requester: str = Field(description="harness, perturber, ...: who asked (see checked)")
    checked: bool = Field(description="the run's hub admitted the request under the requester's own grant")
    effect: Literal["place_obstacle", "remove_obstacle", "set_battery"]
    kind: Literal["obstacle", "battery"]
    ok: bool
    cause: str = ""
    message: str = ""
    x: float | None = None
    y: float | None = None
    charge_mwh: float | None = None
    obstacle_id: str = ""


class EffectReply(Message):
    """A queryable's answer: accepted, or refused with a cause."""

    SCHEMA: ClassVar[str] = "arcus.EffectReply"
    ok: bool
    cause: str = ""
    message: str = ""
    obstacle_id: str = Field(default="", description="the id of an obstacle placed (perturb/place_obstacle)")
