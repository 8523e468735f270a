"""The planner's views of the Knowledge and the aggregator that combines them into one planning problem.

This is the paper's projection step: each view holds one model's part of what the planner needs, and
:func:`aggregate` checks them against each other and returns a :class:`PlanningProblem`, the one value every
planner (native, Storm, reactive) and the PRISM emitter read.

Units throughout: metres, seconds, radians, watts for power in files, mWh for charge (1 W = 1000/3600 mWh/s).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.jsonfile import load_json
from arcus.runtime.domain.options import config_from_names
from arcus.runtime.errors import InputError

__all__ = [
    "MWH_PER_JOULE",
    "ConfigurationView",
    "EnvironmentView",
    "FrontConfig",
    "MissionView",
    "OperationsView",
    "PlanningProblem",
    "PowerView",
    "aggregate",
    "build_problem",
    "load_front",
    "parse_front",
    "turn_time",
]

#: mWh per joule: 1 W for 1 s is 1000/3600 mWh.
MWH_PER_JOULE = 1000.0 / 3600.0


def turn_time(heading: float, to: float, omega: float) -> float:
    """Return the seconds needed to turn from one heading to another at ``omega`` rad/s, the short way round.

    The turn of every move: the planners' (:meth:`PlanningProblem.turn_time`) and the replanner's lead-in.
    """
    angle = abs((to - heading + math.pi) % (2 * math.pi) - math.pi)
    return angle / omega


@dataclass(frozen=True, slots=True)
class FrontConfig:
    """One configuration of the Pareto front.

    Attributes:
        id: the entry's ``config_id`` in the front file (what ``--config`` names).
        power_w: its (learned) power draw, W.
        speed: its speed, m/s.
        bitmask: the configuration's Arcus id (bitmask over the 20 options); the front id if the file has
            none.
    """

    id: int
    power_w: float
    speed: float
    bitmask: int

    @property
    def drain(self) -> float:
        """Battery drain in mWh per second."""
        return self.power_w * MWH_PER_JOULE


def _finite(value: object, source: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(source, where, f"expected a finite number, got {value!r}")
    return float(value)


def parse_front(data: object, source: str = "front") -> tuple[FrontConfig, ...]:
    """Read a front file's structure (``{"configurations": [...]}``, the learner's and CP1's form).

    ``power_load_w`` (W) is used when present, else ``power_load`` (mWh/s). The bitmask comes from ``config``,
    else from ``options`` (names of CP1's options set to 1), else it is the entry's ``config_id``.

    Raises:
        InputError: on an empty front, a missing or non-positive speed, a negative power, a repeated id.
    """
    if not isinstance(data, dict) or not isinstance(data.get("configurations"), list):
        raise InputError(source, "configurations", 'expected {"configurations": [...]}')
    entries = data["configurations"]
    if not entries:
        raise InputError(source, "configurations", "the front is empty")
    out: list[FrontConfig] = []
    seen: set[int] = set()
    for k, entry in enumerate(entries):
        where = f"configurations[{k}]"
        if not isinstance(entry, dict):
            raise InputError(source, where, "expected an object")
        cid = entry.get("config_id")
        if isinstance(cid, bool) or not isinstance(cid, int) or cid < 0:
            raise InputError(source, f"{where}.config_id", f"expected a non-negative integer, got {cid!r}")
        if cid in seen:
            raise InputError(source, f"{where}.config_id", f"config_id {cid} appears twice")
        seen.add(cid)
        if "power_load_w" in entry:
            power = _finite(entry["power_load_w"], source, f"{where}.power_load_w")
        elif "power_load" in entry:
            power = _finite(entry["power_load"], source, f"{where}.power_load") / MWH_PER_JOULE
        else:
            raise InputError(source, where, "needs power_load_w (W) or power_load (mWh/s)")
        if power < 0:
            raise InputError(source, f"{where}.power_load_w", f"power must be >= 0, got {power}")
        speed = _finite(entry.get("speed"), source, f"{where}.speed")
        if speed <= 0:
            raise InputError(source, f"{where}.speed", f"speed must be > 0, got {speed}")
        bitmask = cid
        if "config" in entry:
            raw = entry["config"]
            if isinstance(raw, bool) or not isinstance(raw, int) or raw < 0:
                raise InputError(source, f"{where}.config", f"expected a configuration bitmask, got {raw!r}")
            bitmask = raw
        elif "options" in entry:
            options = entry["options"]
            if not isinstance(options, dict):
                raise InputError(source, f"{where}.options", "expected {name: 0|1}")
            try:
                bitmask = config_from_names([name for name, on in options.items() if on])
            except KeyError as exc:
                raise InputError(source, f"{where}.options", f"unknown option {exc.args[0]!r}") from None
        out.append(FrontConfig(cid, power, speed, bitmask))
    return tuple(out)


def load_front(path: str | Path) -> tuple[FrontConfig, ...]:
    """Load a front file.

    Raises:
        InputError: when the file is missing, not JSON, or not a front.
    """
    return load_json(path, parse_front)


@dataclass(frozen=True)
class EnvironmentView:
    """The map as the planner sees it: waypoints, edges not blocked, charging stations."""

    map: EnvMap
    blocked: tuple[tuple[str, str], ...] = ()

    def usable(self) -> EnvMap:
        """Return the map without its blocked edges."""
        return self.map.without_edges(self.blocked) if self.blocked else self.map


@dataclass(frozen=True)
class ConfigurationView:
    """The configurations the planner may use: the Pareto front (id, power, speed)."""

    configs: tuple[FrontConfig, ...]


@dataclass(frozen=True)
class OperationsView:
    """What each operation costs in time.

    Attributes:
        omega: turning rate, rad/s (the paper's 2.618 s per 45 degrees).
        reconf_time: seconds one reconfiguration takes; the battery drains at the new configuration's power.
        charge_rate: mWh per second gained while charging at a station (CP1's 69.9555).
    """

    omega: float = 0.3
    reconf_time: float = 5.0
    charge_rate: float = 69.9555


@dataclass(frozen=True)
class PowerView:
    """The battery the plan must respect.

    Attributes:
        capacity: mWh (32,560, the simulated CP1 battery).
        floor: mWh the charge may never fall below (3,255, CP1's 10 %).
        quantum: mWh of the battery discretisation; 0 plans on the exact (continuous) charge. With a quantum
            every energy is rounded up to a multiple of it, the start charge and capacity down, the floor up:
            this is the problem the PRISM model states.
    """

    capacity: float = 32560.0
    floor: float = 3255.0
    quantum: float = 0.0


@dataclass(frozen=True)
class MissionView:
    """Where the mission stands: the robot's pose, charge and configuration, and the targets left to visit."""

    start: str
    targets: tuple[str, ...]
    charge: float
    heading: float = 0.0
    config: int = 0
    reconfs: int = 1


@dataclass(frozen=True)
class PlanningProblem:
    """Everything a planner needs, checked. Built by :func:`aggregate`.

    ``config`` is an index into ``configs``; ``charge``, ``capacity`` and ``floor`` are already on the battery
    discretisation when ``quantum`` is set.
    """

    map: EnvMap
    configs: tuple[FrontConfig, ...]
    start: str
    heading: float
    charge: float
    config: int
    targets: tuple[str, ...]
    reconfs: int
    omega: float
    reconf_time: float
    charge_rate: float
    capacity: float
    floor: float
    quantum: float = 0.0
    notes: tuple[str, ...] = field(default=())

    def energy(self, mwh: float) -> float:
        """Return an energy as the battery model counts it: rounded up to the quantum when there is one."""
        if self.quantum <= 0:
            return mwh
        return math.ceil(mwh / self.quantum - 1e-9) * self.quantum

    def turn_time(self, heading: float, to: float) -> float:
        """Return the seconds needed to turn from one heading to another, the short way round."""
        return turn_time(heading, to, self.omega)

    @property
    def is_station(self) -> frozenset[str]:
        """The charging stations, as a set."""
        return frozenset(self.map.stations)


def _check_waypoint(env: EnvMap, name: str, field_name: str) -> None:
    if name not in env.waypoints:
        known = ", ".join(sorted(env.waypoints)[:12])
        raise InputError("mission", field_name, f"unknown waypoint {name!r} (the map has {known}...)")


def aggregate(
    environment: EnvironmentView,
    configurations: ConfigurationView,
    operations: OperationsView,
    power: PowerView,
    mission: MissionView,
) -> PlanningProblem:
    """Combine the views into one planning problem.

    Raises:
        InputError: on an unknown waypoint, an empty front, an unknown start configuration, a negative
            charge or one above capacity, or a non-positive rate. Targets that cannot be reached are not an
            error: the planners return ``infeasible`` with the reason.
    """
    env = environment.usable()
    if not configurations.configs:
        raise InputError("configs", "configurations", "the front is empty")
    _check_waypoint(env, mission.start, "start")
    if not mission.targets:
        raise InputError("mission", "targets", "no targets to visit")
    for k, target in enumerate(mission.targets):
        _check_waypoint(env, target, f"targets[{k}]")
    for a, b in environment.blocked:
        _check_waypoint(environment.map, a, "blocked")
        _check_waypoint(environment.map, b, "blocked")
    ids = [c.id for c in configurations.configs]
    if mission.config not in ids:
        raise InputError("mission", "config", f"configuration {mission.config} is not in the front")
    for name, value in (
        ("charge", mission.charge),
        ("heading", mission.heading),
        ("omega", operations.omega),
        ("reconf_time", operations.reconf_time),
        ("charge_rate", operations.charge_rate),
        ("capacity", power.capacity),
        ("floor", power.floor),
        ("quantum", power.quantum),
    ):
        if not math.isfinite(value):
            raise InputError("mission", name, f"expected a finite number, got {value}")
    if mission.charge < 0:
        raise InputError("mission", "charge", f"charge must be >= 0 mWh, got {mission.charge}")
    if power.capacity <= 0:
        raise InputError("battery", "capacity", f"capacity must be > 0 mWh, got {power.capacity}")
    if mission.charge > power.capacity:
        raise InputError("mission", "charge", f"charge {mission.charge} mWh is above the capacity {power.capacity} mWh")
    if not 0 <= power.floor <= power.capacity:
        raise InputError("battery", "floor", f"floor must be within 0..{power.capacity} mWh, got {power.floor}")
    if power.quantum < 0:
        raise InputError("battery", "quantum", f"quantum must be >= 0 mWh, got {power.quantum}")
    if operations.omega <= 0 or operations.charge_rate <= 0:
        raise InputError("operations", "omega/charge_rate", "turning and charging rates must be > 0")
    if operations.reconf_time < 0:
        raise InputError("operations", "reconf_time", f"must be >= 0 s, got {operations.reconf_time}")
    if mission.reconfs < 0:
        raise InputError("mission", "reconfs", f"must be >= 0, got {mission.reconfs}")
    charge, capacity, floor = mission.charge, power.capacity, power.floor
    if power.quantum > 0:
        u = power.quantum
        charge = math.floor(charge / u + 1e-9) * u
        capacity = math.floor(capacity / u + 1e-9) * u
        floor = math.ceil(floor / u - 1e-9) * u
    return PlanningProblem(
        map=env,
        configs=configurations.configs,
        start=mission.start,
        heading=mission.heading,
        charge=charge,
        config=ids.index(mission.config),
        targets=tuple(mission.targets),
        reconfs=mission.reconfs,
        omega=operations.omega,
        reconf_time=operations.reconf_time,
        charge_rate=operations.charge_rate,
        capacity=capacity,
        floor=floor,
        quantum=power.quantum,
    )


def _default_config(front: Sequence[FrontConfig]) -> int:
    """Front id 0 when the front has it (the learner puts the default configuration there), else the first."""
    ids = [c.id for c in front]
    return 0 if 0 in ids or not ids else ids[0]


def build_problem(
    env: EnvMap,
    configs: Sequence[FrontConfig],
    start: str,
    targets: Iterable[str],
    charge: float,
    *,
    heading: float = 0.0,
    config: int | None = None,
    reconfs: int = 1,
    blocked: Sequence[tuple[str, str]] = (),
    operations: OperationsView | None = None,
    power: PowerView | None = None,
) -> PlanningProblem:
    """Build the views from plain values and aggregate them (the CLI's and the tests' entry point)."""
    front = tuple(configs)
    return aggregate(
        EnvironmentView(env, tuple(blocked)),
        ConfigurationView(front),
        operations or OperationsView(),
        power or PowerView(),
        MissionView(
            start,
            tuple(targets),
            charge,
            heading,
            _default_config(front) if config is None else config,
            reconfs,
        ),
    )
