"""Property: whatever a harness sends the served API (any path, method, body, number), it gets a 200 or a 4xx whose
JSON body carries ``cause`` and ``message``, never a 5xx and never a hang; and exactly the requests the contract and
the test allow get a 200.

The API is served over real HTTP on 127.0.0.1 by uvicorn, in a thread of its own, for two adapters: one running a
level-c mission (its gate on a memory bus, a fake robot answering perturbations, lockstep markers pumped every 10
ms) and one still waiting for the harness's configuration.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import pytest
import uvicorn
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arcus.runtime.bus.memory_bus import MemoryBus
from arcus.runtime.cp1ta.adapter import TestAdapter
from arcus.runtime.cp1ta.serve import bind
from arcus.runtime.cp1ta.server import build_app
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.messages import EffectReply, Keys, PlaceObstacle, RemoveObstacle, Tick, decode
from arcus.runtime.ports import Sample

CAPACITY = 32560.0
PATHS = ["/start", "/observe", "/perturb/place-obstacle", "/perturb/remove-obstacle", "/perturb/battery"]


@dataclass
class Served:
    """The two adapters' base URLs."""

    running: str
    waiting: str


async def _robot(bus: MemoryBus) -> list[Any]:
    """Queryables of a fake robot: an obstacle anywhere within 1 km, any battery level, removal of what it placed."""
    placed: set[str] = set()

    async def place(sample: Sample) -> EffectReply:
        request = decode(PlaceObstacle, sample.payload)
        if abs(request.x) > 1000 or abs(request.y) > 1000:
            return EffectReply(sim_time=0.0, ok=False, cause="bad-coordinates", message="off the map")
        placed.add(f"obstacle-{len(placed) + 1}")
        return EffectReply(sim_time=0.0, ok=True, obstacle_id=f"obstacle-{len(placed)}")

    async def remove(sample: Sample) -> EffectReply:
        request = decode(RemoveObstacle, sample.payload)
        ok = request.obstacle_id in placed
        placed.discard(request.obstacle_id)
        return EffectReply(sim_time=0.0, ok=ok, cause="" if ok else "bad-obstacleid")

    async def battery(sample: Sample) -> EffectReply:
        return EffectReply(sim_time=0.0, ok=True)

    keys = bus.keys
    return [
        bus.serve(keys.key("perturb", "place_obstacle"), place),
        bus.serve(keys.key("perturb", "remove_obstacle"), remove),
        bus.serve(keys.key("perturb", "set_battery"), battery),
    ]


async def _serve(ready: threading.Event, urls: list[str], stop: asyncio.Event, loop_box: list[Any]) -> None:
    loop_box.append(asyncio.get_running_loop())
    env = cp1.default_map()
    bus = MemoryBus(Keys("props"))
    running = TestAdapter(env, CAPACITY, lambda status: None)
    running.configure(MissionSpec("l1", ("l2", "l4"), "c"))
    gate = running.harness_factory(bus, True)
    waiting = TestAdapter(env, CAPACITY, lambda status: None)
    servers = []
    async with bus, contextlib.AsyncExitStack() as stack:
        for queryable in await _robot(bus):
            await stack.enter_async_context(queryable)
        gate_ready = asyncio.Event()
        tasks = [asyncio.create_task(gate.run(gate_ready))]
        await gate_ready.wait()
        tasks.append(asyncio.create_task(running.before_start()))
        await asyncio.sleep(0)
        running.start()

        async def pump() -> None:
            tick = 0
            while True:
                tick += 1
                marker = Tick(sim_time=tick * 0.2, tick=tick, round=0, version=0)
                await bus.publish(bus.keys.key("lockstep", "consumed"), marker, "daemon")
                await asyncio.sleep(0.01)

        tasks.append(asyncio.create_task(pump()))
        for adapter in (running, waiting):
            sock = bind("127.0.0.1", 0)
            urls.append(f"http://127.0.0.1:{sock.getsockname()[1]}")
            server = uvicorn.Server(uvicorn.Config(build_app(adapter), log_level="warning", lifespan="off"))
            servers.append(server)
            tasks.append(asyncio.create_task(server.serve(sockets=[sock])))
        while not all(s.started for s in servers):  # noqa: ASYNC110 - uvicorn offers a flag, not an event
            await asyncio.sleep(0.01)
        ready.set()
        await stop.wait()
        for server in servers:
            server.should_exit = True
        await asyncio.sleep(0.2)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


@pytest.fixture(scope="module")
def served() -> Iterator[Served]:
    """Both adapters served on free loopback ports, from a thread with its own event loop."""
    ready, urls, loop_box = threading.Event(), [], []  # type: ignore[var-annotated]
    stop_box: list[asyncio.Event] = []

    def main() -> None:
        async def run() -> None:
            stop_box.append(asyncio.Event())
            await _serve(ready, urls, stop_box[0], loop_box)

        asyncio.run(run())

    thread = threading.Thread(target=main, daemon=True)
    thread.start()
    assert ready.wait(30), "the API did not come up"
    yield Served(running=urls[0], waiting=urls[1])
    loop_box[0].call_soon_threadsafe(stop_box[0].set)
    thread.join(10)


@pytest.fixture(scope="module")
def client() -> Iterator[httpx.Client]:
    """One connection pool for every example."""
    with httpx.Client(timeout=5.0) as c:
        yield c


# --- what harnesses send ------------------------------------------------------------------------------------------

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([0, -0.0, -1e-9, CAPACITY, CAPACITY + 1e-6, CAPACITY * 1.02, 1e308, 10**400, -(10**400)]),
)
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=12))
json_values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=6,
)
near_bodies = st.one_of(
    st.fixed_dictionaries({"x": scalars, "y": scalars}),
    st.fixed_dictionaries({"x": numbers, "y": numbers}),
    st.fixed_dictionaries({"charge": scalars}),
    st.fixed_dictionaries({"charge": numbers}),
    st.fixed_dictionaries({"obstacleid": scalars}),
    st.fixed_dictionaries({"x": numbers, "y": numbers, "z": scalars}),
    st.fixed_dictionaries({"charge": numbers}, optional={"extra": scalars}),
)
bodies = st.one_of(near_bodies, json_values, st.binary(max_size=40))


def _number(value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def allowed(path: str, method: str, body: Any, phase: str) -> bool:
    """Whether the contract and the running test take this request (the oracle)."""
    if phase == "waiting" or method != ("GET" if path == "/observe" else "POST"):
        return False
    if path == "/observe":
        return True
    if path == "/start":
        return False  # already started
    if not isinstance(body, dict):
        return False
    if path == "/perturb/place-obstacle":
        return set(body) == {"x", "y"} and all(_number(body[k]) and abs(body[k]) <= 1000 for k in ("x", "y"))
    if path == "/perturb/battery":
        return set(body) == {"charge"} and _number(body["charge"]) and 0 <= body["charge"] <= CAPACITY
    return False  # remove-obstacle: no obstacle id a harness could guess stands


def _encode(body: Any) -> bytes:
    return body if isinstance(body, bytes) else json.dumps(body).encode()


class TestAnyRequest:
    @settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(
        phase=st.sampled_from(["running", "waiting"]),
        path=st.one_of(st.sampled_from(PATHS), st.sampled_from(["/", "/ready", "/perturb", "/perturb/obstacle"])),
        method=st.sampled_from(["POST", "POST", "POST", "GET", "PUT", "DELETE"]),
        body=bodies,
        content_type=st.sampled_from(["application/json", "application/json", "text/plain", ""]),
    )
    def test_a_200_or_a_4xx_with_a_cause(  # noqa: PLR0917 - hypothesis passes what it draws by name
        self, served: Served, client: httpx.Client, phase: str, path: str, method: str, body: Any, content_type: str
    ) -> None:
        """Every request is answered within 5 s, 200 exactly when allowed, otherwise 4xx with cause and message."""
        base = served.running if phase == "running" else served.waiting
        headers = {"Content-Type": content_type} if content_type else {}
        response = client.request(method, base + path, content=_encode(body), headers=headers)
        assert response.status_code < 500, response.text
        data = response.json()
        expected = allowed(path, method, body, phase) and (path == "/observe" or content_type == "application/json")
        if response.status_code == 200:
            assert expected, f"{method} {path} {body!r} was taken: {data}"
            if path.startswith("/perturb/"):
                assert isinstance(data["sim-time"], int)
        else:
            assert 400 <= response.status_code < 500
            assert isinstance(data["cause"], str), data
            assert isinstance(data["message"], str), data
            assert data["cause"], data
            assert data["message"], data
            assert not expected, f"{method} {path} {body!r} was refused: {data}"

    def test_a_fractional_charge_is_taken(self, served: Served) -> None:
        """A battery charge of 1234.5 mWh is set (harnesses compute charges as floats)."""
        response = httpx.post(served.running + "/perturb/battery", json={"charge": 1234.5}, timeout=5.0)
        assert response.status_code == 200, response.text
        assert set(response.json()) == {"sim-time"}

    def test_an_obstacle_placed_can_be_removed_once(self, served: Served) -> None:
        """place-obstacle gives an id; remove-obstacle takes it once, then says bad-obstacleid."""
        placed = httpx.post(served.running + "/perturb/place-obstacle", json={"x": 1.5, "y": 2}, timeout=5.0).json()
        assert "obstacleid" in placed, placed
        url = served.running + "/perturb/remove-obstacle"
        first = httpx.post(url, json={"obstacleid": placed["obstacleid"]}, timeout=5.0)
        second = httpx.post(url, json={"obstacleid": placed["obstacleid"]}, timeout=5.0)
        assert first.status_code == 200
        assert isinstance(first.json()["sim-time"], int)
        assert second.status_code == 400
        assert second.json()["cause"] == "bad-obstacleid"

    def test_off_the_map_is_bad_coordiantes(self, served: Served) -> None:
        """Coordinates the robot refuses are the contract's bad-coordiantes (its spelling)."""
        response = httpx.post(served.running + "/perturb/place-obstacle", json={"x": 5000, "y": 0}, timeout=5.0)
        assert response.status_code == 400
        assert response.json()["cause"] == "bad-coordiantes"
