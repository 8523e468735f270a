"""Liveness both ways, and every perturbation recorded: daemon, robot and `arcus run --attach` as real processes.

The daemon is SIGKILLed (by pid) mid-mission: the robot cancels its graph, the attached run ends other-outcome with
the reason and a finished recording. The robot is stopped (SIGSTOP, by pid) mid-mission while it holds its token: the
attached run fails within its stall bound saying so and where it stood, its recording finished. A perturbation from
`arcus perturb` during an attached run is reported by the robot with its requester, and reaches the recording and
the run's summary.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from sim_clock import until_sim_time

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohSettings, free_endpoint, member_settings
from arcus.runtime.cli.children import stop_children
from arcus.runtime.messages import Keys

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]
#: How long an attached run may take to end once its daemon is killed (it noticed within a second when measured).
_ENDS_WITHIN_S = 20


@contextlib.contextmanager
def _daemon_and_robot(
    run: str, endpoint: str, secured: Path | None
) -> Iterator[tuple[subprocess.Popen[str], subprocess.Popen[str], dict[str, list[str]]]]:
    """`arcus daemon` and `arcus sim` (at 10x real time) on ``endpoint``; yields the daemon, the robot and the
    credential flags of each member identity (the file of its own that the daemon wrote into the folder
    ``secured``)."""
    flags = {
        identity: ["--credentials", str(secured / f"{identity}.credentials")] if secured is not None else []
        for identity in ("robot", "harness", "perturber")
    }
    hub = ["--credentials", str(secured)] if secured is not None else []
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", run, "--listen", endpoint, *hub], stdout=subprocess.PIPE, text=True
    )
    robot: subprocess.Popen[str] | None = None
    try:
        assert daemon.stdout is not None
        assert "arcus daemon" in daemon.stdout.readline()
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", run, "--connect", endpoint, "--rtf", "10", *flags["robot"]],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        yield daemon, robot, flags
    finally:
        stop_children(robot, daemon)


def _attach_and_kill_daemon(
    run: str,
    endpoint: str,
    out: Path,
    flags: dict[str, list[str]],
    *,
    daemon: subprocess.Popen[str],
    before: Callable[[], None],
) -> dict[str, Any]:
    """`arcus run --attach` onto the daemon; once ``before`` returns (it waits for a moment of the mission, and may
    act), SIGKILL the daemon (by pid); return the run's summary, once it exits 0 within :data:`_ENDS_WITHIN_S`."""
    mission = subprocess.Popen(
        [*ARCUS, "run", "--attach", run, "--connect", endpoint, "--out", str(out), "--json", *flags["harness"]],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        before()
        os.kill(daemon.pid, signal.SIGKILL)
        stdout, stderr = mission.communicate(timeout=_ENDS_WITHIN_S)
    finally:
        if mission.poll() is None:
            mission.kill()
            mission.wait()
    assert mission.returncode == 0, stderr
    summary: dict[str, Any] = json.loads(stdout)
    return summary


def test_an_attached_run_ends_when_its_daemon_is_killed(tmp_path: Path) -> None:
    """SIGKILL of the daemon 10 sim s into the mission: the attached run exits 0 within a bound, other-outcome with
    the reason, the task reached before still reached; its recording reads back whole, and holds the robot cancelling
    its graph because the daemon went (it does not drive on unsupervised)."""
    endpoint = free_endpoint()
    keys = Keys("lost")
    with _daemon_and_robot("lost", endpoint, None) as (daemon, _robot, flags):
        summary = _attach_and_kill_daemon(
            "lost",
            endpoint,
            tmp_path,
            flags,
            daemon=daemon,
            before=lambda: asyncio.run(until_sim_time(ZenohSettings(connect=[endpoint]), keys, 15.0)),
        )
    assert summary["outcome"] == "other-outcome"
    assert "daemon went away" in summary["reason"]
    assert summary["tasks"][0] == {"target": "l2", "reached_at": pytest.approx(12.7, abs=1.0)}
    assert summary["sim_seconds"] >= 15.0
    recording = read_recording(tmp_path / "lost.mcap")
    assert recording.complete
    events = [json.loads(m.data) for m in recording.messages if m.topic == keys.key("sim", "ig")]
    cancelled = [e for e in events if e["status"] == "cancelled"]
    assert cancelled, [e["status"] for e in events][-5:]
    assert cancelled[-1]["reason"] == "daemon-lost"


def test_a_cli_perturbation_is_recorded_and_summarised_with_its_requester(tmp_path: Path) -> None:
    """On a secured daemon: `arcus perturb battery` mid-mission is reported by the robot on perturb/report with the
    requester the hub checked (perturber), recorded, and listed in the attached run's summary; then the daemon is
    killed and the run still ends other-outcome with a finished recording (the robot's hub went with it)."""
    endpoint = free_endpoint()
    keys = Keys("told")
    credentials = tmp_path / "told.credentials"
    with _daemon_and_robot("told", endpoint, credentials) as (daemon, _robot, flags):

        def perturb_then_wait() -> None:
            watcher = member_settings(
                RunCredentials.read(credentials / "perturber.credentials"), "perturber", [endpoint]
            )
            asyncio.run(until_sim_time(watcher, keys, 15.0))
            perturb = subprocess.run(
                [
                    *ARCUS,
                    "perturb",
                    "--run",
                    "told",
                    "--connect",
                    endpoint,
                    *flags["perturber"],
                    "battery",
                    "--charge",
                    "20000",
                ],
                capture_output=True,
                text=True,
                timeout=30,
                check=False,
            )
            assert perturb.returncode == 0, perturb.stderr
            asyncio.run(until_sim_time(watcher, keys, 25.0))  # the report left the robot well before

        summary = _attach_and_kill_daemon("told", endpoint, tmp_path, flags, daemon=daemon, before=perturb_then_wait)
    assert summary["outcome"] == "other-outcome"
    (perturbation,) = summary["perturbations"]
    assert perturbation["requester"] == "perturber"
    assert perturbation["checked"] is True
    assert perturbation["label"] == "perturber:set_battery"
    assert perturbation["ok"] is True
    assert perturbation["charge_mwh"] == 20000
    assert summary["final_charge_mwh"] < 20000
    recording = read_recording(tmp_path / "told.mcap")
    assert recording.complete
    reports = [json.loads(m.data) for m in recording.messages if m.topic == keys.key("perturb", "report")]
    assert [(r["source"], r["requester"], r["checked"], r["effect"], r["ok"]) for r in reports] == [
        ("robot_sim.perturb", "perturber", True, "set_battery", True)
    ]
    applied = [json.loads(m.data) for m in recording.messages if m.topic == keys.key("perturb", "applied")]
    assert [(a["source"], a["label"]) for a in applied] == [("perturber", "cli_battery")]


def test_an_attached_run_whose_robot_stands_still_fails_saying_so(tmp_path: Path) -> None:
    """The robot process stopped (SIGSTOP, by pid) 10 sim s into the mission, holding its token: with
    ``timing.stall_wall_s = 3`` the attached run exits 1 within a bound, one line saying it stalled and at what sim
    time, every thread's stack of it on stderr; its recording is finished and ends with the harness's mission/done
    saying the same."""
    endpoint, keys = free_endpoint(), Keys("still")
    config = tmp_path / "arcus.toml"
    config.write_text("[timing]\nstall_wall_s = 3\n")
    argv = [*ARCUS, "run", "--attach", "still", "--connect", endpoint, "--out", str(tmp_path), "--config", str(config)]
    with _daemon_and_robot("still", endpoint, None) as (_daemon, robot, _flags):
        mission = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            asyncio.run(until_sim_time(ZenohSettings(connect=[endpoint]), keys, 10.0))
            os.kill(robot.pid, signal.SIGSTOP)
            _, stderr = mission.communicate(timeout=_ENDS_WITHIN_S)
        finally:
            os.kill(robot.pid, signal.SIGCONT)  # ours: stopped children end with the daemon
            if mission.poll() is None:
                mission.kill()
                mission.wait()
    assert mission.returncode == 1, stderr
    said = [line for line in stderr.splitlines() if line.startswith("arcus: ")]
    assert len(said) == 1, stderr
    assert "stalled: sim time stood still at " in said[0]
    assert "for 3 wall s" in said[0]
    assert "Thread 0x" in stderr or "Current thread 0x" in stderr  # where each thread stood
    recording = read_recording(tmp_path / "still.mcap")
    assert recording.complete
    (done,) = [json.loads(m.data) for m in recording.messages if m.topic == keys.key("mission", "done")]
    assert (done["source"], done["outcome"]) == ("harness", "other-outcome")
    assert done["reason"].startswith("stalled: ")
    assert done["sim_time"] >= 10.0
