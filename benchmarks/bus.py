"""Messages per second through ZenohBus into the MCAP recorder, with nothing lost.

A publisher process sends N small JSON messages (``sim/clock``) as fast as it can over a real Zenoh session on
loopback; this process records them with ``record_run`` into an MCAP file, then reads the file back and counts.
Target (issue 2): at least 20,000 msg/s, zero lost.

    python benchmarks/bus.py [--messages 200000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import tempfile
import time
from pathlib import Path

from arcus.recordings.mcap_recorder import McapRecorder, read_recording
from arcus.recordings.record import record_run
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint
from arcus.runtime.messages import Keys

PUBLISHER = """
import asyncio, sys
from arcus.runtime.messages import Clock, Keys
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings
async def main(endpoint, run, n):
    keys = Keys(run)
    async with ZenohBus(keys, ZenohSettings(connect=[endpoint])) as bus:
        await asyncio.sleep(1.0)  # let the link come up
        key = keys.key("sim", "clock")
        for i in range(n):
            await bus.publish(key, Clock(sim_time=i * 1e-3, running=True), "bench")
        await asyncio.sleep(0.5)
asyncio.run(main(sys.argv[1], sys.argv[2], int(sys.argv[3])))
"""


async def one_run(n: int, run: str, folder: Path) -> tuple[int, int, float]:
    """Return (sent, recorded, seconds from first to last recorded message)."""
    endpoint = free_endpoint()
    keys = Keys(run)
    path = folder / f"{run}.mcap"
    recorder = McapRecorder(path, metadata={"run_id": run})
    with recorder:
        async with ZenohBus(keys, ZenohSettings(listen=[endpoint])) as bus:
            ready = asyncio.Event()
            task = asyncio.create_task(record_run(bus, recorder, ready))
            await ready.wait()
            publisher = await asyncio.create_subprocess_exec(sys.executable, "-c", PUBLISHER, endpoint, run, str(n))
            while recorder.count == 0:  # noqa: ASYNC110 - polling the count is the measurement
                await asyncio.sleep(0.001)
            first = time.perf_counter()
            last_count, last_change = 0, time.perf_counter()
            while recorder.count < n and time.perf_counter() - last_change < 3.0:
                await asyncio.sleep(0.005)
                if recorder.count != last_count:
                    last_count, last_change = recorder.count, time.perf_counter()
            elapsed = last_change - first if recorder.count < n else time.perf_counter() - first
            await publisher.wait()
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
    recorded = len(read_recording(path).messages)
    return n, recorded, elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--messages", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for k in range(args.repeats):
            sent, recorded, seconds = asyncio.run(one_run(args.messages, f"bench{k}", Path(folder)))
            rows.append((k + 1, sent, recorded, sent - recorded, seconds, recorded / seconds))
    print("| run | sent | recorded | lost | seconds | msg/s |")
    print("|---:|---:|---:|---:|---:|---:|")
    for run, sent, recorded, lost, seconds, rate in rows:
        print(f"| {run} | {sent} | {recorded} | {lost} | {seconds:.2f} | {rate:,.0f} |")
    rates = sorted(r[5] for r in rows)
    lost = sum(r[3] for r in rows)
    print(f"\nmedian {rates[len(rates) // 2]:,.0f} msg/s, {lost} lost in all (target: >= 20,000 msg/s, 0 lost)")


if __name__ == "__main__":
    main()
