"""ZenohBus on loopback: two real peer sessions, no router, multicast scouting off."""

from __future__ import annotations

import asyncio
import sys
import textwrap

import pytest
from stuck import run_or_dump

from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.messages import Clock, EffectReply, Keys, SetConfig, decode
from arcus.runtime.ports import Sample

pytestmark = pytest.mark.integration


async def _pair(run: str) -> tuple[ZenohBus, ZenohBus]:
    endpoint = free_endpoint()
    keys = Keys(run)
    a = await ZenohBus(keys, ZenohSettings(listen=[endpoint])).__aenter__()
    b = await ZenohBus(keys, ZenohSettings(connect=[endpoint])).__aenter__()
    return a, b


class TestZenohBus:
    async def test_publish_subscribe_keeps_every_message_in_order(self) -> None:
        """5,000 messages from one publisher arrive whole and in order, each with its sequence number."""
        a, b = await _pair("pubsub")
        try:
            async with a.subscribe(a.keys.key("sim", "*")) as inbox:
                await asyncio.sleep(0.3)
                for i in range(5000):
                    await b.publish(b.keys.key("sim", "clock"), Clock(sim_time=i / 10, running=True), "test")
                got = []
                async with asyncio.timeout(10):
                    while len(got) < 5000:
                        sample = await inbox.inbox.get()
                        assert sample is not None
                        got.append(decode(Clock, sample.payload))
            assert [m.seq for m in got] == list(range(1, 5001))
            assert got[-1].sim_time == pytest.approx(499.9)
            assert {m.source for m in got} == {"test"}
        finally:
            await b.aclose()
            await a.aclose()

    async def test_query_reaches_a_queryable_on_the_other_session(self) -> None:
        """A query is answered by the queryable of the other peer, with the handler's reply."""
        a, b = await _pair("query")

        async def handler(sample: Sample) -> EffectReply:
            request = decode(SetConfig, sample.payload)
            return EffectReply(sim_time=1.0, ok=request.config == 7, message=f"config {request.config}")

        try:
            async with a.serve(a.keys.key("effect", "set_config"), handler):
                await asyncio.sleep(0.3)
                reply = await b.query(b.keys.key("effect", "set_config"), SetConfig(sim_time=0, config=7), 5.0)
            assert decode(EffectReply, reply.payload).message == "config 7"
        finally:
            await b.aclose()
            await a.aclose()

    async def test_query_with_nobody_answering_is_a_bus_error(self) -> None:
        """A query nobody serves raises BusError after its timeout, not a hang."""
        a, b = await _pair("nobody")
        try:
            with pytest.raises(BusError, match="no answer"):
                await b.query(b.keys.key("effect", "nothing"), SetConfig(sim_time=0, config=1), 0.5)
        finally:
            await b.aclose()
            await a.aclose()

    async def test_liveliness_token_appears_and_goes(self) -> None:
        """A component's token is seen alive by the other peer, and seen gone when it leaves."""
        a, b = await _pair("alive")
        try:
            async with a.watch_alive(a.keys.alive("*")) as changes:
                async with b.alive("robot_sim"):
                    first = await asyncio.wait_for(changes.inbox.get(), 5)
                second = await asyncio.wait_for(changes.inbox.get(), 5)
            assert first is not None
            assert second is not None
            assert (first.key.endswith("alive/robot_sim"), first.alive) == (True, True)
            assert second.alive is False
        finally:
            await b.aclose()
            await a.aclose()

    async def test_close_is_quick_and_final(self) -> None:
        """Closing returns promptly, twice is harmless, and a closed bus cannot be reopened."""
        a, b = await _pair("close")
        async with asyncio.timeout(10):
            await b.aclose()
            await b.aclose()
            await a.aclose()
        with pytest.raises(BusError):
            await a.__aenter__()

    def test_non_loopback_endpoints_are_refused(self) -> None:
        """Listening on a non-loopback address needs allow_remote."""
        with pytest.raises(InputError, match="not on loopback"):
            ZenohSettings(listen=["tcp/0.0.0.0:7447"]).check()


class TestMalformedOnTheWire:
    async def test_gauge_survives_garbage_from_another_session(self) -> None:
        """Garbage published on probe/battery by another peer is rejected; the next good report still gets through."""
        from arcus.gauges.battery import BatteryGauge
        from arcus.runtime.loop.stage import run_stage
        from arcus.runtime.messages import BatteryReport, ModelOp

        a, b = await _pair("garbage")
        try:
            ready = asyncio.Event()
            task = asyncio.create_task(run_stage(a, BatteryGauge(), ready))
            await ready.wait()
            async with a.subscribe(a.keys.key("gauge", "ops")) as ops:
                await asyncio.sleep(0.3)
                key = b.keys.key("probe", "battery")
                b.publish_raw(key, b"{definitely not json", "arcus.BatteryReport")
                b.publish_raw(key, b'{"sim_time": -1}', "arcus.BatteryReport")
                good = BatteryReport(sim_time=2, charge_mwh=5, capacity_mwh=9, charging=False, power_w=1, config=0)
                await b.publish(key, good, "probe")
                sample = await asyncio.wait_for(ops.inbox.get(), 5)
            assert not task.done()
            task.cancel()
            assert sample is not None
            assert decode(ModelOp, sample.payload).sim_time == 2
        finally:
            await b.aclose()
            await a.aclose()


class TestLoopLiveliness:
    async def test_every_component_holds_a_token(self) -> None:
        """With the loop running, each probe, gauge, the model manager and the executor hold a liveliness token."""
        from arcus.runtime.clock import SystemClock
        from arcus.runtime.domain import cp1
        from arcus.runtime.loop.live import run_loop
        from arcus.runtime.settings import ArcusSettings

        a, b = await _pair("tokens")
        try:
            ready = asyncio.Event()
            task = asyncio.create_task(run_loop(b, cp1.default_map(), ArcusSettings(), ready, clock=SystemClock()))
            await ready.wait()
            seen: set[str] = set()
            async with a.watch_alive(a.keys.alive("*")) as changes:
                async with asyncio.timeout(5):
                    while len(seen) < 13:
                        change = await changes.inbox.get()
                        assert change is not None
                        seen.add(change.key.rsplit("/", 1)[-1])
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
            assert seen == {
                "daemon",
                "battery_probe",
                "location_probe",
                "ig_probe",
                "scan_probe",
                "obstacle_gauge",
                "battery_gauge",
                "location_gauge",
                "ig_gauge",
                "model_manager",
                "analysis",
                "planner",
                "executor",
            }
        finally:
            await b.aclose()
            await a.aclose()


def test_a_close_that_never_returns_does_not_keep_the_process() -> None:
    """A session whose close never returns is given up on after the close timeout, and the program ends: asyncio.run
    does not wait for the thread the close was left in (it would, forever, were that asyncio's default pool)."""
    code = """
        import asyncio, threading
        from arcus.runtime.bus import zenoh_bus
        from arcus.runtime.messages import Keys

        class CloseNeverReturns:
            def close(self):
                threading.Event().wait()

        async def main():
            zenoh_bus._CLOSE_TIMEOUT_S = 0.3
            bus = await zenoh_bus.ZenohBus(Keys("stuck"), zenoh_bus.ZenohSettings()).__aenter__()
            real, bus._s.session = bus._s.session, CloseNeverReturns()
            await bus.aclose()
            real.close()

        asyncio.run(main())
        print("ended")
    """
    done = run_or_dump([sys.executable, "-c", textwrap.dedent(code)], timeout=60)
    assert done.returncode == 0, done.stderr
    assert "ended" in done.stdout
    assert "session_close_timeout" in done.stdout + done.stderr  # said, with its run
