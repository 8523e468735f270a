"""The robot's brain stem: executes instruction graphs on a world, keeps the battery, emits telemetry.

``SimEngine`` is synchronous and single-threaded: the robot process calls it from its physics thread. It owns
sim time, which advances by one fixed step per :meth:`SimEngine.step` and only while a graph is active, so a
robot waiting for orders spends no sim time (and no charge) however long the wall-clock wait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from arcus.robot_sim.battery import BatteryState
from arcus.robot_sim.scene import ROBOT_FRAME, scene_of
from arcus.robot_sim.world import World
from arcus.runtime.domain.envmap import EnvMap, Waypoint
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.errors import InputError
from arcus.runtime.messages import (
    Battery,
    Cancel,
    Clock,
    EffectReply,
    IgEvent,
    Message,
    PlaceObstacle,
    Pose,
    PoseValue,
    Quaternion,
    RemoveObstacle,
    Reset,
    RunGraph,
    Scan,
    SetBattery,
    SetConfig,
    Time,
    Vector3,
)
from arcus.runtime.planning.instructions import Instruction, format_graph, parse_graph
from arcus.runtime.settings import SimSettings

__all__ = ["Output", "SimEngine"]

#: (layer/name, message): what a step wants published.
Output = tuple[str, Message]

_TURN_GAIN = 2.0
_MAX_TURN_RATE = 1.0  # rad/s
_TURN_IN_PLACE_RAD = 0.6
_PROGRESS_M = 0.05
_PROGRESS_RAD = 0.02


_AHEAD_RAD = 0.35  # rays within 20 degrees of the heading look "ahead"


def _segment_distance(x: float, y: float, a: Waypoint, b: Waypoint) -> float:
    """Return the distance from (x, y) to the segment a-b."""
    dx, dy = b.x - a.x, b.y - a.y
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((x - a.x) * dx + (y - a.y) * dy) / length2))
    return math.hypot(a.x + t * dx - x, a.y + t * dy - y)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass
class _Running:
    graph_id: str
    instructions: list[Instruction]
    index: int = 0
    started: bool = False
    phase: str = "drive"  # drive, turn (MoveAbsH), charge
    best: float = math.inf
    best_at: float = 0.0


class SimEngine:
    """Executes graphs on a world and reports what happens. Construct, :meth:`reset`, then run graphs."""

    def __init__(self, world: World, env: EnvMap, settings: SimSettings) -> None:
        self._world = world
        self._env = env
        self._s = settings
        self._dt = world.time_step_s
        self._steps = 0
        self._model: PolynomialModel | None = None
        self._power: dict[int, float] = {}  # the true model's value per configuration, for self._model
        self._speeds: dict[int, float] = {}  # the same of the top speed, for self._speed_model
        self._speed_model: PolynomialModel | None = None
        self._config = DEFAULT_CONFIG
        self._battery = BatteryState(settings.capacity_mwh, settings.capacity_mwh)
        self._graph: _Running | None = None
        self._next_clock = 0.0
        self._next_pose = 0.0
        self._next_battery = 0.0
        self._obstacles: dict[str, tuple[int, float, float]] = {}  # id -> (world handle, x, y)
        self._placed = 0
        self._next_scan = 0.0

    @property
    def sim_time(self) -> float:
        """Sim seconds since the last reset."""
        return self._steps * self._dt

    @property
    def running(self) -> bool:
        """Whether a graph is active (and so sim time advances)."""
        return self._graph is not None

    def _reply(self, ok: bool = True, cause: str = "", message: str = "") -> EffectReply:
        return EffectReply(sim_time=self.sim_time, ok=ok, cause=cause, message=message)

    def power_w(self) -> float:
        """The true power of the active configuration (0 while charging or before a model is set)."""
        if self._battery.charging or self._model is None:
            return 0.0
        power = self._power.get(self._config)
        if power is None:  # the polynomial once per configuration, not twice a physics step
            power = self._power[self._config] = max(0.0, self._model.value(self._config))
        return power

    def top_speed(self) -> float:
        """The fastest the active configuration can drive: its true speed, never above the robot's top speed."""
        if self._speed_model is None:
            return self._s.max_speed_mps
        speed = self._speeds.get(self._config)
        if speed is None:
            speed = self._speeds[self._config] = max(
                0.05, min(self._s.max_speed_mps, self._speed_model.value(self._config))
            )
        return speed

    # --- effects -------------------------------------------------------------------------------------

    def reset(self, request: Reset) -> tuple[EffectReply, list[Output]]:
        """Place the robot and restart sim time at 0."""
        try:
            model = PolynomialModel.from_json(request.power_model, "reset.power_model")
            speed = PolynomialModel.from_json(request.speed_model, "reset.speed_model") if request.speed_model else None
        except InputError as exc:
            return self._reply(False, "bad-model", str(exc)), []
        charge = self._s.capacity_mwh if request.charge_mwh is None else request.charge_mwh
        if charge > self._s.capacity_mwh:
            return self._reply(False, "bad-charge", f"{charge} mWh is above the capacity"), []
        self._model = model
        self._power, self._speeds = {}, {}
        self._speed_model = speed
        self._config = request.config
        self._battery = BatteryState(charge, self._s.capacity_mwh)
        self._graph = None
        self._steps = 0
        self._world.place(request.x, request.y, request.yaw)
        for handle, _, _ in self._obstacles.values():
            self._world.remove_obstacle(handle)
        self._obstacles.clear()
        self._next_clock = self._next_pose = self._next_battery = self._next_scan = 0.0
        return self._reply(), [self._scene(), *self._telemetry(force=True)]

    # --- perturbations (CP1's test-adapter API) --------------------------------------------------------

    def place_obstacle(self, request: PlaceObstacle) -> tuple[EffectReply, list[Output]]:
        """Place a box at (x, y): on a corridor of the map, off every waypoint, clear of the robot."""
        x, y = request.x, request.y
        cause = self._obstacle_refusal(x, y)
        if cause:
            return self._reply(False, "bad-coordinates", cause), []
        self._placed += 1
        obstacle_id = f"obstacle-{self._placed}"
        handle = self._world.add_obstacle(x, y, self._s.obstacle_size_m)
        self._obstacles[obstacle_id] = (handle, x, y)
        reply = EffectReply(sim_time=self.sim_time, ok=True, obstacle_id=obstacle_id)
        return reply, [self._scene(), self._scan()]

    def _obstacle_refusal(self, x: float, y: float) -> str:
        corridor = min(
            (_segment_distance(x, y, self._env.waypoints[a], self._env.waypoints[b]) for a, b in self._env.edges),
            default=math.inf,
        )
        if corridor > self._s.obstacle_corridor_m:
            return f"({x:g}, {y:g}) is {corridor:.1f} m from every corridor of the map: off the map"
        name, distance = self._env.nearest_waypoint(x, y)
        if distance < self._s.obstacle_waypoint_clearance_m:
            return f"({x:g}, {y:g}) is on waypoint {name} ({distance:.1f} m from it)"
        pose = self._world.pose()
        if math.hypot(pose.x - x, pose.y - y) < self._s.obstacle_size_m:
            return f"({x:g}, {y:g}) is on the robot"
        return ""

    def remove_obstacle(self, request: RemoveObstacle) -> tuple[EffectReply, list[Output]]:
        """Remove an obstacle by the id place_obstacle gave."""
        placed = self._obstacles.pop(request.obstacle_id, None)
        if placed is None:
            return self._reply(False, "bad-obstacleid", f"no obstacle {request.obstacle_id!r}"), []
        self._world.remove_obstacle(placed[0])
        return self._reply(), [self._scene(), self._scan()]

    def set_battery(self, request: SetBattery) -> tuple[EffectReply, list[Output]]:
        """Lower the charge; a charge above the current one is refused (CP1's rule)."""
        if request.charge_mwh > self._battery.charge_mwh + 1e-9:
            current = self._battery.charge_mwh
            return self._reply(False, "bad-charge", f"{request.charge_mwh:g} mWh is above the charge {current:.1f}"), []
        self._battery = replace(self._battery, charge_mwh=request.charge_mwh)
        return self._reply(), [self._battery_msg()]

    def _obstacle_ahead(self) -> float:
        """Metres to the nearest obstacle in the cone the robot is driving into, cast now (inf if none)."""
        if not self._obstacles:
            return math.inf
        handles = {h for h, _, _ in self._obstacles.values()}
        hits = self._world.scan(
            (-_AHEAD_RAD, -_AHEAD_RAD / 2, 0.0, _AHEAD_RAD / 2, _AHEAD_RAD), self._s.obstacle_stop_m
        )
        return min((r for r, h in hits if h in handles), default=math.inf)

    def _scene(self) -> Output:
        size = self._s.obstacle_size_m
        obstacles = [(oid, x, y, size) for oid, (_, x, y) in sorted(self._obstacles.items())]
        frame = self._s.frame_prefix + ROBOT_FRAME
        return ("sim/scene", scene_of(self._env, self.sim_time, obstacles, frame))

    def _scan(self) -> Output:
        """Cast the scan now (telemetry: Foxglove draws it; obstacle hits have intensity 1)."""
        n = self._s.scan_rays
        fov = self._s.scan_fov_rad
        angles = [-fov / 2 + fov * i / (n - 1) for i in range(n)] if n > 1 else [0.0]
        hits = self._world.scan(angles, self._s.scan_range_m)
        handles = {h for h, _, _ in self._obstacles.values()}
        pose = self._world.pose()
        scan = Scan(
            sim_time=self.sim_time,
            timestamp=Time.of(self.sim_time),
            pose=PoseValue(position=Vector3(x=pose.x, y=pose.y, z=0.4), orientation=Quaternion.yaw(pose.yaw)),
            start_angle=angles[0],
            end_angle=angles[-1],
            ranges=[r for r, _ in hits],
            intensities=[1.0 if h in handles else 0.0 for _, h in hits],
        )
        return ("sim/scan", scan)

    def run_graph(self, request: RunGraph) -> tuple[EffectReply, list[Output]]:
        """Start a graph, cancelling the one running."""
        if self._model is None:
            return self._reply(False, "not-ready", "the robot has not been reset"), []
        try:
            instructions = parse_graph(request.graph, f"graph {request.graph_id}")
        except InputError as exc:
            return self._reply(False, "bad-graph", str(exc)), []
        if self._battery.empty:
            return self._reply(False, "out-of-battery", "the battery is empty"), []
        outputs = self._end_graph("cancelled", "replaced") if self._graph else []
        self._graph = _Running(request.graph_id, instructions)
        return self._reply(), outputs

    def set_config(self, request: SetConfig) -> tuple[EffectReply, list[Output]]:
        """Switch configuration now."""
        self._config = request.config
        return self._reply(), [self._battery_msg()]

    def cancel(self, _request: Cancel, reason: str = "cancel requested") -> tuple[EffectReply, list[Output]]:
        """Stop the robot and drop its graph (``reason`` goes on the cancelled instruction's event)."""
        outputs = self._end_graph("cancelled", reason) if self._graph else []
        self._world.drive(0.0, 0.0)
        return self._reply(), outputs

    # --- stepping ------------------------------------------------------------------------------------

    def step(self) -> list[Output]:
        """Advance one fixed step of sim time (only while a graph runs) and return what to publish."""
        graph = self._graph
        if graph is None:
            return []
        outputs: list[Output] = []
        pose = self._world.pose()
        x, y, yaw = pose.x, pose.y, pose.yaw
        if not graph.started:
            graph.started = True
            graph.best, graph.best_at = math.inf, self.sim_time
            outputs.append(self._ig(graph, "started"))
        ins = graph.instructions[graph.index]
        v, omega, done, failure = self._control(graph, ins, x, y, yaw)
        if failure:
            self._world.drive(0.0, 0.0)
            outputs += self._end_graph("failed", failure)
            return outputs + self._telemetry(force=True)
        if done:
            self._world.drive(0.0, 0.0)
            outputs.append(self._ig(graph, "succeeded"))
            if ins.op in ("SetConfig", "Charge"):
                outputs.append(self._battery_msg())  # power or charging changed: report it at once
            graph.index += 1
            graph.started = False
            graph.phase = "drive"
            if graph.index >= len(graph.instructions):
                outputs += self._end_graph("graph-done", "")
                return outputs + self._telemetry(force=True)
            return outputs
        self._world.drive(v, omega)
        self._world.step()
        self._steps += 1
        if self._battery.charging:
            self._battery = self._battery.charge(self._s.charge_rate_mwh_per_s, self._dt, ins.args[0])
        else:
            self._battery = self._battery.drain(self.power_w(), self._dt)
        if self._battery.empty:
            self._world.drive(0.0, 0.0)
            outputs += self._end_graph("failed", "out-of-battery")
            return outputs + self._telemetry(force=True)
        return outputs + self._telemetry()

    def _control(
        self, graph: _Running, ins: Instruction, x: float, y: float, yaw: float
    ) -> tuple[float, float, bool, str]:
        """Return (v, omega, instruction done, failure reason) for this step."""
        now = self.sim_time
        if ins.op == "SetConfig":
            self._config = int(ins.args[0])
            return 0.0, 0.0, True, ""
        if ins.op == "Charge":
            until = ins.args[0]
            if not self._battery.charging:
                station = self._station_here(x, y)
                if station is None:
                    return 0.0, 0.0, False, "not-at-station"
                self._battery = replace(self._battery, charging=True)
            if self._battery.charge_mwh >= min(until, self._battery.capacity_mwh) - 1e-9:
                self._battery = replace(self._battery, charging=False)
                return 0.0, 0.0, True, ""
            return 0.0, 0.0, False, ""
        tx, ty, speed, theta = ins.args
        distance = math.hypot(tx - x, ty - y)
        if graph.phase == "drive" and distance <= self._s.position_tolerance_m:
            graph.phase = "turn"
            graph.best, graph.best_at = math.inf, now
        if graph.phase == "drive":
            error = _wrap(math.atan2(ty - y, tx - x) - yaw)
            if abs(error) < _AHEAD_RAD and self._obstacle_ahead() < min(self._s.obstacle_stop_m, distance):
                return 0.0, 0.0, False, "obstacle-ahead"
            progress, measure = _PROGRESS_M, distance
            omega = max(-_MAX_TURN_RATE, min(_MAX_TURN_RATE, _TURN_GAIN * error))
            v = 0.0
            if abs(error) < _TURN_IN_PLACE_RAD:
                v = min(speed, self.top_speed(), 0.5 + distance) * math.cos(error)
        else:
            error = _wrap(theta - yaw)
            if abs(error) <= self._s.heading_tolerance_rad:
                return 0.0, 0.0, True, ""
            progress, measure = _PROGRESS_RAD, abs(error)
            omega = max(-_MAX_TURN_RATE, min(_MAX_TURN_RATE, _TURN_GAIN * error))
            v = 0.0
        if measure < graph.best - progress:
            graph.best, graph.best_at = measure, now
        elif now - graph.best_at > self._s.no_progress_s:
            return 0.0, 0.0, False, "no-progress"
        return v, omega, False, ""

    def _station_here(self, x: float, y: float) -> str | None:
        for name in self._env.stations:
            wp = self._env.waypoints[name]
            if math.hypot(wp.x - x, wp.y - y) <= self._s.station_radius_m:
                return name
        return None

    def _end_graph(self, status: str, reason: str) -> list[Output]:
        graph = self._graph
        assert graph is not None
        self._graph = None
        self._battery = replace(self._battery, charging=False)
        outputs: list[Output] = []
        if status in ("failed", "cancelled") and graph.index < len(graph.instructions):
            outputs.append(self._ig(graph, status, reason))
        final = {"graph-done": "graph-done", "cancelled": "graph-cancelled"}.get(status, "graph-failed")
        outputs.append(self._ig(graph, final, reason, index=-1))
        return outputs

    def _ig(self, graph: _Running, status: str, reason: str = "", index: int | None = None) -> Output:
        pose = self._world.pose()
        i = graph.index if index is None else index
        text = format_graph([graph.instructions[i]]) if 0 <= i < len(graph.instructions) else ""
        return (
            "sim/ig",
            IgEvent(
                sim_time=self.sim_time,
                graph_id=graph.graph_id,
                index=i,
                instruction=_first_op(text),
                status=status,  # type: ignore[arg-type]
                reason=reason,
                x=pose.x,
                y=pose.y,
                charge_mwh=self._battery.charge_mwh,
            ),
        )

    def _battery_msg(self, reason: str = "event") -> Output:
        return (
            "sim/battery",
            Battery(
                sim_time=self.sim_time,
                charge_mwh=self._battery.charge_mwh,
                capacity_mwh=self._battery.capacity_mwh,
                charging=self._battery.charging,
                power_w=self.power_w(),
                config=self._config,
                reason=reason,  # type: ignore[arg-type]
            ),
        )

    def _telemetry(self, *, force: bool = False) -> list[Output]:
        now = self.sim_time
        eps = self._dt / 2
        outputs: list[Output] = []
        if force or now + eps >= self._next_clock:
            outputs.append(("sim/clock", Clock(sim_time=now, running=self.running)))
            self._next_clock = now + 1.0 / self._s.clock_hz
        if force or now + eps >= self._next_pose:
            pose = self._world.pose()
            outputs.append(("sim/pose", Pose.at(now, pose.x, pose.y, pose.yaw, pose.speed)))
            self._next_pose = now + 1.0 / self._s.pose_hz
        if force or now + eps >= self._next_battery:
            outputs.append(self._battery_msg("event" if force else "period"))
            self._next_battery = now + self._s.battery_period_s
        if force or now + eps >= self._next_scan:
            outputs.append(self._scan())
            self._next_scan = now + 1.0 / self._s.scan_hz
        return outputs


def _first_op(text: str) -> str:
    """Return the ``Op(args)`` of a one-instruction graph text."""
    start = text.find("do ")
    end = text.find(" then", start)
    return text[start + 3 : end] if start >= 0 and end > start else text
