"""The loop's parts: what it consumes, which components it holds and which can run apart, and how each is built.

The live loop (:mod:`arcus.runtime.loop.dataflow`) and a component apart (:mod:`arcus.runtime.loop.member`) build
their components here, so a component is the same code wherever it runs.
"""

from __future__ import annotations

from arcus.analyzers.base import Analyzer
from arcus.analyzers.component import AnalysisComponent
from arcus.analyzers.drift import DriftAnalyzer
from arcus.analyzers.energy import EnergyPredictor
from arcus.analyzers.mission import MissionAnalyzer
from arcus.gauges.battery import BatteryGauge
from arcus.gauges.ig import InstructionGauge
from arcus.gauges.location import LocationGauge
from arcus.gauges.obstacle import ObstacleGauge
from arcus.probes.battery import BatteryProbe
from arcus.probes.ig import InstructionProbe
from arcus.probes.location import LocationProbe
from arcus.probes.scan import ScanProbe
from arcus.runtime import ports
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.loop.stage import Stage
from arcus.runtime.messages import Battery, Clock, IgEvent, Message, Pose, Scan, Scene, Tick, TurnCall
from arcus.runtime.planning.component import PlannerComponent
from arcus.runtime.planning.replanner import Replanner
from arcus.runtime.settings import ArcusSettings
from arcus.tactics.executor import MissionExecutor

__all__ = [
    "APART",
    "EXECUTOR_INPUTS",
    "FLEET_KEY",
    "OPS",
    "STAGES",
    "START_KEY",
    "TELEMETRY",
    "TELEMETRY_AHEAD_S",
    "TURNED",
    "TurnCall",
    "build_analysis",
    "build_executor",
    "build_planner",
    "build_stages",
    "turn_key",
]

#: The robot's telemetry the loop consumes, by key, with its message type.
TELEMETRY: dict[str, type[Message]] = {
    "sim/clock": Clock,
    "sim/pose": Pose,
    "sim/battery": Battery,
    "sim/ig": IgEvent,
    "sim/scan": Scan,
    "sim/scene": Scene,
    "sim/tick": Tick,
}
#: How far ahead of the loop's time one robot message may be (a mission's default timeout, ``mission.timeout_s``):
#: beyond it the message is refused, so one clock at 1e300 cannot end every later mission at once (issue 14).
TELEMETRY_AHEAD_S = 3600.0
#: Where mission starts are asked for (a queryable of the daemon), relative to the robot's keys.
START_KEY = "mission/start"
#: Where model operations come from (the model manager's inputs; ``loop/ops``: what the fleet told the loop).
OPS = ("gauge/ops", "analysis/ops", "tactic/ops", "loop/ops")
#: Where a fleet's loops tell each other what they found (relative to the run, not to a robot).
FLEET_KEY = "fleet/blocked"

#: The probes and gauges, by name (each can run in a process of its own).
STAGES = (
    "battery_probe",
    "location_probe",
    "ig_probe",
    "scan_probe",
    "battery_gauge",
    "location_gauge",
    "ig_gauge",
    "obstacle_gauge",
)
#: The components apart that the loop hands their inputs in turns (``turn/<name>``): a probe may be given less
#: than it could see (what the robot sends after a mission's end), the executor must be told the loop's time.
TURNED = frozenset({*STAGES, "executor"})
#: The components that can run in a process of their own (``arcus component``).
APART = frozenset({"planner", "analysis", "model_manager", *TURNED})
#: Where the executor's input for each call of a turn (:data:`~arcus.runtime.messages.TurnCall`) is.
EXECUTOR_INPUTS: dict[str, str] = {
    "start": "loop/inputs",
    "lost": "loop/inputs",
    "change": "model/changes",
    "plan": "plan/plans",
    "stop": "",
}


def turn_key(name: str) -> str:
    """Where the loop hands component ``name`` apart its inputs in turns (relative)."""
    return f"turn/{name}"


def build_stages(env: EnvMap) -> list[Stage]:
    """Return the probes and gauges of the loop, upstream first."""
    return [
        BatteryProbe(),
        LocationProbe(env),
        InstructionProbe(),
        ScanProbe(),
        BatteryGauge(),
        LocationGauge(),
        InstructionGauge(),
        ObstacleGauge(),
    ]


def build_analysis(env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> AnalysisComponent:
    """The analysis component and its analyzers (the loop's, or one apart)."""
    planner = settings.planner
    analyzers: list[Analyzer] = [
        MissionAnalyzer(),
        EnergyPredictor(env, planner.floor_mwh, planner.energy_margin),
        DriftAnalyzer(),
    ]
    return AnalysisComponent(analyzers, clock)


def build_executor(env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> MissionExecutor:
    """The tactic executor (the loop's, or one apart)."""
    return MissionExecutor(env, settings.mission, settings.planner, settings.sim.capacity_mwh, clock)


def build_planner(env: EnvMap, settings: ArcusSettings, clock: ports.Clock) -> PlannerComponent:
    """The planner component (the loop's, or one apart)."""
    sim = settings.sim
    return PlannerComponent(Replanner(env, settings.planner, sim.capacity_mwh, sim.charge_rate_mwh_per_s), clock)
