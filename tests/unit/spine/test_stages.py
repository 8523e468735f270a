"""Probes and gauges: their periods and events, validation, and surviving garbage on the bus."""

from __future__ import annotations

import asyncio
import math

import pytest

from arcus.gauges.battery import BatteryGauge
from arcus.probes.battery import BatteryProbe
from arcus.probes.location import LocationProbe
from arcus.runtime.bus.memory_bus import MemoryBus, key_matches
from arcus.runtime.domain import cp1
from arcus.runtime.errors import InputError
from arcus.runtime.loop.stage import run_stage
from arcus.runtime.messages import Battery, BatteryReport, Keys, ModelOp, Pose, decode


def _battery(t: float, charge: float = 1000.0, charging: bool = False) -> Battery:
    return Battery(sim_time=t, charge_mwh=charge, capacity_mwh=32560.0, charging=charging, power_w=30.0, config=0)


class TestProbes:
    def test_battery_probe_reports_each_sim_second(self) -> None:
        """At 10 Hz input, the battery probe reports at t = 0, 1, 2 s."""
        probe = BatteryProbe()
        times = [out.sim_time for i in range(25) for _, out in probe.step(_battery(i / 10))]
        assert times == [0.0, 1.0, 2.0]

    def test_the_period_starts_again_when_sim_time_goes_back(self) -> None:
        """The next mission on a daemon (a reset: sim time back to 0 after 350 s): the battery and location probes
        report at t = 0, 1, 2 s again, not only once sim time passes 350 s (they were silent the whole mission)."""
        env = cp1.default_map()
        battery, location = BatteryProbe(), LocationProbe(env)
        for i in range(3501):
            battery.step(_battery(i / 10))
            location.step(Pose.at(i / 10, 0.0, 0.0, 0.0, 0.0))
        again = [out.sim_time for i in range(25) for _, out in battery.step(_battery(i / 10))]
        assert again == [0.0, 1.0, 2.0]
        moved = [out.sim_time for i in range(25) for _, out in location.step(Pose.at(i / 10, 1.0, 0.0, 0.0, 0.0))]
        assert moved == [0.0, 1.0, 2.0]

    def test_battery_probe_reports_charging_at_once(self) -> None:
        """Charging starting between periods is reported at once, as an event."""
        probe = BatteryProbe()
        probe.step(_battery(0.0))
        ((_, report),) = probe.step(_battery(0.3, charging=True))
        assert isinstance(report, BatteryReport)
        assert report.event == "charging-started"

    def test_location_probe_names_nearest_waypoint(self) -> None:
        """The location report names the nearest waypoint and its distance."""
        env = cp1.default_map()
        l2 = env.waypoints["l2"]
        ((_, report),) = LocationProbe(env).step(Pose.at(0.0, l2.x + 1.0, l2.y, 0.0, 0.0))
        assert report.nearest == "l2"  # type: ignore[attr-defined]
        assert report.distance_m == pytest.approx(1.0)  # type: ignore[attr-defined]


class TestGauges:
    def test_battery_gauge_refuses_impossible_charge(self) -> None:
        """A report above capacity is refused, naming the field."""
        report = BatteryReport(sim_time=0, charge_mwh=5e4, capacity_mwh=32560.0, charging=False, power_w=1, config=0)
        with pytest.raises(InputError, match="charge_mwh"):
            BatteryGauge().step(report)


def _report(t: float) -> BatteryReport:
    return BatteryReport(sim_time=t, charge_mwh=10, capacity_mwh=20, charging=False, power_w=1, config=0)


class TestGaugeSimTime:
    """One report must not be able to set the model's time for good."""

    @pytest.mark.parametrize(("t", "why"), [(1e300, "ahead"), (61.5, "ahead"), (-1.0, "negative")])
    def test_absurd_sim_time_is_refused(self, t: float, why: str) -> None:
        """At t = 1 s, a report at 1e300 s, 61.5 s (more than 60 s ahead) or -1 s is refused naming sim_time."""
        gauge = BatteryGauge()
        gauge.step(_report(1.0))
        with pytest.raises(InputError, match=f"sim_time: .*{why}"):
            gauge.step(BatteryReport.model_construct(**{**_report(1.0).model_dump(), "sim_time": t}))

    @pytest.mark.parametrize("t", [math.inf, math.nan])
    def test_non_finite_sim_time_is_refused_twice(self, t: float) -> None:
        """Infinity and NaN fail the message's own validation, and the gauge's if a message skips it."""
        from pydantic import ValidationError

        with pytest.raises(ValidationError):
            _report(t)
        with pytest.raises(InputError, match="not finite"):
            BatteryGauge().step(BatteryReport.model_construct(**{**_report(1.0).model_dump(), "sim_time": t}))

    def test_refused_report_does_not_move_the_reference(self) -> None:
        """After a refused 1e9 s (the latest the edge lets through; 1e300 no longer gets that far), the stream goes
        on: 2 s is accepted, and a reset back to 0 s is too."""
        gauge = BatteryGauge()
        gauge.step(_report(1.0))
        with pytest.raises(InputError):
            gauge.step(_report(1e9))
        assert gauge.step(_report(2.0))[0][1].sim_time == 2.0
        assert gauge.step(_report(0.0))[0][1].sim_time == 0.0

    def test_event_gauges_allow_a_long_leg_and_restart_from_the_model(self) -> None:
        """The instruction gauge takes an event 3,000 s after the last; one restarted at 5,000 s takes 5,001 s."""
        from arcus.gauges.ig import InstructionGauge
        from arcus.runtime.messages import IgReport

        def ig(t: float) -> IgReport:
            return IgReport(
                sim_time=t, graph_id="g", index=0, instruction="", status="succeeded", reason="", x=0, y=0, charge_mwh=1
            )

        assert InstructionGauge().step(ig(3000.0))
        with pytest.raises(InputError, match="sim_time"):
            InstructionGauge().step(ig(3601.0))
        assert InstructionGauge(since=5000.0).step(ig(5001.0))


class TestStageRunner:
    async def test_garbage_is_counted_and_the_stage_keeps_running(self) -> None:
        """A malformed payload is logged and skipped; the next good report still becomes an operation."""
        bus = MemoryBus(Keys("t"))
        ready = asyncio.Event()
        task = asyncio.create_task(run_stage(bus, BatteryGauge(), ready))
        await ready.wait()
        async with bus.subscribe(bus.keys.key("gauge", "ops")) as ops:
            raw = bus.keys.key("probe", "battery")
            for sub_key, sub in bus._subs:
                if key_matches(sub_key, raw):
                    from arcus.runtime.ports import Sample

                    sub.inbox.put(Sample(raw, b'{"not": "a report"', "arcus.BatteryReport", 0))
            good = BatteryReport(sim_time=1, charge_mwh=10, capacity_mwh=20, charging=False, power_w=1, config=0)
            await bus.publish(raw, good, "test")
            sample = await asyncio.wait_for(ops.inbox.get(), 2.0)
        task.cancel()
        assert sample is not None
        assert decode(ModelOp, sample.payload).operation.charge_mwh == 10  # type: ignore[union-attr]


class TestKeyMatching:
    @pytest.mark.parametrize(
        ("expr", "key", "expected"),
        [
            ("arcus/r/**", "arcus/r/bot/sim/clock", True),
            ("arcus/r/bot/*/ops", "arcus/r/bot/gauge/ops", True),
            ("arcus/r/bot/*/ops", "arcus/r/bot/gauge/x/ops", False),
            ("arcus/q/**", "arcus/r/bot/sim/clock", False),
        ],
    )
    def test_zenoh_key_expressions(self, expr: str, key: str, expected: bool) -> None:
        """The memory bus matches keys as Zenoh does for * and **."""
        assert key_matches(expr, key) is expected


class TestObstacleProbe:
    def _scan(self, t: float, hits: list[float]) -> object:
        from arcus.runtime.messages import PoseValue, Quaternion, Scan, Time, Vector3

        return Scan(
            sim_time=t,
            timestamp=Time.of(t),
            pose=PoseValue(position=Vector3(x=10.0, y=0.0), orientation=Quaternion.yaw(0.0)),
            start_angle=-0.5,
            end_angle=0.5,
            ranges=[5.0 if h else 10.0 for h in hits],
            intensities=hits,
        )

    def test_obstacle_in_view_is_reported_at_once_then_each_second(self) -> None:
        """Scan hits an obstacle straight ahead at 5 m: reported at (15, 0) at once, then on the 1 s period."""
        from arcus.probes.scan import ScanProbe
        from arcus.runtime.messages import ObstacleReport

        probe = ScanProbe()
        assert probe.step(self._scan(0.0, [0.0, 0.0, 0.0])) == []  # type: ignore[arg-type]
        ((_, first),) = probe.step(self._scan(0.2, [0.0, 1.0, 0.0]))  # type: ignore[arg-type]
        assert isinstance(first, ObstacleReport)
        assert (first.event, round(first.x, 6), round(first.y, 6)) == ("seen", 15.0, 0.0)
        assert probe.step(self._scan(0.4, [0.0, 1.0, 0.0])) == []  # type: ignore[arg-type]
        assert len(probe.step(self._scan(1.2, [0.0, 1.0, 0.0]))) == 1  # type: ignore[arg-type]

    def test_gauge_records_it_in_the_model(self) -> None:
        """The obstacle gauge turns a report into an obstacle-seen operation the model keeps."""
        from arcus.gauges.obstacle import ObstacleGauge
        from arcus.runtime.messages import ModelOp, ObstacleReport
        from arcus.runtime.model.knowledge import Knowledge, apply

        report = ObstacleReport(sim_time=3.0, range_m=5.0, bearing_rad=0.0, x=15.0, y=0.0)
        ((_, out),) = ObstacleGauge().step(report)
        assert isinstance(out, ModelOp)
        model = apply(Knowledge(), out.operation, 3.0)
        assert model.robot.obstacle_seen == (3.0, 15.0, 0.0)


class TestRejectionsInTheLoop:
    def test_a_flood_of_refused_reports_writes_a_few_lines_and_the_counts_stay_exact(self) -> None:
        """2,000 impossible charges into a gauge in the loop: each counted, 5 logged in full, then summaries only."""
        from structlog.testing import capture_logs

        from arcus.runtime.loop.stage import StageRunner

        runner = StageRunner(BatteryGauge())
        bad = BatteryReport(sim_time=1.0, charge_mwh=-5.0, capacity_mwh=9.0, charging=False, power_w=1.0, config=0)
        with capture_logs() as lines:
            for _ in range(2000):
                assert runner.step(bad) == []
            runner.rejections.flush()
        events = [line["event"] for line in lines]
        assert runner.rejected == 2000
        assert events.count("input_rejected") == 5
        assert events.count("inputs_rejected") == 2  # one at 1,000 more, the rest at the flush
        assert sum(line.get("suppressed", 0) for line in lines) == 1995
