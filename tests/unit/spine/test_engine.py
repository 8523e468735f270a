"""The robot engine on a kinematic fake world: instructions, battery, failures."""

from __future__ import annotations

import pytest

from arcus.robot_sim.battery import MWH_PER_WATT_SECOND, BatteryState
from arcus.robot_sim.engine import Output, SimEngine
from arcus.robot_sim.kinematic_world import KinematicWorld
from arcus.runtime.domain import cp1
from arcus.runtime.domain.options import DEFAULT_CONFIG
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.messages import Battery, IgEvent, Reset, RunGraph
from arcus.runtime.planning.instructions import Instruction, format_graph
from arcus.runtime.settings import SimSettings

FLAT_30W = PolynomialModel(("a",), 30.0, ())


def _engine(settings: SimSettings | None = None, charge: float | None = None, at: str = "l1") -> SimEngine:
    env = cp1.default_map()
    engine = SimEngine(KinematicWorld(), env, settings or SimSettings())
    wp = env.waypoints[at]
    reply, _ = engine.reset(
        Reset(
            sim_time=0,
            x=wp.x,
            y=wp.y,
            yaw=0.0,
            charge_mwh=charge,
            config=DEFAULT_CONFIG,
            power_model=FLAT_30W.to_json(),
        )
    )
    assert reply.ok
    return engine


def _run(engine: SimEngine, instructions: list[Instruction], max_steps: int = 200_000) -> list[Output]:
    reply, outputs = engine.run_graph(RunGraph(sim_time=0, graph_id="g", graph=format_graph(instructions)))
    assert reply.ok, reply
    for _ in range(max_steps):
        if not engine.running:
            break
        outputs += engine.step()
    return outputs


def _ig(outputs: list[Output]) -> list[IgEvent]:
    return [m for k, m in outputs if isinstance(m, IgEvent)]


class TestBattery:
    def test_drain_in_mwh(self) -> None:
        """30 W for 120 s drains 1000 mWh."""
        state = BatteryState(5000.0, 32560.0).drain(30.0, 120.0)
        assert state.charge_mwh == pytest.approx(5000.0 - 30.0 * 120.0 * MWH_PER_WATT_SECOND)
        assert state.charge_mwh == pytest.approx(4000.0)

    def test_charge_stops_at_target_and_capacity(self) -> None:
        """Charging never passes the target nor the capacity."""
        assert BatteryState(100.0, 200.0).charge(50.0, 10.0, 150.0).charge_mwh == 150.0
        assert BatteryState(100.0, 200.0).charge(50.0, 10.0, 1e9).charge_mwh == 200.0


class TestEngine:
    def test_move_reaches_waypoint_and_drains_true_power(self) -> None:
        """MoveAbsH l1 -> l2 succeeds within tolerance; the battery drops by P x t."""
        engine = _engine()
        env = cp1.default_map()
        l2 = env.waypoints["l2"]
        outputs = _run(engine, [Instruction("MoveAbsH", (l2.x, l2.y, 0.68, 0.0))])
        statuses = [e.status for e in _ig(outputs)]
        assert statuses == ["started", "succeeded", "graph-done"]
        done = _ig(outputs)[-1]
        assert abs(done.x - l2.x) < 0.3
        battery = [m for _, m in outputs if isinstance(m, Battery)][-1]
        spent = 32560.0 - battery.charge_mwh
        assert spent == pytest.approx(30.0 * engine.sim_time * MWH_PER_WATT_SECOND, rel=1e-6)
        assert (8.919 - 0.25) / 0.68 <= engine.sim_time + 1e-9 < 8.919 / 0.68 + 5  # speed held, tolerance 0.25 m

    def test_time_stands_still_without_a_graph(self) -> None:
        """Stepping with no graph advances no sim time and spends no charge."""
        engine = _engine()
        assert engine.step() == []
        assert engine.sim_time == 0.0

    def test_out_of_battery_stops_the_robot(self) -> None:
        """With 10 mWh the robot stops on the way: the graph fails out-of-battery."""
        engine = _engine(charge=10.0)
        l2 = cp1.default_map().waypoints["l2"]
        events = _ig(_run(engine, [Instruction("MoveAbsH", (l2.x, l2.y, 0.68, 0.0))]))
        assert events[-1].status == "graph-failed"
        assert events[-1].reason == "out-of-battery"
        assert engine.sim_time == pytest.approx(10.0 / (30.0 * MWH_PER_WATT_SECOND), abs=0.05)

    def test_no_progress_fails_the_instruction(self) -> None:
        """A robot that cannot move fails its instruction after no_progress_s."""
        engine = _engine(SimSettings(no_progress_s=5.0))
        engine._world.blocked = True  # type: ignore[attr-defined]
        l2 = cp1.default_map().waypoints["l2"]
        events = _ig(_run(engine, [Instruction("MoveAbsH", (l2.x, l2.y, 0.68, 0.0))]))
        assert [e.status for e in events][-2:] == ["failed", "graph-failed"]
        assert events[-1].reason == "no-progress"
        assert 5.0 < engine.sim_time < 5.5

    def test_charge_at_a_station(self) -> None:
        """Charge(until) at l3 charges at the stated rate and spends nothing meanwhile."""
        engine = _engine(charge=1000.0, at="l3")
        events = _ig(_run(engine, [Instruction("Charge", (1699.555,))]))
        assert events[-1].status == "graph-done"
        assert engine.sim_time == pytest.approx(10.0, abs=0.05)

    def test_charge_away_from_a_station_fails(self) -> None:
        """Charge at l1, which has no station, fails not-at-station."""
        engine = _engine(charge=1000.0, at="l1")
        events = _ig(_run(engine, [Instruction("Charge", (2000.0,))]))
        assert events[-1].reason == "not-at-station"

    def test_set_config_changes_power(self) -> None:
        """SetConfig switches the configuration the battery drains at."""
        engine = _engine()
        _run(engine, [Instruction("SetConfig", (7.0,))])
        assert engine._config == 7

    def test_new_graph_cancels_the_running_one(self) -> None:
        """A graph sent while one runs cancels it (reported cancelled) and starts the new one."""
        engine = _engine()
        l2 = cp1.default_map().waypoints["l2"]
        move = format_graph([Instruction("MoveAbsH", (l2.x, l2.y, 0.68, 0.0))])
        engine.run_graph(RunGraph(sim_time=0, graph_id="a", graph=move))
        for _ in range(10):
            engine.step()
        reply, outputs = engine.run_graph(RunGraph(sim_time=0, graph_id="b", graph=move))
        assert reply.ok
        assert [(e.graph_id, e.status) for e in _ig(outputs)] == [("a", "cancelled"), ("a", "graph-cancelled")]

    def test_bad_graph_is_refused(self) -> None:
        """A graph that does not parse is refused with a cause; the robot keeps what it had."""
        engine = _engine()
        reply, outputs = engine.run_graph(RunGraph(sim_time=0, graph_id="x", graph="P(V(1, do Fly() then 2)"))
        assert (reply.ok, reply.cause) == (False, "bad-graph")
        assert outputs == []
        assert not engine.running
