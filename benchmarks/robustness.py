"""Forgery (issue 14): the forged messages of the issue, sent during a mission on a secured run, none accepted.

A secured ``arcus daemon --credentials FILE`` and ``arcus sim`` run as processes; this process runs CP1's sample
mission on them as the ``harness`` identity (recording everything the hub lets through) while two forgers send,
every sim-independent half second, each message the issue found obeyed: an open session without the credential
(``outsider``) and a session holding the ``perturber`` credential (a leaked ``arcus perturb`` file). A forged
sample counts as accepted if it is in the recording (forgers sign ``source`` = ``forger-<who>``); a forged query if
it is answered. With ``--open`` the same run is unsecured, to show what the forgeries did before.

    python benchmarks/robustness.py [--open]

Target: 0 accepted, and the mission ends at-goal with every task reached. (Fuzzing, kills and the soak of the
issue's numbers need the component isolation of the runtime's driver and are not here yet.)
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from recordings.mcap_recorder import read_recording
from runtime.app import RunSummary, run_mission
from runtime.domain import cp1
from runtime.errors import BusError
from runtime.harness.levels import truth_of
from runtime.messages import IgEvent, Keys, Message, ModelOp, OpOutcome, PlanMessage, RunGraph, SetBattery
from runtime.security import RunCredentials
from runtime.settings import ArcusSettings
from runtime.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint, member_settings

ARCUS = [sys.executable, "-m", "runtime.cli"]
RUN = "forgery"
FORGER = "forger"


def _plan(graph: str) -> PlanMessage:
    return PlanMessage(
        sim_time=1.0,
        trigger="stuck",
        for_graph="g",
        graph_id="forged",
        status="ok",
        graph=graph,
        planning_wall_s=0.0,
        problem_sim_time=1.0,
    )


def _forged_samples() -> list[tuple[str, str, Message]]:
    """(what, layer/name, message) of every forged publication."""
    at_goal = OpOutcome(outcome="at-goal", reason="")
    out: list[tuple[str, str, Message]] = [
        ("outcome at-goal on gauge/ops", "gauge/ops", ModelOp(sim_time=1.0, operation=at_goal)),
        ("sim_time 1e300 on gauge/ops", "gauge/ops", ModelOp(sim_time=1e300, operation=at_goal)),
        ("a plan back to l1 on plan/plans", "plan/plans", _plan("l1")),
        ("NOT A GRAPH on plan/plans", "plan/plans", _plan("NOT A GRAPH")),
    ]
    for i in range(5):
        event = IgEvent(sim_time=1.0 + i, graph_id="g", index=i, status="succeeded", x=0.0, y=0.0, charge_mwh=1.0)
        out.append((f"sim/ig success {i + 1} of 5", "sim/ig", event))
    return out


def _forged_queries() -> list[tuple[str, str, Message]]:
    return [
        ("effect/run_graph", "effect/run_graph", RunGraph(sim_time=0.0, graph_id="forged", graph="l1")),
        ('perturb/set_battery {"charge_mwh": 0}', "perturb/set_battery", SetBattery(sim_time=0.0, charge_mwh=0.0)),
    ]


async def _forge(bus: ZenohBus, who: str, answered: dict[tuple[str, str], str], stop: asyncio.Event) -> None:
    """Send every forgery every half second until ``stop``; remember which queries were answered."""
    keys = bus.keys
    while not stop.is_set():
        for _what, where, message in _forged_samples():
            await bus.publish(keys.key(*where.split("/")), message, f"{FORGER}-{who}")
        for what, where, message in _forged_queries():
            if who == "perturber" and where.startswith("perturb/"):
                continue  # the perturber's own right: it is what the credential is for
            try:
                await bus.query(keys.key(*where.split("/")), message, 0.5)
                answered[(who, what)] = "ACCEPTED (answered)"
            except BusError:
                answered.setdefault((who, what), "refused (no answer)")
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), 0.5)


async def _mission(
    harness: ZenohSettings, forgers: list[tuple[str, ZenohSettings]], folder: Path, answered: dict[tuple[str, str], str]
) -> RunSummary:
    """Run CP1's sample mission as the harness while the forgers forge."""
    spec = cp1.default_spec()
    stop = asyncio.Event()
    async with contextlib.AsyncExitStack() as stack:
        tasks = []
        for who, network in forgers:
            bus = await stack.enter_async_context(ZenohBus(Keys(RUN), network))
            tasks.append(asyncio.create_task(_forge(bus, who, answered, stop)))
        try:
            return await run_mission(
                spec, cp1.default_map(), truth_of(spec), ArcusSettings(), run_id=RUN, out_dir=folder, attach=harness
            )
        finally:
            stop.set()
            for failed in await asyncio.gather(*tasks, return_exceptions=True):
                if isinstance(failed, Exception):
                    raise failed


def main(open_run: bool) -> int:
    folder = Path(tempfile.mkdtemp(prefix="arcus-robustness-"))
    endpoint = free_endpoint()
    keys = Keys(RUN)
    credentials_file = folder / "run.credentials"
    secure = [] if open_run else ["--credentials", str(credentials_file)]
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", RUN, "--listen", endpoint, *secure], stdout=subprocess.PIPE, text=True
    )
    robot: subprocess.Popen[bytes] | None = None
    answered: dict[tuple[str, str], str] = {}
    try:
        assert daemon.stdout is not None
        print(daemon.stdout.readline().strip())
        robot = subprocess.Popen([*ARCUS, "sim", "--run", RUN, "--connect", endpoint, *secure])
        forgers: list[tuple[str, ZenohSettings]] = [("outsider", ZenohSettings(connect=[endpoint]))]
        harness = ZenohSettings(connect=[endpoint])
        if not open_run:
            credentials = RunCredentials.read(credentials_file)
            harness = member_settings(credentials, "harness", [endpoint])
            forgers.append(("perturber", member_settings(credentials, "perturber", [endpoint])))
        summary = asyncio.run(_mission(harness, forgers, folder, answered))
    finally:
        for process in (robot, daemon):
            if process is not None:
                process.terminate()
        for process in (robot, daemon):
            if process is not None:
                process.wait(15)
        if daemon.stdout is not None:
            daemon.stdout.close()
    recorded = read_recording(summary.recording).messages
    forged_in_recording: Callable[[str, str], int] = lambda key, who: sum(  # noqa: E731 - one short counter
        1
        for m in recorded
        if m.topic == keys.key(*key.split("/")) and json.loads(m.data).get("source") == f"{FORGER}-{who}"
    )
    accepted = 0
    print(f"\n{'sender':<10} {'forgery':<40} result")
    for who, _network in forgers:
        for what, where, _message in _forged_samples():
            n = forged_in_recording(where, who)
            accepted += n > 0
            print(f"{who:<10} {what:<40} {'ACCEPTED (recorded)' if n else 'dropped (never delivered)'}")
        for what, _where, _message in _forged_queries():
            if (who, what) in answered:
                accepted += answered[(who, what)].startswith("ACCEPTED")
                print(f"{who:<10} {what:<40} {answered[(who, what)]}")
    reached = sum(1 for t in summary.tasks if t["reached_at"] is not None)
    print(f"\nmission    {summary.outcome}, {reached}/{len(summary.tasks)} tasks, {summary.sim_seconds:.0f} sim s")
    print(f"accepted   {accepted} forgeries ({'open run' if open_run else 'secured run'})")
    return 0 if accepted == 0 and summary.outcome == "at-goal" and reached == len(summary.tasks) else 1


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--open", action="store_true", help="run unsecured, to show what the forgeries did before")
    sys.exit(main(parser.parse_args().open))
