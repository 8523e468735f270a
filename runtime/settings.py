"""Settings: one pydantic tree, loaded once from one TOML file by the composition root.

Every default lives here. ``arcus.toml`` may set any of them::

    [zenoh]
    listen = ["tcp/127.0.0.1:7447"]
    [sim]
    time_step_s = 0.02
    [mission]
    task_radius_m = 2.0
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from arcus.runtime.errors import InputError

__all__ = [
    "ArcusSettings",
    "FleetSettings",
    "MissionSettings",
    "PlannerSettings",
    "RecorderSettings",
    "SimSettings",
    "TimingSettings",
    "ZenohEndpoints",
    "load_settings",
]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class ZenohEndpoints(BaseModel):
    """Where sessions listen and connect. Loopback only unless ``allow_remote`` (open runs, with ``insecure``) or
    the run is secured and its endpoints are ``tls/`` (mutual TLS, docs/security.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    listen: list[str] = Field(default_factory=lambda: [DEFAULT_ENDPOINT])
    connect: list[str] = Field(default_factory=list)
    allow_remote: bool = False
    insecure: bool = Field(
        default=False, description="allow an open session beyond loopback (anyone who reaches it drives the robot)"
    )
    certificate_lifetime_h: float = Field(
        default=24.0,
        gt=0.0,
        le=24.0 * 366,
        description="how long a secured daemon's certificates last: the run's expected life (a new run, a new CA)",
    )


class SimSettings(BaseModel):
    """Physics, telemetry rates and the battery. Times are sim seconds, charge mWh, speeds m/s."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    frame_prefix: str = Field(
        default="", description="before the robot's frame (base_link): a fleet's robot's id and a slash (bot2/)"
    )

    time_step_s: float = Field(default=0.02, gt=0.0, le=0.1, description="fixed physics step")
    real_time_factor: float = Field(
        default=0.0, ge=0.0, description="cap on sim seconds per wall second; 0 steps as fast as it can"
    )
    clock_hz: float = Field(default=2.0, gt=0.0, description="sim/clock rate in sim time")
    pose_hz: float = Field(default=5.0, gt=0.0, description="sim/pose rate in sim time")
    battery_period_s: float = Field(default=1.0, gt=0.0, description="sim/battery period in sim time")
    capacity_mwh: float = Field(default=32560.0, gt=0.0, description="battery capacity (CP1 controller's)")
    charge_rate_mwh_per_s: float = Field(default=69.9555, gt=0.0, description="charging rate (CP1 config.json)")
    station_radius_m: float = Field(default=1.5, gt=0.0, description="how close to a station Charge works")
    no_progress_s: float = Field(default=10.0, gt=0.0, description="an instruction fails after this long stuck")
    max_speed_mps: float = Field(default=1.0, gt=0.0, description="the robot's top speed")
    position_tolerance_m: float = Field(default=0.25, gt=0.0, description="MoveAbsH arrives within this")
    heading_tolerance_rad: float = Field(default=0.05, gt=0.0, description="MoveAbsH turns to within this")
    walls: bool = Field(default=True, description="build the map's walls as bodies")
    scan_hz: float = Field(default=5.0, gt=0.0, description="sim/scan rate in sim time")
    scan_rays: int = Field(default=15, ge=1, description="rays per scan, spread over scan_fov_rad")
    scan_fov_rad: float = Field(default=1.5708, gt=0.0, description="scan field of view, centred ahead")
    scan_range_m: float = Field(default=10.0, gt=0.0, description="scan range")
    obstacle_size_m: float = Field(default=1.8, gt=0.0, description="edge of a placed obstacle (CP1: 1.8 m)")
    obstacle_stop_m: float = Field(default=1.5, gt=0.0, description="an obstacle this close ahead fails a move")
    obstacle_waypoint_clearance_m: float = Field(
        default=1.5, ge=0.0, description="obstacles may not be placed closer than this to a waypoint"
    )
    obstacle_corridor_m: float = Field(
        default=3.0, gt=0.0, description="obstacles must be within this of an edge of the map (else off the map)"
    )


class MissionSettings(BaseModel):
    """How missions are judged."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    task_radius_m: float = Field(default=2.0, gt=0.0, description="CP1: a task counts within 2 m of the target")
    speed_mps: float = Field(default=0.68, gt=0.0, description="speed of the default configuration's moves")
    timeout_s: float = Field(default=3600.0, gt=0.0, description="sim seconds before other-outcome")


class PlannerSettings(BaseModel):
    """The adaptive levels' planner (native, over the learned front) and its analyzers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    reconfigurations: int = Field(default=6, ge=0, description="K: reconfigurations allowed per plan")
    floor_mwh: float = Field(default=3255.0, ge=0.0, description="the charge a plan may never go below")
    omega_rad_s: float = Field(default=0.3, gt=0.0, description="turning rate the planner assumes")
    reconf_time_s: float = Field(default=5.0, ge=0.0, description="time the planner charges per reconfiguration")
    max_expansions: int = Field(
        default=200_000, ge=1, description="planning bound (deterministic); when hit: best so far or reactive"
    )
    energy_margin: float = Field(default=1.1, ge=1.0, description="the energy predictor's safety factor")
    max_replans: int = Field(default=40, ge=1, description="a mission gives up (other-outcome) after this many plans")
    reactive_threshold: float = Field(
        default=0.1, gt=0.0, lt=1.0, description="levels a/b: after a task, charge below this share of capacity"
    )


class TimingSettings(BaseModel):
    """How sim time and the loop's decisions are interleaved (docs/time-and-determinism.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    mode: Literal["lockstep", "free"] = Field(
        default="lockstep",
        description="lockstep: the robot steps a tick only once the loop (and the harness) consumed the last; "
        "free: the robot steps as fast as it can while the loop decides (for --attach and perturbing by hand)",
    )
    tick_s: float = Field(
        default=0.5, gt=0.0, le=5.0, description="lockstep: sim seconds the robot steps per tick (25 physics steps)"
    )
    decision_sim_s: float = Field(
        default=0.0,
        ge=0.0,
        description="sim seconds a plan takes to reach the executor (a stated model of planning time; 0: none)",
    )
    decision_sim_s_per_expansion: float = Field(
        default=0.0, ge=0.0, description="and sim seconds more per label the planner expanded (0: none)"
    )
    release_on: Literal["release", "consumed"] = Field(
        default="release",
        description="lockstep: the marker the robot waits for: the harness's release, or the daemon's consumed "
        "(when no harness takes part)",
    )
    stall_wall_s: float = Field(
        default=300.0,
        ge=0.0,
        description="wall seconds a run's mission may stand still in sim time (the robot or the loop wedged, both "
        "holding their tokens) before the run fails saying where each thread stood; 0: no bound",
    )


class FleetSettings(BaseModel):
    """Several robots in one run (``arcus run A.json B.json``; docs/fleet.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    members: list[str] = Field(
        default_factory=list, description="the fleet's robot ids, in order (empty: one robot, no fleet)"
    )
    share: bool = Field(
        default=True,
        description="each loop tells the fleet the edges it finds blocked, and takes in what the others found",
    )

    @property
    def sharing(self) -> bool:
        """Whether the loops of this run share what they find (a fleet, with sharing on)."""
        return self.share and len(self.members) > 1


class RecorderSettings(BaseModel):
    """Where and how recordings are written."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    directory: str = "runs"
    chunk_size: int = Field(default=256 * 1024, ge=1024, description="bytes per MCAP chunk")


class ArcusSettings(BaseModel):
    """Everything Arcus can be told, with its default."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    robot: str = "bot"
    zenoh: ZenohEndpoints = Field(default_factory=ZenohEndpoints)
    sim: SimSettings = Field(default_factory=SimSettings)
    mission: MissionSettings = Field(default_factory=MissionSettings)
    planner: PlannerSettings = Field(default_factory=PlannerSettings)
    recorder: RecorderSettings = Field(default_factory=RecorderSettings)
    timing: TimingSettings = Field(default_factory=TimingSettings)
    fleet: FleetSettings = Field(default_factory=FleetSettings)


def load_settings(path: str | Path | None) -> ArcusSettings:
    """Load settings from a TOML file (defaults when ``path`` is None).

    Raises:
        InputError: naming the file and the first field that is wrong.
    """
    if path is None:
        return ArcusSettings()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), "", str(exc)) from exc
    try:
        return ArcusSettings.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise InputError(str(path), ".".join(str(p) for p in first["loc"]), first["msg"]) from None
