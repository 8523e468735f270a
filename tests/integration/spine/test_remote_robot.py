"""A robot on another host (issue 25): the daemon in one network namespace, the robot and the harness in another,
joined by a veth pair; the run's links are mutual TLS with the run's own authority.

Root and ``ip`` are needed (CI runs as root); elsewhere the test is skipped with its reason. The namespaces are
removed whatever happens, and only the processes this test started are stopped, by pid.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from arcus.runtime.bus.netns import TwoHosts, two_hosts, unavailable
from arcus.runtime.cli.children import stop_children

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(unavailable() is not None, reason=unavailable() or ""),
    pytest.mark.timeout(240),
]

PYTHON = sys.executable
ARCUS = [PYTHON, "-m", "arcus"]
RUN = "remote"
PORT = 7447

#: The forgers, run on the robot's host during the mission; prints one JSON line of what each achieved.
_FORGERS = r"""
import asyncio, json, sys
import zenoh
from arcus.runtime.errors import BusError
from arcus.runtime.messages import Clock, IgEvent, Keys, ModelOp, OpOutcome, RunGraph
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, member_settings

endpoint, folder = sys.argv[1], sys.argv[2]
keys = Keys("remote")
held = RunCredentials.read(folder + "/perturber.credentials")
result = {}

def bare(with_ca):
    # A client of its own making: TLS to the hub's port with no certificate (it even trusts the run's CA).
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("connect/timeout_ms", "1500")
    if with_ca:
        import base64
        ca = base64.b64encode(held.authority.encode()).decode()
        config.insert_json5("transport/link/tls/root_ca_certificate_base64", json.dumps(ca))
    try:
        zenoh.open(config).close()
        return "OPENED"
    except zenoh.ZError:
        return "refused"

async def main():
    result["no certificate"] = bare(True)
    other = RunCredentials.new(keys).with_authority(lifetime_s=3600, hub_hosts=[])  # same run id, another CA
    try:
        async with ZenohBus(keys, member_settings(other, "robot", [endpoint], join_timeout_s=1.5)):
            result["another run's CA as robot"] = "OPENED"
    except BusError:
        result["another run's CA as robot"] = "refused"
    sent = 0
    async with ZenohBus(keys, member_settings(held, "perturber", [endpoint])) as bus:
        result["perturber's certificate"] = "opened"
        ok = OpOutcome(outcome="at-goal", reason="")
        answered = 0
        while True:
            await bus.publish(keys.key("gauge", "ops"), ModelOp(sim_time=1.0, operation=ok), "forger")
            await bus.publish(keys.key("sim", "clock"), Clock(sim_time=9.0e5, running=True), "forger")
            event = IgEvent(sim_time=1.0, graph_id="g", index=0, status="succeeded", x=0, y=0, charge_mwh=1.0)
            await bus.publish(keys.key("sim", "ig"), event, "forger")
            try:
                await bus.query(keys.key("effect", "run_graph"), RunGraph(sim_time=0, graph_id="f", graph="l1"), 0.2)
                answered += 1
            except BusError:
                pass
            sent += 3
            await asyncio.sleep(0.1)
            print("forging", flush=True)
            line = await asyncio.to_thread(sys.stdin.readline)
            if not line:
                break
    result["forged samples sent"] = sent
    result["forged effect/run_graph answered"] = answered
    print(json.dumps(result), flush=True)

asyncio.run(main())
"""


@pytest.fixture
def hosts() -> Iterator[TwoHosts]:
    try:
        with two_hosts("arcus-t") as made:
            yield made
    except OSError as exc:  # a sandbox without namespaces, though root: say why
        pytest.skip(f"cannot make network namespaces here: {exc}")


def test_a_robot_on_another_host_reaches_the_goal_over_mutual_tls(hosts: TwoHosts, tmp_path: Path) -> None:
    """Daemon on host a, robot and harness on host b (lockstep): the default mission ends at-goal; a capture on the
    daemon's side of the link finds none of the mission's plaintext; sessions without a certificate or with another
    run's CA cannot open (the daemon logs each refused link), and the perturber's forged sim/* and gauge/ops are never
    delivered."""
    endpoint = f"tls/{hosts.address_a}:{PORT}"
    credentials = tmp_path / "remote.credentials"
    frames = tmp_path / "link.frames"
    daemon = capture = robot = forgers = run = None
    logs = contextlib.ExitStack()
    log = {name: logs.enter_context((tmp_path / f"{name}.log").open("w")) for name in ("daemon", "robot", "forgers")}
    try:
        capture = subprocess.Popen(
            hosts.run("a", [PYTHON, "-m", "arcus.runtime.bus.netns", "capture", hosts.iface_a, str(frames)]),
            stdout=subprocess.PIPE,
            text=True,
        )
        assert capture.stdout is not None
        assert capture.stdout.readline().strip() == "capturing"
        daemon = subprocess.Popen(
            hosts.run(
                "a",
                [
                    *ARCUS,
                    "daemon",
                    "--run",
                    RUN,
                    "--listen",
                    endpoint,
                    "--credentials",
                    str(credentials),
                    "--timing",
                    "lockstep",
                ],
            ),
            stdout=subprocess.PIPE,
            stderr=log["daemon"],
            text=True,
        )
        assert daemon.stdout is not None
        first = daemon.stdout.readline()
        assert "mutual TLS" in first, first
        member = {i: str(credentials / f"{i}.credentials") for i in ("robot", "harness", "perturber")}
        robot = subprocess.Popen(
            hosts.run(
                "b",
                [
                    *ARCUS,
                    "sim",
                    "--run",
                    RUN,
                    "--connect",
                    endpoint,
                    "--credentials",
                    member["robot"],
                    "--timing",
                    "lockstep",
                ],
            ),
            stdout=subprocess.DEVNULL,
            stderr=log["robot"],
            text=True,
        )
        forgers = subprocess.Popen(
            hosts.run("b", [PYTHON, "-c", _FORGERS, endpoint, str(credentials)]),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log["forgers"],
            text=True,
        )
        assert forgers.stdin is not None
        assert forgers.stdout is not None
        assert forgers.stdout.readline().strip() == "forging", (tmp_path / "forgers.log").read_text()[-2000:]
        run = subprocess.Popen(
            hosts.run(
                "b",
                [
                    *ARCUS,
                    "run",
                    "--attach",
                    RUN,
                    "--connect",
                    endpoint,
                    "--credentials",
                    member["harness"],
                    "--out",
                    str(tmp_path),
                    "--json",
                ],
            ),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        while run.poll() is None:  # forge all along the mission, one round per line read
            forgers.stdin.write("go\n")
            forgers.stdin.flush()
            if forgers.stdout.readline().strip() != "forging":
                break
        stdout, stderr = run.communicate(timeout=180)
        forgers.stdin.close()
        said = forgers.stdout.read().strip().splitlines()
        assert said, f"the forgers said nothing (exit {forgers.wait(15)}): {(tmp_path / 'forgers.log').read_text()}"
        result = json.loads(said[-1])
    finally:
        stop_children(run, forgers, robot, daemon, capture)
        logs.close()
    assert run.returncode == 0, stderr[-2000:]
    summary = json.loads(stdout)
    assert summary["outcome"] == "at-goal"
    assert all(t["reached_at"] is not None for t in summary["tasks"])
    assert len(summary["tasks"]) == 5

    # Nothing forged reached a member: not in the recording, and the mission was not ended by it.
    assert result["no certificate"] == "refused"
    assert result["another run's CA as robot"] == "refused"
    assert result["perturber's certificate"] == "opened"
    assert result["forged samples sent"] > 30
    assert result["forged effect/run_graph answered"] == 0
    from arcus.recordings.mcap_recorder import read_recording

    refused = [
        json.loads(line)
        for line in (tmp_path / "daemon.log").read_text().splitlines()
        if '"link_refused"' in line or '"links_refused"' in line
    ]  # the hub says each link it refused, and why
    assert "peer sent no certificates" in {r["source"] for r in refused}
    assert len({r["source"] for r in refused}) >= 2, refused  # the other run's CA's too
    recorded = read_recording(summary["recording"]).messages
    assert len(recorded) > 1000
    assert not [m.topic for m in recorded if json.loads(m.data).get("source") == "forger"]

    # The link carried the mission, encrypted: lots of bytes, none of the plaintext.
    seen = frames.read_bytes()
    assert len(seen) > 200_000, len(seen)
    for plain in (b'"sim_time"', b'"schema_version"', b'"l2"', b'"l5"', b"at-goal", b"arcus/remote"):
        assert plain not in seen, plain


def _wait_for(path: Path, text: str, within_s: float) -> bool:
    """Whether ``text`` shows up in the log file ``path`` within ``within_s`` (a condition, polled)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if text in path.read_text(errors="replace"):
            return True
        time.sleep(0.1)
    return False


def test_a_dropped_link_ends_the_mission_on_both_sides(hosts: TwoHosts, tmp_path: Path) -> None:
    """The cable goes (the robot's end of the link set down) once the mission runs, free timing: the daemon ends the
    mission with a reason once Zenoh's lease runs out, and the robot, cut off, notices the daemon is gone."""
    endpoint = f"tls/{hosts.address_a}:{PORT}"
    credentials = tmp_path / "drop.credentials"
    daemon = robot = run = None
    logs = contextlib.ExitStack()
    log = {name: logs.enter_context((tmp_path / f"{name}.log").open("w")) for name in ("daemon", "robot")}
    try:
        daemon = subprocess.Popen(
            hosts.run("a", [*ARCUS, "daemon", "--run", RUN, "--listen", endpoint, "--credentials", str(credentials)]),
            stdout=subprocess.PIPE,
            stderr=log["daemon"],
            text=True,
        )
        assert daemon.stdout is not None
        assert "mutual TLS" in daemon.stdout.readline()
        bundle = str(credentials / "robot.credentials")
        robot = subprocess.Popen(  # at 5x real time, so the mission is still on when the link goes
            hosts.run("b", [*ARCUS, "sim", "--run", RUN, "--connect", endpoint, "--credentials", bundle, "--rtf", "5"]),
            stdout=subprocess.DEVNULL,
            stderr=log["robot"],
            text=True,
        )
        harness = str(credentials / "harness.credentials")
        run = subprocess.Popen(  # the harness beside the daemon: it is the robot that goes off the network
            hosts.run("a", [*ARCUS, "run", "--attach", RUN, "--connect", endpoint, "--credentials", harness, "--json"]),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=tmp_path,
        )
        assert _wait_for(tmp_path / "daemon.log", "mission_started", 60)
        subprocess.run(["ip", "-n", hosts.b, "link", "set", hosts.iface_b, "down"], check=True, timeout=10)
        stdout, stderr = run.communicate(timeout=60)
        assert _wait_for(tmp_path / "robot.log", "daemon_lost", 30)
    finally:
        stop_children(run, robot, daemon)
        logs.close()
    summary = json.loads(stdout)
    assert summary["outcome"] == "other-outcome", stderr[-2000:]
    assert "the robot process went away" in summary["reason"]
    assert sum(t["reached_at"] is not None for t in summary["tasks"]) < 5
