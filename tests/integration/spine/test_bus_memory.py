"""The bus maps no shared-memory pool: Zenoh's default 16 MiB pool was the soak's memory step (docs/security.md)."""

from __future__ import annotations

import asyncio
from pathlib import Path

from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint
from arcus.runtime.messages import Keys, MissionStart


def _shared_memory_kb() -> int:
    """Resident kB of this process's Zenoh shared-memory mappings (``/dev/shm/*.zenoh``)."""
    total, zenoh = 0, False
    for line in Path("/proc/self/smaps").read_text().splitlines():
        fields = line.split()
        if fields and "-" in fields[0] and not fields[0].endswith(":"):
            zenoh = fields[-1].endswith(".zenoh")
        elif zenoh and fields[0] == "Rss:":
            total += int(fields[1])
    return total


class TestNoSharedMemory:
    async def test_large_messages_between_sessions_map_no_pool(self) -> None:
        """50 messages of 20 kB (over Zenoh's 3 kB threshold for its shared-memory pool) from one session to another
        all arrive, and no shared-memory mapping is resident in the process afterwards."""
        endpoint = free_endpoint()
        keys = Keys("shm")
        big = MissionStart(sim_time=0.0, spec={"padding": "x" * 20_000})
        async with (
            ZenohBus(keys, ZenohSettings(listen=[endpoint])) as a,
            ZenohBus(keys, ZenohSettings(connect=[endpoint])) as b,
            a.subscribe(keys.key("mission", "big")) as inbox,
        ):
            await asyncio.sleep(0.3)  # the subscription reaches b
            for _ in range(50):
                await b.publish(keys.key("mission", "big"), big, "test")
            async with asyncio.timeout(10):
                got = [await inbox.inbox.get() for _ in range(50)]
        assert all(sample is not None and len(sample.payload) > 20_000 for sample in got)
        assert _shared_memory_kb() == 0
