"""The environment map: waypoints, undirected edges with Euclidean lengths, charging stations, walls.

Reads CP1's ``cp1_map.json`` as it is (``map[].node-id``, ``coords``, ``connected-to``, ``stations``, ``walls``).
Arcus map files may add ``edge-costs`` (``{"l1|l2": metres}``) to override a Euclidean length.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from arcus.runtime.domain.jsonfile import load_json
from arcus.runtime.errors import InputError

__all__ = ["EnvMap", "Wall", "Waypoint", "edge_key", "load_map", "parse_map"]


@dataclass(frozen=True, slots=True)
class Waypoint:
    """A named point of the map, coordinates in metres."""

    id: str
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class Wall:
    """A wall segment from (x1, y1) to (x2, y2), metres."""

    x1: float
    y1: float
    x2: float
    y2: float


def edge_key(a: str, b: str) -> tuple[str, str]:
    """Return the canonical (sorted) key of the undirected edge a-b."""
    return (a, b) if a <= b else (b, a)


@dataclass(frozen=True)
class EnvMap:
    """An undirected waypoint graph. Immutable: blocking an edge makes a new map."""

    waypoints: dict[str, Waypoint]
    edges: dict[tuple[str, str], float]
    stations: tuple[str, ...]
    walls: tuple[Wall, ...] = ()

    def neighbours(self, node: str) -> list[str]:
        """Return the nodes one edge away, sorted, so every search over them is deterministic."""
        return sorted({b if a == node else a for (a, b) in self.edges if node in (a, b)})

    def length(self, a: str, b: str) -> float:
        """Return the length of edge a-b in metres.

        Raises:
            KeyError: when there is no such edge.
        """
        return self.edges[edge_key(a, b)]

    def heading(self, a: str, b: str) -> float:
        """Return the heading (radians, counter-clockwise from +x) of travel from a to b."""
        pa, pb = self.waypoints[a], self.waypoints[b]
        return math.atan2(pb.y - pa.y, pb.x - pa.x)

    def without_edges(self, blocked: Iterable[tuple[str, str]]) -> EnvMap:
        """Return the same map with the given edges removed."""
        drop = {edge_key(a, b) for a, b in blocked}
        return EnvMap(self.waypoints, {k: v for k, v in self.edges.items() if k not in drop}, self.stations, self.walls)

    def shortest_path(self, start: str, goal: str) -> list[str] | None:
        """Return the shortest path start..goal as waypoint ids (ties broken by ids), or None if unreachable."""
        best: dict[str, float] = {start: 0.0}
        previous: dict[str, str] = {}
        queue: list[tuple[float, str]] = [(0.0, start)]
        done: set[str] = set()
        while queue:
            dist, node = heapq.heappop(queue)
            if node in done:
                continue
            if node == goal:
                path = [goal]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                return path[::-1]
            done.add(node)
            for nxt in self.neighbours(node):
                cand = dist + self.length(node, nxt)
                if cand < best.get(nxt, math.inf) - 1e-12:
                    best[nxt] = cand
                    previous[nxt] = node
                    heapq.heappush(queue, (cand, nxt))
        return None

    def path_through(self, start: str, targets: Sequence[str]) -> list[list[str]] | None:
        """Return one shortest path per leg (start to the first target, then target to target), or None."""
        legs = []
        here = start
        for target in targets:
            leg = self.shortest_path(here, target)
            if leg is None:
                return None
            legs.append(leg)
            here = target
        return legs

    def path_length(self, path: Sequence[str]) -> float:
        """Return the length of a path in metres."""
        return sum(self.length(a, b) for a, b in itertools.pairwise(path))

    def to_json(self) -> dict[str, object]:
        """Return the map in CP1's JSON form (edge lengths that are not Euclidean go in ``edge-costs``)."""
        nodes = []
        for wp in self.waypoints.values():
            nodes.append({"node-id": wp.id, "coords": {"x": wp.x, "y": wp.y}, "connected-to": self.neighbours(wp.id)})
        costs = {}
        for (a, b), metres in self.edges.items():
            pa, pb = self.waypoints[a], self.waypoints[b]
            if abs(math.hypot(pb.x - pa.x, pb.y - pa.y) - metres) > 1e-9:
                costs[f"{a}|{b}"] = metres
        walls = [{"p1": {"x": w.x1, "y": w.y1}, "p2": {"x": w.x2, "y": w.y2}} for w in self.walls]
        out: dict[str, object] = {"map": nodes, "stations": list(self.stations), "walls": walls}
        if costs:
            out["edge-costs"] = costs
        return out

    def nearest_waypoint(self, x: float, y: float) -> tuple[str, float]:
        """Return the waypoint closest to (x, y) and its distance."""
        best = min(self.waypoints.values(), key=lambda w: (math.hypot(w.x - x, w.y - y), w.id))
        return best.id, math.hypot(best.x - x, best.y - y)


def _number(value: object, source: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(source, field, f"expected a finite number, got {value!r}")
    return float(value)


def parse_map(data: object, source: str = "map") -> EnvMap:
    """Build an :class:`EnvMap` from CP1's JSON structure.

    Raises:
        InputError: naming the field that is missing or inconsistent.
    """
    if not isinstance(data, dict) or not isinstance(data.get("map"), list) or not data["map"]:
        raise InputError(source, "map", "expected a non-empty list of waypoints")
    waypoints: dict[str, Waypoint] = {}
    links: list[tuple[str, str, str]] = []
    for k, node in enumerate(data["map"]):
        field = f"map[{k}]"
        if not isinstance(node, dict):
            raise InputError(source, field, "expected an object with node-id, coords and connected-to")
        node_id = node.get("node-id")
        if not isinstance(node_id, str) or not node_id:
            raise InputError(source, f"{field}.node-id", "expected a waypoint name")
        if node_id in waypoints:
            raise InputError(source, f"{field}.node-id", f"waypoint {node_id!r} is defined twice")
        coords = node.get("coords")
        if not isinstance(coords, dict):
            raise InputError(source, f"{field}.coords", "expected {x, y}")
        waypoints[node_id] = Waypoint(
            node_id,
            _number(coords.get("x"), source, f"{field}.coords.x"),
            _number(coords.get("y"), source, f"{field}.coords.y"),
        )
        connected = node.get("connected-to", [])
        if not isinstance(connected, list) or not all(isinstance(c, str) for c in connected):
            raise InputError(source, f"{field}.connected-to", "expected a list of waypoint names")
        links.extend((node_id, other, f"{field}.connected-to") for other in connected)
    costs = data.get("edge-costs", {})
    if not isinstance(costs, dict):
        raise InputError(source, "edge-costs", 'expected {"a|b": metres}')
    edges: dict[tuple[str, str], float] = {}
    for a, b, field in links:
        if b not in waypoints:
            raise InputError(source, field, f"unknown waypoint {b!r}")
        if a == b:
            raise InputError(source, field, f"waypoint {a!r} is connected to itself")
        key = edge_key(a, b)
        wa, wb = waypoints[a], waypoints[b]
        edges[key] = math.hypot(wb.x - wa.x, wb.y - wa.y)
    for name, metres in costs.items():
        parts = str(name).split("|")
        if len(parts) != 2 or edge_key(parts[0], parts[1]) not in edges:
            raise InputError(source, f"edge-costs.{name}", "not an edge of the map")
        edges[edge_key(parts[0], parts[1])] = _number(metres, source, f"edge-costs.{name}")
    stations = data.get("stations", [])
    if not isinstance(stations, list):
        raise InputError(source, "stations", "expected a list of waypoint names")
    for k, station in enumerate(stations):
        if station not in waypoints:
            raise InputError(source, f"stations[{k}]", f"unknown waypoint {station!r}")
    walls = []
    for k, wall in enumerate(data.get("walls", []) or []):
        try:
            walls.append(
                Wall(
                    float(wall["p1"]["x"]),
                    float(wall["p1"]["y"]),
                    float(wall["p2"]["x"]),
                    float(wall["p2"]["y"]),
                )
            )
        except (KeyError, TypeError, ValueError):
            raise InputError(source, f"walls[{k}]", "expected {p1: {x, y}, p2: {x, y}}") from None
    return EnvMap(waypoints, dict(sorted(edges.items())), tuple(stations), tuple(walls))


def load_map(path: str | Path) -> EnvMap:
    """Load a map file.

    Raises:
        InputError: when the file is missing, is not JSON or is not a map.
    """
    return load_json(path, parse_map)
