"""What mutual TLS costs a mission (issue 25): CP1's default mission on a secured ``arcus daemon`` + ``arcus sim`` +
``arcus run --attach``, over user/password on loopback TCP and over mutual TLS, back to back in the same run.

    python benchmarks/tls.py [--repeats N] [--timing lockstep|free] [--netns]

Each mission's sim/wall (the summary's sim seconds over its mission wall seconds), its wall, and the CPU seconds its
three processes spent (daemon, robot, harness: user + system, what a loaded machine changes least); the median per
link.
``--netns`` (root, ``ip``) adds TLS between two network namespaces joined by a veth pair: the daemon on one, the
robot and the harness on the other (``runtime/bus/netns.py``). Exit 0 when every mission ended at-goal.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from arcus.runtime.bus.netns import TwoHosts, two_hosts, unavailable
from arcus.runtime.bus.zenoh_bus import free_endpoint
from arcus.runtime.cli.children import stop_children

ARCUS = [sys.executable, "-m", "arcus"]


def _mission(endpoint: str, timing: str, folder: Path, run: str, hosts: TwoHosts | None) -> dict[str, object]:
    """One mission: daemon (host a), robot and harness (host b); its summary."""

    def on(host: str, argv: list[str]) -> list[str]:
        return hosts.run(host, argv) if hosts is not None else argv

    credentials = folder / f"{run}.credentials"
    timed = ["--timing", timing]
    out = str(folder)

    def held(identity: str) -> list[str]:
        return ["--credentials", str(credentials / f"{identity}.credentials")]

    with (folder / f"{run}.daemon.log").open("w") as daemon_log, (folder / f"{run}.robot.log").open("w") as robot_log:
        daemon = subprocess.Popen(
            on("a", [*ARCUS, "daemon", "--run", run, "--listen", endpoint, "--credentials", str(credentials), *timed]),
            stdout=subprocess.PIPE,
            stderr=daemon_log,
            text=True,
        )
        robot = None
        try:
            assert daemon.stdout is not None
            if "arcus daemon" not in daemon.stdout.readline():
                raise RuntimeError(f"the daemon did not start: {folder / f'{run}.daemon.log'}")
            robot = subprocess.Popen(
                on("b", [*ARCUS, "sim", "--run", run, "--connect", endpoint, *held("robot"), *timed]),
                stdout=subprocess.DEVNULL,
                stderr=robot_log,
            )
            done = subprocess.run(
                on(
                    "b",
                    [*ARCUS, "run", "--attach", run, "--connect", endpoint, *held("harness"), "--json", "--out", out],
                ),
                capture_output=True,
                text=True,
                timeout=600,
                check=False,
            )
        finally:
            stop_children(robot, daemon, grace_s=30)
    if done.returncode != 0:
        raise RuntimeError(f"the mission failed: {done.stderr[-1000:]}")
    summary: dict[str, object] = json.loads(done.stdout)
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="missions per link (default 3)")
    parser.add_argument("--timing", choices=["lockstep", "free"], default="lockstep", help="default lockstep")
    parser.add_argument("--netns", action="store_true", help="also TLS between two network namespaces (root)")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="arcus-tls-"))
    links: list[tuple[str, str, bool]] = [
        ("user/password, loopback TCP", "tcp", False),
        ("mutual TLS, loopback", "tls", False),
    ]
    if args.netns:
        why = unavailable()
        if why is not None:
            print(f"--netns: {why}", file=sys.stderr)
            return 2
        links.append(("mutual TLS, two namespaces (veth)", "tls", True))
    rows: dict[str, list[tuple[float, float, float]]] = {name: [] for name, _, _ in links}
    ok = True
    print(f"CP1's default mission, {args.timing}, {args.repeats} per link, interleaved (recordings in {folder})")
    for i in range(args.repeats):
        for name, protocol, across in links:
            run = f"tls-bench-{protocol}{'-ns' if across else ''}-{i}"
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            if across:
                with two_hosts("arcus-b") as hosts:
                    endpoint = f"tls/{hosts.address_a}:7447"
                    summary = _mission(endpoint, args.timing, folder, run, hosts)
            else:
                endpoint = free_endpoint().replace("tcp/", f"{protocol}/")
                summary = _mission(endpoint, args.timing, folder, run, None)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the three processes, all waited for
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            sim, wall = float(summary["sim_seconds"]), float(summary["wall_seconds"])  # type: ignore[arg-type]
            tasks = summary["tasks"]
            assert isinstance(tasks, list)
            reached = sum(1 for t in tasks if t["reached_at"] is not None)
            outcome = f"{summary['outcome']} {reached}/{len(tasks)}"
            ok &= outcome == f"at-goal {len(tasks)}/{len(tasks)}"
            rows[name].append((sim / wall, wall, cpu))
            print(
                f"  {name:<36} {i + 1}: sim/wall {sim / wall:6.1f}  wall {wall:5.2f} s  CPU {cpu:5.1f} s  {outcome}",
                flush=True,
            )
    print("\n| link | sim/wall (median, range) | mission wall (median) | CPU s, 3 processes (median, range) | runs |")
    print("|---|---|---|---|---|")
    for name, _, _ in links:
        ratios = [r for r, _, _ in rows[name]]
        walls = [w for _, w, _ in rows[name]]
        cpus = [c for _, _, c in rows[name]]
        print(
            f"| {name} | {statistics.median(ratios):.1f} ({min(ratios):.1f} to {max(ratios):.1f}) "
            f"| {statistics.median(walls):.2f} s | {statistics.median(cpus):.1f} ({min(cpus):.1f} to {max(cpus):.1f}) "
            f"| {len(ratios)} |"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
