"""``arcus serve-cp1`` driven by a harness written here (cp1-th.yaml on a free port), as RoboTest drives a TA: whole
missions with the real robot process, runtime and recorder; then the recording read back and regressed."""

from __future__ import annotations

import math
import re
import signal
import socket
import time
from collections.abc import Callable
from typing import Any

import httpx
import pytest

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.regress import messages_of, regress
from arcus.runtime.domain import cp1
from arcus.runtime.messages import Perturbed
from arcus.runtime.settings import ArcusSettings

pytestmark = pytest.mark.integration

Start = Callable[[dict[str, Any]], Any]  # conftest's ScriptedHarness
Serve = Callable[..., Any]  # conftest's Adapter
ENV = cp1.default_map()


def _status(code: str) -> Callable[[dict[str, Any]], bool]:
    return lambda r: r["path"] == "/status" and r["status"] == code


def _recording(adapter: Any) -> str:
    found = re.search(r"recording\s+(\S+\.mcap)", adapter.output())
    assert found, adapter.output()
    return found.group(1)


def _near(task: dict[str, Any], name: str) -> bool:
    wp = ENV.waypoints[name]
    return math.hypot(task["x"] - wp.x, task["y"] - wp.y) <= 2.0


class TestLevelC:
    def test_an_obstacle_and_a_battery_drop_through_the_api(self, scripted_harness: Start, serve_cp1: Serve) -> None:
        """Level c, l1 -> l2 -> l4: an obstacle on l3-l4 after l2 (re-routed around it; one on waypoint l3 refused),
        the battery dropped, a charge a little above the charge clamped; every task reported and finished, the run
        recorded and regressed."""
        targets = ["l2", "l4"]
        harness = scripted_harness({"level": "c", "start-loc": "l1", "target-locs": targets, "discharge-budget": 50})
        late: list[httpx.Response] = []
        adapter = serve_cp1(harness.url, "--rtf", "20")  # paced: the robot is far from the obstacle when it lands
        harness.on_done = lambda: late.append(adapter.client.post("/perturb/battery", json={"charge": 100.0}))
        api = adapter.client

        live = harness.wait_for(_status("live"), "live")
        codes = [r.get("status") for r in harness.received if r["path"] == "/status"]
        assert codes[:3] == ["learning-started", "learning-done", "live"]
        assert live["plan"][0] == "l1"
        assert live["plan"][-1] == "l2"
        early = api.post("/perturb/battery", json={"charge": 100.0})
        assert early.status_code == 400
        assert early.json()["cause"] == "other-error"
        assert api.get("/observe").json()["sim-time"] == 0
        assert api.post("/start").status_code == 200
        again = api.post("/start")
        assert again.status_code == 400
        assert "already" in again.json()["message"]

        at_l2 = harness.wait_for(_status("at-waypoint"), "at-waypoint l2")
        assert at_l2["plan"] == ["l2", "l3", "l4"]
        l3, l4 = ENV.waypoints["l3"], ENV.waypoints["l4"]
        spot = {"x": l3.x + 0.75 * (l4.x - l3.x), "y": l3.y + 0.75 * (l4.y - l3.y)}  # 38 m ahead of l2
        placed = api.post("/perturb/place-obstacle", json=spot)
        assert placed.status_code == 200, placed.text
        obstacle = placed.json()
        assert isinstance(obstacle["sim-time"], int)
        assert obstacle["sim-time"] >= at_l2["sim-time"]
        on_waypoint = api.post("/perturb/place-obstacle", json={"x": l3.x, "y": l3.y})
        assert on_waypoint.status_code == 400
        assert on_waypoint.json()["cause"] == "bad-coordiantes", on_waypoint.text
        unknown = api.post("/perturb/remove-obstacle", json={"obstacleid": "obstacle-99"})
        assert unknown.status_code == 400
        assert unknown.json()["cause"] == "bad-obstacleid"

        adapted = harness.wait_for(_status("adapt-done"), "adapt-done")
        edges = set(zip(adapted["plan"], adapted["plan"][1:], strict=False))
        assert adapted["plan"][-1] == "l4", adapted
        assert ("l3", "l4") not in edges, adapted
        seen = api.get("/observe").json()
        clamped = api.post("/perturb/battery", json={"charge": seen["battery"] + 50.5})  # drawn since: above it
        assert clamped.status_code == 200, clamped.text
        assert "clamped" in clamped.json()["message"], clamped.text
        drop = api.post("/perturb/battery", json={"charge": 20000.25})
        assert drop.status_code == 200, drop.text
        assert set(drop.json()) == {"sim-time"}, drop.text

        done = harness.wait_for(lambda r: r["path"] == "/done", "/done")
        assert adapter.wait() == 0, adapter.output()
        assert done["outcome"] == "at-goal", done
        names = [t["name"] for t in done["tasks-finished"]]
        assert names == targets
        assert all(_near(t, t["name"]) for t in done["tasks-finished"])
        times = [t["sim-time"] for t in done["tasks-finished"]]
        assert times == sorted(times)
        assert all(isinstance(t, int) for t in times)
        assert len(harness.statuses("at-waypoint")) == len(targets)
        order = [s["status"] for s in harness.statuses()]
        assert order.index("adapt-started") < order.index("adapt-done")
        assert late
        assert late[0].status_code == 400
        assert "over" in late[0].json()["message"]

        recording = read_recording(_recording(adapter))
        applied = [m for k, m in messages_of(recording) if k == "perturb/applied"]
        assert all(isinstance(p, Perturbed) for p in applied)
        assert [p.label for p in applied] == ["ta-place-obstacle", "ta-place-obstacle", "ta-battery", "ta-battery"]
        assert [p.ok for p in applied] == [True, False, True, True]  # the robot refused the one on l3
        assert math.floor(applied[0].sim_time) == obstacle["sim-time"]
        assert applied[3].charge_mwh == 20000.25
        assert applied[2].charge_mwh is not None
        assert applied[2].charge_mwh <= seen["battery"] + 1
        report = regress(recording, ENV, ArcusSettings.model_validate_json(recording.metadata["arcus"]["settings"]))
        assert report.difference is None, report.difference


class TestLevelA:
    def test_a_mission_at_a_stated_real_time_factor(self, scripted_harness: Start, serve_cp1: Serve) -> None:
        """Level a at --rtf 20: no learning, no perturbations taken, the mission no faster than 20x real time."""
        harness = scripted_harness({"level": "a", "start-loc": "l1", "target-locs": ["l2"]})
        adapter = serve_cp1(harness.url, "--rtf", "20")
        harness.wait_for(_status("live"), "live")
        assert api_ok(adapter.client.post("/start"))
        started = time.monotonic()
        refused = adapter.client.post("/perturb/battery", json={"charge": 1000})
        assert refused.status_code == 400
        assert "level a" in refused.json()["message"]
        done = harness.wait_for(lambda r: r["path"] == "/done", "/done")
        wall = time.monotonic() - started
        assert adapter.wait() == 0, adapter.output()
        assert done["outcome"] == "at-goal"
        assert [t["name"] for t in done["tasks-finished"]] == ["l2"]
        assert wall >= 0.9 * done["sim-time"] / 20, (wall, done["sim-time"])
        assert not [r for r in harness.statuses() if r["status"].startswith("learning")]
        keys = {k for k, _ in messages_of(read_recording(_recording(adapter)))}
        assert "mission/done" in keys
        assert "perturb/applied" not in keys


class TestInterrupted:
    def test_sigterm_tells_the_harness(self, scripted_harness: Start, serve_cp1: Serve) -> None:
        """SIGTERM mid-mission: /error other-error reaches the harness, the recording is closed, exit 130."""
        harness = scripted_harness({"level": "a", "start-loc": "l1", "target-locs": ["l2", "l4"]})
        adapter = serve_cp1(harness.url, "--rtf", "1")
        harness.wait_for(_status("live"), "live")
        assert api_ok(adapter.client.post("/start"))
        assert adapter.client.get("/observe").status_code == 200
        adapter.process.send_signal(signal.SIGTERM)
        assert adapter.wait() == 130, adapter.output()
        error = harness.wait_for(lambda r: r["path"] == "/error", "/error")
        assert error["error"] == "other-error"
        assert "stopped" in error["message"]
        assert not [r for r in harness.received if r["path"] == "/done"]
        recordings = list((adapter.log.parent / "runs").glob("*.mcap"))
        assert len(recordings) == 1
        keys = {k for k, _ in messages_of(read_recording(recordings[0]))}
        assert {"loop/inputs", "probe/location"} <= keys, sorted(keys)


def api_ok(response: httpx.Response) -> bool:
    """A 200 (shown with its body otherwise)."""
    assert response.status_code == 200, response.text
    return True


class TestBadInput:
    def test_a_harness_that_never_answers_ready(self, scripted_harness: Start, serve_cp1: Serve) -> None:
        """/ready is retried until --ready-timeout, then one line naming the harness, exit 2."""
        harness = scripted_harness({})
        harness.ready_answers = False
        started = time.monotonic()
        adapter = serve_cp1(harness.url, "--ready-timeout", "2")
        assert adapter.wait() == 2
        assert time.monotonic() - started >= 2.0
        assert f"the harness at {harness.url} did not answer /ready in 2 s" in adapter.output()
        assert len([r for r in harness.received if r["path"] == "/ready"]) >= 3

    def test_a_configuration_that_is_not_one(self, scripted_harness: Start, serve_cp1: Serve) -> None:
        """An unknown waypoint in /ready's reply: /error parsing-error naming the field, exit 2, nothing started."""
        harness = scripted_harness({"level": "a", "start-loc": "l1", "target-locs": ["l2", "l99"]})
        adapter = serve_cp1(harness.url)
        assert adapter.wait() == 2, adapter.output()
        error = harness.wait_for(lambda r: r["path"] == "/error", "/error")
        assert error["error"] == "parsing-error"
        assert "target-locs[1]" in error["message"]
        assert "target-locs[1]" in adapter.output()
        assert "recording" not in adapter.output()

    @pytest.mark.parametrize(
        ("field", "value"),
        [("level", "e"), ("discharge-budget", 10.5), ("target-locs", "l2"), ("power-model", float("nan"))],
    )
    def test_a_field_of_the_wrong_type_is_posted_to_error(
        self, scripted_harness: Start, serve_cp1: Serve, field: str, value: Any
    ) -> None:
        """A /ready reply whose field has the wrong type (an unknown level, a float budget, a string for the target
        list, NaN) is the harness's parsing-error naming the field, then one line and exit 2 (it was exit 2 with
        the harness never told, issue 22 finding 5)."""
        config = {"level": "a", "start-loc": "l1", "target-locs": ["l2"], field: value}
        harness = scripted_harness(config)
        adapter = serve_cp1(harness.url)
        assert adapter.wait() == 2, adapter.output()
        error = harness.wait_for(lambda r: r["path"] == "/error", "/error")
        assert error["error"] == "parsing-error"
        assert field in error["message"]
        assert field in adapter.output().splitlines()[-1]
        assert "Traceback" not in adapter.output()

    def test_a_port_that_is_taken(self, scripted_harness: Start, serve_cp1: Serve) -> None:
        """A --port something else listens on: one line, exit 2, the harness never asked."""
        harness = scripted_harness({})
        with socket.create_server(("127.0.0.1", 0)) as taken:
            adapter = serve_cp1(harness.url, "--port", str(taken.getsockname()[1]))
            assert adapter.wait() == 2
        assert "--port: cannot listen on 127.0.0.1" in adapter.output()
        assert harness.received == []
