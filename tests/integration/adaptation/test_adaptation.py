"""The closed loop with the real robot process: perturbations over Zenoh, and the runtime keeping the mission alive."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import time
from pathlib import Path

import pytest
from stuck import children

from arcus.recordings.mcap_recorder import read_recording
from arcus.recordings.regress import regress
from arcus.runtime.cli.app import RunSummary, run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.domain.envmap import EnvMap, load_map
from arcus.runtime.domain.spec import MissionSpec, parse_spec
from arcus.runtime.harness.levels import learn_offline, learned_front, truth_of
from arcus.runtime.messages import Battery, decode
from arcus.runtime.settings import ArcusSettings

pytestmark = pytest.mark.integration

DATA = Path(__file__).parent / "data"


def _spec(name: str, level: str) -> MissionSpec:
    """Load a spec from data/, pointing its power model at data/ and setting the level."""
    raw = json.loads((DATA / name).read_text().replace("MODEL_DIR", str(DATA)))
    raw["test_configuration"]["level"] = level
    return parse_spec(raw, name)


def _run(spec: MissionSpec, env: EnvMap, out: Path, run_id: str) -> RunSummary:
    truth = truth_of(spec)
    front = learned_front(truth, spec.discharge_budget, seed=0) if spec.level == "c" else []
    return asyncio.run(run_mission(spec, env, truth, ArcusSettings(), front=front, run_id=run_id, out_dir=out))


OBSTACLE_SPEC = {
    "test_configuration": {
        "level": "c",
        "start-loc": "l1",
        "target-locs": ["l4", "l8"],
        "power-model": 0,
        "discharge-budget": 100,
    },
    "perturbation": {"perturbSeqs": {"Target1": [{"type": "op_easy", "ratio": 0.5}]}},
}


class TestObstacle:
    def test_obstacle_on_the_corridor_forces_a_reroute(self, tmp_path: Path) -> None:
        """cycle: obstacle on l3-l4 -> move fails obstacle-ahead -> edge blocked -> new plan around -> at-goal."""
        summary = _run(parse_spec(OBSTACLE_SPEC), cp1.default_map(), tmp_path, "reroute")
        assert summary.outcome == "at-goal", summary.reason
        assert all(t["reached_at"] is not None for t in summary.tasks)
        (obstacle,) = summary.perturbations
        assert obstacle["ok"]
        assert not {"schema_version", "seq", "source"} & set(obstacle)  # the summary is not the wire message
        triggers = [a["trigger"] for a in summary.adaptations]
        assert triggers[0] == "new-mission"
        assert "blocked-edge" in triggers
        recording = read_recording(summary.recording)
        topics = {t.rsplit("/", 2)[-2] + "/" + t.rsplit("/", 1)[-1] for t in recording.topics()}
        assert {"analysis/problems", "analysis/ops", "plan/plans", "tactic/outcome", "perturb/applied"} <= topics
        report = regress(recording, cp1.default_map(), ArcusSettings())
        assert report.ok, report.difference  # analyzers, tracker and planner decide again exactly as recorded
        assert report.compared["plan/plans"] == len(summary.adaptations)

    def test_level_b_does_not_adapt(self, tmp_path: Path) -> None:
        """The same obstacle in level b (reactive) stops the mission: other-outcome, no plan after the first."""
        raw = json.loads(json.dumps(OBSTACLE_SPEC))
        raw["test_configuration"]["level"] = "b"
        summary = _run(parse_spec(raw), cp1.default_map(), tmp_path, "noadapt")
        assert summary.outcome == "other-outcome"
        assert "obstacle-ahead" in summary.reason
        assert summary.adaptations == []


class TestBattery:
    def test_battery_drop_forces_a_charge_stop(self, tmp_path: Path) -> None:
        """cycle: battery set to 6.2 Wh on a 400 m corridor -> energy problem -> plan with a charge at l3 -> at-goal."""
        env = load_map(DATA / "long_corridor.json")
        summary = _run(_spec("long_drop_charge.json", "c"), env, tmp_path, "charge")
        assert summary.outcome == "at-goal", summary.reason
        triggers = [a["trigger"] for a in summary.adaptations]
        assert triggers[0] == "new-mission"
        assert 1 <= triggers.count("energy") <= 3, triggers  # the drop, and at most a correction or two
        recording = read_recording(summary.recording)
        batteries = [decode(Battery, m.data) for m in recording.messages if m.topic.endswith("sim/battery")]
        assert any(b.charging for b in batteries), "the robot never charged"
        assert min(b.charge_mwh for b in batteries) >= 3255.0 * 0.9  # the floor, give or take the model's error

    def test_level_b_runs_out_where_level_c_reaches_the_goal(self, tmp_path: Path) -> None:
        """Crafted: a drop to 9 Wh early on a 400 m corridor. b (reactive) runs out of battery; c reaches l5."""
        env = load_map(DATA / "long_corridor.json")
        b = _run(_spec("long_drop.json", "b"), env, tmp_path, "crafted-b")
        c = _run(_spec("long_drop.json", "c"), env, tmp_path, "crafted-c")
        assert b.outcome == "out-of-battery"
        assert c.outcome == "at-goal", c.reason


class TestRescue:
    """Issue 29 with the real robot: a hard drop leaves the charge a few mWh above the floor, away from a station."""

    def test_a_charge_just_above_the_floor_drives_to_the_station_then_the_target(self, tmp_path: Path) -> None:
        """Cycle: drop to 3,283 mWh just past l2 (28 mWh above the floor, l4 the station 99 m on) -> energy -> no plan
        keeps the floor -> rescue to l4 (planned below the floor) -> charge -> l5 -> at-goal; one energy problem only
        (the rescue is not flagged again for going below the floor); a replay decides the same."""
        env = load_map(DATA / "floor_corridor.json")
        summary = _run(_spec("floor_drop.json", "c"), env, tmp_path, "rescue")
        assert summary.outcome == "at-goal", summary.reason
        drop = summary.perturbations[0]
        assert drop["ok"]
        assert 3255.0 < drop["charge_mwh"] < 3290.0
        assert [a["trigger"] for a in summary.adaptations] == ["new-mission", "energy"]
        assert summary.adaptations[1]["rescue"]["station"] == "l4"  # the run summary says it was a rescue
        recording = read_recording(summary.recording)
        plans = [json.loads(m.data) for m in recording.messages if m.topic.endswith("plan/plans")]
        rescues = [p["rescue"] for p in plans if p.get("rescue")]
        assert len(rescues) == 1
        assert rescues[0]["station"] == "l4"
        assert rescues[0]["below_floor_mwh"] > 0
        batteries = [decode(Battery, m.data) for m in recording.messages if m.topic.endswith("sim/battery")]
        assert any(b.charging for b in batteries), "the robot never charged"
        assert 0.0 < min(b.charge_mwh for b in batteries) < 3255.0  # below the floor on the way, never empty
        report = regress(recording, env, ArcusSettings())
        assert report.ok, report.difference

    def test_no_station_in_reach_ends_the_mission_saying_why(self, tmp_path: Path) -> None:
        """The same drop 301 m from the only station (l1, behind) and 899 m from the target: no rescue can reach a
        station even down to empty, so the mission ends other-outcome with the reason."""
        env = load_map(DATA / "far_station_corridor.json")
        summary = _run(_spec("floor_drop.json", "c"), env, tmp_path, "no-rescue")
        assert summary.outcome == "other-outcome"
        assert "no plan keeps the charge at or above the floor" in summary.reason
        assert "no charging station can be reached" in summary.reason
        assert "the nearest, l1, is 301.0 m away" in summary.reason
        assert summary.tasks[0]["reached_at"] is None


class _SimTimeReached:
    """A recorder observer: sets ``event`` once a recorded message is at ``sim_time`` or later."""

    def __init__(self, sim_time: float, loop: asyncio.AbstractEventLoop) -> None:
        self.event = asyncio.Event()
        self._at_ns = int(sim_time * 1e9)
        self._loop = loop

    def open(self) -> None:
        """Nothing to open."""

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        """Set the event at the first message at or past the time."""
        if log_ns >= self._at_ns and not self.event.is_set():
            self._loop.call_soon_threadsafe(self.event.set)

    def close(self) -> None:
        """Nothing to close."""


class TestHealth:
    def test_killing_the_robot_ends_the_mission_other_outcome(self, tmp_path: Path) -> None:
        """The robot process killed mid-mission: its token goes, the daemon ends the mission other-outcome."""
        spec = MissionSpec(start="l1", targets=("l8",), level="a")
        settings = ArcusSettings().model_copy(
            update={"sim": ArcusSettings().sim.model_copy(update={"real_time_factor": 10.0})}
        )

        async def scenario() -> RunSummary:
            driving = _SimTimeReached(10.0, asyncio.get_running_loop())  # mid-mission in sim time, not wall time
            run = asyncio.create_task(
                run_mission(
                    spec, cp1.default_map(), truth_of(spec), settings, run_id="killed", out_dir=tmp_path,
                    observers=[driving],
                )
            )  # fmt: skip
            await asyncio.wait_for(driving.event.wait(), 120)
            (pid,) = children(os.getpid(), b"arcus.robot_sim")  # ours alone, by pid
            os.kill(pid, signal.SIGKILL)
            return await run

        started = time.monotonic()
        summary = asyncio.run(scenario())
        assert summary.outcome == "other-outcome"
        assert "robot process went away" in summary.reason
        assert time.monotonic() - started < 120  # a bound on hanging, not a measure of speed
        assert read_recording(summary.recording).complete


class TestOnlineLearning:
    def test_level_d_relearns_when_the_battery_contradicts_the_model(self, tmp_path: Path) -> None:
        """Level d, a model learned from 4 measurements: the battery shows a missed interaction -> drift -> the power
        model is re-learned with the observation, the plan made over the new front, and the mission reaches its goal;
        a replay of the recording makes the same decisions (re-learning included)."""
        raw = {
            "test_configuration": {
                "level": "d",
                "start-loc": "l1",
                "target-locs": ["l4", "l8"],
                "power-model": str(DATA / "interaction_model.json"),
                "discharge-budget": 4,
            },
            "perturbation": {},
        }
        spec = parse_spec(raw)
        truth = truth_of(spec)
        front, learning = learn_offline(truth, spec.discharge_budget, seed=0)
        summary = asyncio.run(
            run_mission(
                spec,
                cp1.default_map(),
                truth,
                ArcusSettings(),
                front=front,
                learning=learning,
                run_id="drift",
                out_dir=tmp_path,
            )
        )
        assert summary.outcome == "at-goal", summary.reason
        recording = read_recording(summary.recording)
        changes = [json.loads(m.data) for m in recording.messages if m.topic.endswith("model/changes")]
        # The re-learned front reaches the model with a new plan, or on its own when the plan running is still the
        # best over it (which of the two depends on where the robot is when the re-learned plan is made).
        relearned = [
            c["operation"]["front"]
            for c in changes
            if c["operation"]["op"] in ("plan", "front") and c["operation"].get("front")
        ]
        assert relearned, "no re-learned front reached the model"
        offline = {e.config: e.power_w for e in front}
        assert {e["config"]: e["power_w"] for e in relearned[-1]} != offline, "re-learning left the front as it was"
        assert all(a["trigger"] in ("new-mission", "drift") for a in summary.adaptations)
        report = regress(recording, cp1.default_map(), ArcusSettings())
        assert report.ok, report.difference
