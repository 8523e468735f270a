"""Refused ``mission/start`` requests: each answered, logged per source as the other rejected inputs are (issue 14)."""

from __future__ import annotations

import asyncio
import json

from structlog.testing import capture_logs

from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint
from arcus.runtime.clock import SystemClock
from arcus.runtime.domain import cp1
from arcus.runtime.errors import BusError
from arcus.runtime.loop.live import run_loop
from arcus.runtime.messages import Keys, MissionStart
from arcus.runtime.settings import ArcusSettings


async def _until_answered(client: ZenohBus, key: str) -> None:
    """Wait until the client's session knows the daemon's queryable (a query before that gets no answer at once).

    The probe is a start the loop refuses (its spec names no waypoint), sent from its own source so that it is not
    one of the starts the test counts.
    """
    probe = MissionStart(sim_time=0.0, source="probe", spec={"start-loc": "nowhere", "target-locs": ["l2"]})
    for _ in range(100):
        try:
            await client.query_raw(key, probe.to_bytes(), MissionStart.SCHEMA, 1.0)
            return
        except BusError:
            await asyncio.sleep(0.05)  # discovery between two sessions: not a sim-time condition
    raise AssertionError(f"no answer on {key}")


class TestRefusedStarts:
    async def test_a_flood_of_bad_starts_is_answered_each_time_and_logged_as_counts(self) -> None:
        """100 undecodable starts and 100 starts whose spec names no waypoint, over real Zenoh to a running loop:
        every one answered "refused", and the log holds 5 lines in full per source, then one count each (95 more)
        once the loop stops, not 200 lines."""
        endpoint = free_endpoint()
        keys = Keys("refused-starts")
        start_key = keys.key("mission", "start")
        bad_spec = MissionStart(sim_time=0.0, source="tester", spec={"start-loc": "nowhere", "target-locs": ["l2"]})
        with capture_logs() as lines:
            async with (
                ZenohBus(keys, ZenohSettings(listen=[endpoint])) as daemon_bus,
                ZenohBus(keys, ZenohSettings(connect=[endpoint])) as client,
            ):
                ready = asyncio.Event()
                loop = asyncio.create_task(
                    run_loop(daemon_bus, cp1.default_map(), ArcusSettings(), ready, clock=SystemClock())
                )
                await ready.wait()
                await _until_answered(client, start_key)
                causes = []
                for _ in range(100):
                    for payload in (b"not json at all", bad_spec.to_bytes()):
                        reply = await client.query_raw(start_key, payload, MissionStart.SCHEMA, 30.0)
                        answer = json.loads(reply.payload)
                        assert answer["ok"] is False
                        causes.append(answer["cause"])
                loop.cancel()
                await asyncio.gather(loop, return_exceptions=True)
        assert causes == ["bad-spec"] * 200
        full = [line for line in lines if line["event"] == "mission_refused"]
        counts = [line for line in lines if line["event"] == "missions_refused" and line["source"] != "probe"]
        full = [line for line in full if line["source"] != "probe"]
        assert sorted(line["source"] for line in full) == [""] * 5 + ["tester"] * 5
        assert all(line["key"] == "mission/start" and line["error"] for line in full)
        assert "nowhere" in next(line["error"] for line in full if line["source"] == "tester")
        assert sorted((line["source"], line["suppressed"], line["rejected"]) for line in counts) == [
            ("", 95, 100),
            ("tester", 95, 100),
        ]
