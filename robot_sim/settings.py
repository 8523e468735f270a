"""Settings of the robot process (the ``[sim]`` table of ``arcus.toml``)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["SimSettings"]


class SimSettings(BaseModel):
    """Physics, telemetry rates and the battery. Times are sim seconds, charge mWh, speeds m/s."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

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
