"""The loop's pure parts: the robot's order restored, flows run to their end, outputs numbered per source."""

from __future__ import annotations

import pytest

from arcus.runtime.clock import ManualClock
from arcus.runtime.domain import cp1
from arcus.runtime.loop.dataflow import TelemetryOrder, build_loop
from arcus.runtime.loop.flow import Driver, Emit, Publish, Query, drive, inline, run_flow
from arcus.runtime.messages import Battery, Clock, EffectReply, Message, MissionStart, Tick
from arcus.runtime.settings import ArcusSettings


def _clock(seq: int) -> Clock:
    return Clock(sim_time=seq * 0.1, running=True, seq=seq, source="robot_sim")


class TestTelemetryOrder:
    def test_messages_come_out_in_the_robots_order_whatever_the_arrival(self) -> None:
        """seq 1, 3, 2, 4 in: 1, then nothing while 2 is missing, then 2 and 3, then 4."""
        order = TelemetryOrder()
        assert [m.seq for _, m in order.push("sim/clock", _clock(1))] == [1]
        assert order.push("sim/clock", _clock(3)) == []
        assert [m.seq for _, m in order.push("sim/clock", _clock(2))] == [2, 3]
        assert [m.seq for _, m in order.push("sim/clock", _clock(4))] == [4]

    def test_a_duplicate_is_dropped_and_a_long_gap_is_skipped(self) -> None:
        """A message already given out is not given again; a gap open past the limit is skipped."""
        order = TelemetryOrder(limit=2)
        order.push("sim/clock", _clock(1))
        assert order.push("sim/clock", _clock(1)) == []
        assert order.push("sim/clock", _clock(3)) == []
        assert order.push("sim/clock", _clock(4)) == []
        assert [m.seq for _, m in order.push("sim/clock", _clock(5))] == [3, 4, 5]


class TestFlows:
    def test_run_flow_answers_each_request_and_returns_the_value(self) -> None:
        """A flow's queries get the answers given; its return value comes back."""

        def flow():  # type: ignore[no-untyped-def]
            reply = yield Query("effect/run_graph", Clock(sim_time=0, running=False))
            yield Emit("tactic/outcome", Clock(sim_time=1, running=False), "executor")
            return reply.ok

        asked: list[object] = []

        def answer(request: object) -> object:
            asked.append(request)
            return EffectReply(sim_time=0, ok=True) if isinstance(request, Query) else None

        assert run_flow(flow(), answer) is True
        assert [type(r).__name__ for r in asked] == ["Query", "Emit"]

    def test_drive_handles_what_it_can_and_passes_the_rest_out_to_the_driver(self) -> None:
        """Inside a flow, the handler keeps each Emit and passes the Query out: the driver sees only the Query, the
        inner flow gets the driver's reply and its value comes back through both."""
        kept: list[str] = []

        def inner():  # type: ignore[no-untyped-def]
            yield Emit("tactic/outcome", Clock(sim_time=1, running=False), "executor")
            reply = yield Query("effect/cancel", Clock(sim_time=0, running=False))
            return reply.cause

        def handle(request: object):  # type: ignore[no-untyped-def]
            if isinstance(request, Emit):
                kept.append(request.key)
                return None
            return (yield request)

        driver = Driver(
            publish=lambda r: None,
            query=lambda r: EffectReply(sim_time=0, ok=False, cause="no-answer"),
            offload=inline,
        )
        assert run_flow(drive(inner(), handle), driver) == "no-answer"
        assert kept == ["tactic/outcome"]

    def test_a_driver_refuses_a_request_that_must_not_leave_the_loop(self) -> None:
        """An Emit reaching the edge is a bug in the loop, said at once."""
        driver = Driver(publish=lambda r: None, query=lambda r: None, offload=inline)
        with pytest.raises(TypeError, match="Emit"):
            driver(Emit("tactic/outcome", Clock(sim_time=1, running=False), "executor"))


class TestLoop:
    def _published(self, loop_flow: object, loop: object) -> list[tuple[str, Message]]:
        out: list[tuple[str, Message]] = []

        def answer(request: object) -> object:
            if isinstance(request, Publish):
                out.append((request.key, request.message))
                return None
            return EffectReply(sim_time=0, ok=True)

        run_flow(loop_flow, answer)  # type: ignore[arg-type]
        return out

    def test_a_tick_is_answered_with_the_model_version_and_outputs_are_numbered_per_source(self) -> None:
        """A battery report flows probe -> gauge -> model; the marker after it names the version reached."""
        loop = build_loop(cp1.default_map(), ArcusSettings(), ManualClock())
        battery = Battery(
            sim_time=1.0,
            charge_mwh=30000,
            capacity_mwh=32560,
            charging=False,
            power_w=5.0,
            config=0,
            seq=1,
            source="robot_sim",
        )
        out = self._published(loop.feed("sim/battery", battery), loop)
        keys = [k for k, _ in out if not k.endswith("heartbeat")]
        assert keys[:3] == ["probe/battery", "gauge/ops", "model/changes"]
        marker = self._published(loop.feed("sim/tick", Tick(sim_time=1.0, tick=5, round=0, seq=2)), loop)
        (consumed,) = [m for k, m in marker if k == "lockstep/consumed"]
        assert isinstance(consumed, Tick)
        assert (consumed.tick, consumed.round, consumed.version) == (5, 0, loop.model.version)
        assert loop.model.version >= 1
        seqs: dict[str, list[int]] = {}
        for _, m in out + marker:
            seqs.setdefault(m.source, []).append(m.seq)
        assert all(s == list(range(1, len(s) + 1)) for s in seqs.values())

    def test_a_mission_start_is_recorded_as_a_loop_input(self) -> None:
        """The start goes on loop/inputs with how many robot messages came before it, then the executor acts."""
        loop = build_loop(cp1.default_map(), ArcusSettings(), ManualClock())
        start = MissionStart(sim_time=0.0, spec=cp1.default_spec().to_json())
        out = self._published(loop.start(start), loop)
        inputs = [m for k, m in out if k == "loop/inputs"]
        assert len(inputs) == 1
        assert inputs[0].after == 0  # type: ignore[attr-defined]
        assert "tactic/effects" in [k for k, _ in out]  # the first graph was sent, and the exchange recorded

    def test_the_next_mission_is_not_timed_out_by_the_last_ones_time(self) -> None:
        """Mission 1 runs past its 100 sim s timeout (ended at 150 s); the robot is reset and mission 2 starts at 0:
        its first reports (1 s) leave it under way, and the model's time is the new mission's (before: the loop and
        the model kept 150 s, and every later mission on the daemon ended at once, "mission timeout")."""
        settings = ArcusSettings()
        settings = settings.model_copy(update={"mission": settings.mission.model_copy(update={"timeout_s": 100.0})})
        loop = build_loop(cp1.default_map(), settings, ManualClock())
        start = MissionStart(sim_time=0.0, spec=cp1.default_spec().to_json())

        def battery(t: float, seq: int) -> Battery:
            return Battery(
                sim_time=t, charge_mwh=30000, capacity_mwh=32560, charging=False, power_w=5.0, config=0, seq=seq
            )

        self._published(loop.start(start), loop)
        for seq, t in enumerate((50.0, 100.0, 150.0), start=1):  # the gauges take 60 s steps at most
            self._published(loop.feed("sim/battery", battery(t, seq)), loop)
        assert loop.model.mission.outcome == "other-outcome"
        assert "timeout" in loop.model.mission.reason
        self._published(loop.start(start), loop)
        self._published(loop.feed("sim/battery", battery(1.0, 1)), loop)
        assert loop.model.mission.number == 2
        assert loop.model.mission.outcome == ""
        assert loop.model.sim_time == 1.0
