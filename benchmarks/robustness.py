"""Robustness (issues 14 and 22): fuzzing, forgery, kills, a soak, a torn campaign row, a connection flood and bit
flips, each against real processes on 127.0.0.1.

    python benchmarks/robustness.py [--parts fuzz,forgery,kills,soak,torn,flood,bitflip] [--full] [--missions N]
        [--open] [--sockets N] [--flips N] [--golden FILE]

- **fuzz**: per inbound key of the daemon (its telemetry, ``mission/start``, ``model/snapshot``) and of the robot
  (``effect/*``, ``perturb/*``), generated inputs (``runtime/evaluation/fuzzing.py``: Hypothesis strategies from the
  pydantic models, structure-aware mutations: wrong lengths, non-finite numbers, huge and negative times, bad graphs,
  garbage) sent over Zenoh: the telemetry to an open ``arcus daemon`` during CP1's sample mission (missions run back to
  back until the fuzz is done: every one must end at-goal), signed by the fuzzer (an open run's outsider); the queries
  to that daemon and to a spare ``arcus sim``. Then the same telemetry, signed as the robot's, through a mission under
  way in the loop itself (in process: past the edge, into the components). Prints per type sent / rejected /
  accepted / crashes (an input a component raised on, an error reply, or no reply: a hang). ``--full``: 1,000 each.
- **forgery**: the issue's forged messages during a mission on a secured daemon, from a session without the run's
  credential and from each command's own file as that command holds it (the ``perturber`` file as ``arcus
  perturb``), and from a member's password offered under another identity (the perturber's file as ``daemon`` and as
  ``robot``, the robot's as ``daemon``: issue 22): 0 accepted (``--open``: the same unsecured, to compare).
- **kills**: SIGKILLs of ``arcus run`` at random moments (the recording reads back, no process left), of the robot
  process under ``arcus run`` (other-outcome, finished recording), and of a secured daemon under ``--attach``
  (other-outcome, finished recording). ``--full``: 10 of each, 3 otherwise.
- **soak**: missions back to back on one daemon (``--missions``, 50 with ``--full``, 5 otherwise): every one
  at-goal, the daemon's resident memory at the end within 10 % of after the first.

- **torn** (issue 22): a two-pair campaign, its last ``results.jsonl`` row cut in half as a kill mid-write would,
  then two resumes and a report: the torn line set aside and said once, its pair run again once, every command exit 0.
- **flood** (issue 22): ``--sockets`` idle connections (20,000) from four processes against ``arcus serve-cp1``
  during CP1's sample mission at ``--rtf 10``: the harness still gets every status and ``/done``.
- **bitflip** (issue 22): ``--flips`` single-bit flips (1,000 with ``--full``, 200 otherwise) of ``--golden``
  (``tests/golden/a_default.mcap``), each through ``info`` and ``regress`` in process, one in 50 through ``replay``
  and three through ``rerun``: none may crash, none may be a decision difference without a damage note.

Exit 0 when every part run met its target.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from arcus.recordings.mcap_recorder import read_recording
from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint, member_settings
from arcus.runtime.cli.app import RunSummary, run_mission
from arcus.runtime.cli.children import stop_children
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.errors import BusError, InputError, RecordingError
from arcus.runtime.harness.levels import truth_of
from arcus.runtime.messages import (
    Clock,
    EffectReply,
    IgEvent,
    Keys,
    Message,
    MissionStart,
    ModelOp,
    OpOutcome,
    PlanMessage,
    RunGraph,
    SetBattery,
    decode,
)
from arcus.runtime.settings import ArcusSettings

ARCUS = [sys.executable, "-m", "arcus"]
RUN = "forgery"
FORGER = "forger"


# --- shared ----------------------------------------------------------------------------------------------


def _daemon(
    run: str, endpoint: str, log: Path, credentials: Path | None = None, netns: str | None = None
) -> subprocess.Popen[str]:
    """Start ``arcus daemon`` (its JSON log lines into ``log``), in network namespace ``netns`` if given; return
    once it says it listens."""
    flags = ["--credentials", str(credentials)] if credentials is not None else []
    where = ["ip", "netns", "exec", netns] if netns else []
    with log.open("w") as err:
        daemon = subprocess.Popen(
            [*where, *ARCUS, "daemon", "--run", run, "--listen", endpoint, *flags],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
    assert daemon.stdout is not None
    if "arcus daemon" not in daemon.stdout.readline():
        raise RuntimeError(f"the daemon did not start (see {log})")
    return daemon


def _robot(run: str, log: Path, *network: str) -> subprocess.Popen[str]:
    """Start ``arcus sim`` with the network flags given (its log lines into ``log``)."""
    with log.open("w") as err:
        return subprocess.Popen(
            [*ARCUS, "sim", "--run", run, *network], stdout=subprocess.DEVNULL, stderr=err, text=True
        )


def _rss_mb(pid: int) -> float:
    """Resident memory of a process, MB (Linux /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def _rss_parts(pid: int) -> str:
    """A process's resident memory by kind (anonymous, file-backed, shared memory), MB (Linux /proc)."""
    fields = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines() if ":" in line)
    kinds = (("RssAnon", "anon"), ("RssFile", "file"), ("RssShmem", "shmem"))
    return ", ".join(f"{label} {int(fields.get(key, '0 kB').split()[0]) / 1024:.1f}" for key, label in kinds)


def _processes_naming(word: str) -> list[int]:
    """Pids of live processes whose command line holds ``word`` (to check that none is left; never to kill)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z" and word.encode() in argv:
            found.append(int(entry.name))
    return found


def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the live children of ``pid``."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out.append((int(entry.name), (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()))
        except (OSError, ValueError, IndexError):
            continue
    return out


async def _attached_mission(run_id: str, network: ZenohSettings, out_dir: Path) -> tuple[RunSummary, str]:
    """Run CP1's sample mission as the harness of the daemon ``network`` reaches; return its summary and
    ``"<outcome> <reached>/<tasks>"``."""
    spec = cp1.default_spec()
    summary = await run_mission(
        spec, cp1.default_map(), truth_of(spec), ArcusSettings(), run_id=run_id, out_dir=out_dir, attach=network
    )
    reached = sum(1 for t in summary.tasks if t["reached_at"] is not None)
    return summary, f"{summary.outcome} {reached}/{len(summary.tasks)}"


async def _until_sim_time(network: ZenohSettings, keys: Keys, sim_time: float, timeout: float = 120) -> float:
    """Return the robot's clock once it has passed ``sim_time``."""
    async with ZenohBus(keys, network) as bus, bus.subscribe(keys.key("sim", "clock")) as clock:
        async with asyncio.timeout(timeout):
            async for sample in clock:
                now = decode(Clock, sample.payload, sample.key).sim_time
                if now >= sim_time:
                    return now
    return 0.0


def _log_lines(path: Path) -> Iterator[dict[str, Any]]:
    for line in path.read_text(errors="replace").splitlines():
        with contextlib.suppress(ValueError):
            record = json.loads(line)
            if isinstance(record, dict):
                yield record


def _rejected_per_key(path: Path, events: tuple[str, ...]) -> tuple[Counter[str], Counter[str]]:
    """From a process's JSON log: rejections per key (the limiter's running count, last seen per stream) and
    inputs a component raised on per key."""
    last: dict[tuple[str, str], int] = {}
    failed: Counter[str] = Counter()
    for record in _log_lines(path):
        event = record.get("event")
        if event in events and isinstance(record.get("rejected"), int):
            stream = (str(record.get("key")), str(record.get("source")))
            last[stream] = max(last.get(stream, 0), record["rejected"])
        elif event in ("input_failed", "effect_failed"):
            failed[str(record.get("key", record.get("effect", "?")))] += 1
    rejected: Counter[str] = Counter()
    for (key, _), count in last.items():
        rejected[key] += count
    return rejected, failed


def _row(name: str, counts: tuple[int, int, int, int], note: str = "") -> None:
    sent, rejected, accepted, crashes = counts
    print(f"{name:<28} {sent:>6} {rejected:>8} {accepted:>8} {crashes:>7}  {note}")


def _header(title: str) -> None:
    print(f"\n{title}\n{'type':<28} {'sent':>6} {'rejected':>8} {'accepted':>8} {'crashes':>7}")


# --- fuzz ------------------------------------------------------------------------------------------------


def _would_start(payload: bytes) -> bool:
    """Whether a mission/start payload is a mission the daemon would start (it would end the one under way)."""
    try:
        request = decode(MissionStart, payload)
        spec = parse_spec(request.spec, "fuzz")
        spec.check_against(cp1.default_map(), "fuzz")
    except (InputError, Exception):  # whatever refuses it, the daemon refuses too
        return False
    return True


#: What each unanswered or failed query said, to print the first of each.
_ERRORS: dict[str, list[str]] = {}


async def _ask(bus: ZenohBus, key: str, payload: bytes, schema: str) -> str:
    """One fuzzed query: accepted (ok reply or a snapshot), rejected (a refusal), crash (error reply, no reply)."""
    try:
        sample = await bus.query_raw(key, payload, schema, 5.0)
    except BusError as exc:
        hang = "within" in str(exc) or "timeout" in str(exc).lower()  # zenoh may answer a timeout as an error
        _ERRORS.setdefault("hang" if hang else "crash", []).append(f"{key}: {exc}")
        return "hang" if hang else "crash"
    try:
        reply = json.loads(sample.payload)
    except ValueError:
        return "crash"
    return "accepted" if reply.get("ok", "model" in reply) else "rejected"


def fuzz(n: int, seed: int) -> bool:
    """The fuzz part; True when crashes and hangs are 0 and every mission ended at-goal."""
    from arcus.runtime.evaluation.fuzzing import INBOUND, draw, payloads

    print(f"\n== fuzz: {n} generated inputs per inbound type (seed {seed})")
    started = time.monotonic()
    drawn = {i.key: draw(payloads(i), n, seed) for i in INBOUND}
    print(f"generated {sum(len(v) for v in drawn.values())} inputs in {time.monotonic() - started:.0f} s")
    folder = Path(tempfile.mkdtemp(prefix="arcus-fuzz-"))
    endpoint, spare = free_endpoint(), free_endpoint()
    daemon = _daemon("fuzz", endpoint, folder / "daemon.log")
    robot = _robot("fuzz", folder / "robot.log", "--connect", endpoint)
    lone = _robot("fuzz-robot", folder / "lone-robot.log", "--listen", spare)
    outcomes: list[str] = []
    queries: dict[str, Counter[str]] = {}
    telemetry = [i for i in INBOUND if i.kind == "telemetry"]
    try:

        async def missions(stop: asyncio.Event) -> None:
            while not stop.is_set() or not outcomes:
                network = ZenohSettings(connect=[endpoint])
                outcomes.append((await _attached_mission("fuzz", network, folder / f"mission-{len(outcomes)}"))[1])

        async def send() -> None:
            keys, lone_keys = Keys("fuzz"), Keys("fuzz-robot")
            await _until_sim_time(ZenohSettings(connect=[endpoint]), keys, 5.0)  # the mission under way
            async with (
                ZenohBus(keys, ZenohSettings(connect=[endpoint])) as bus,
                ZenohBus(lone_keys, ZenohSettings(connect=[spare])) as robot_bus,  # the lone robot listens by now
                robot_bus.watch_alive(lone_keys.alive("robot_sim")) as lone_alive,
            ):
                async with asyncio.timeout(60):
                    async for change in lone_alive:
                        if change.alive:
                            break
                for inbound in telemetry:
                    key = keys.key(*inbound.key.split("/"))
                    for k, payload in enumerate(drawn[inbound.key]):
                        bus.publish_raw(key, payload, inbound.cls.SCHEMA)
                        if k % 20 == 19:
                            await asyncio.sleep(0.005)  # a stream, not one burst
                reset = next(i for i in INBOUND if i.key == "effect/reset")
                for inbound in (i for i in INBOUND if i.kind == "query"):
                    target, target_keys = (bus, keys) if inbound.taker == "daemon" else (robot_bus, lone_keys)
                    counts = queries.setdefault(inbound.key, Counter())
                    if inbound.taker == "robot":  # a placed robot, so graphs and perturbations get past not-ready
                        await robot_bus.query(lone_keys.key("effect", "reset"), reset.seed, 5.0)
                    for payload in drawn[inbound.key]:
                        if inbound.key == "mission/start" and _would_start(payload):
                            counts["skipped"] += 1  # a valid new mission replaces the one under way, by design
                            continue
                        key = target_keys.key(*inbound.key.split("/"))
                        counts[await _ask(target, key, payload, inbound.cls.SCHEMA)] += 1
                # no hang: the daemon and the lone robot still answer at once
                snapshot = await _ask(bus, keys.key("model", "snapshot"), b'{"sim_time": 0}', "arcus.SnapshotRequest")
                cancel = await _ask(robot_bus, lone_keys.key("effect", "cancel"), b'{"sim_time": 0}', "arcus.Cancel")
                queries.setdefault("after: snapshot, cancel", Counter())[f"{snapshot}, {cancel}"] += 1

        async def main() -> None:
            stop = asyncio.Event()
            mission_task = asyncio.create_task(missions(stop))
            try:
                await send()
            finally:
                stop.set()
            await mission_task

        asyncio.run(main())
        alive = daemon.poll() is None and robot.poll() is None and lone.poll() is None
    finally:
        stop_children(robot, lone, daemon)
    rejected, failed = _rejected_per_key(folder / "daemon.log", ("input_rejected", "inputs_rejected"))
    crashes = 0
    _header(f"over Zenoh (daemon and robot alive after: {alive}; logs in {folder})")
    for inbound in telemetry:
        key = Keys("fuzz").key(*inbound.key.split("/"))
        sent = len(drawn[inbound.key])
        crashes += failed[inbound.key] + failed[key]
        broke = failed[inbound.key] + failed[key]
        _row(inbound.key, (sent, rejected[key], sent - rejected[key], broke), "to the daemon")
    for key, counts in queries.items():
        if key.startswith("after"):
            continue
        bad = counts["crash"] + counts["hang"]
        crashes += bad
        sent = sum(counts.values()) - counts["skipped"]
        note = ("to the daemon" if key.startswith(("mission", "model")) else "to a lone robot") + (
            f"; {counts['skipped']} valid missions not sent" if counts["skipped"] else ""
        )
        note += f"; {counts['hang']} unanswered" if counts["hang"] else ""
        _row(key, (sent, counts["rejected"], counts["accepted"], bad), note)
    after = next(iter(queries.get("after: snapshot, cancel", Counter())), "")
    print(f"after the fuzz: snapshot {after.split(', ')[0]}, lone robot's cancel {after.split(', ')[-1]}")
    print(f"missions during the fuzz: {', '.join(outcomes)}")
    for kind, errors in _ERRORS.items():
        print(f"{len(errors)} {kind}: first {errors[0][:300]}")
    loop_crashes = _fuzz_loop(drawn, telemetry, n, seed)
    ok_missions = bool(outcomes) and all(
        o.startswith("at-goal") and o.split()[1].split("/")[0] == o.split("/")[-1] for o in outcomes
    )
    hung = after != "accepted, accepted"
    print(f"crashes {crashes + loop_crashes}, hangs {int(hung)}, every mission at-goal: {ok_missions}")
    return alive and crashes + loop_crashes == 0 and not hung and ok_missions


def _fuzz_loop(drawn: dict[str, list[bytes]], telemetry: list[Any], n: int, seed: int) -> int:
    """The telemetry again, signed as the robot's, into a mission under way in the loop (in process)."""
    from arcus.runtime.clock import ManualClock
    from arcus.runtime.evaluation.fuzzing import draw, payloads
    from arcus.runtime.loop.dataflow import build_loop
    from arcus.runtime.loop.flow import Offload, Query, run_flow

    def answer(request: Any) -> Any:
        if isinstance(request, Query):
            return EffectReply(sim_time=request.request.sim_time, ok=True)
        return request.work() if isinstance(request, Offload) else None

    _header("past the edge, signed as the robot's, into a mission under way (in process)")
    crashes = 0
    for inbound in telemetry:
        loop = build_loop(cp1.default_map(), ArcusSettings(), ManualClock())
        run_flow(loop.start(MissionStart(sim_time=0.0, spec=cp1.default_spec().to_json())), answer)
        counts: Counter[str] = Counter()
        for payload in draw(payloads(inbound, source="robot_sim"), n, seed + 1):
            try:
                message = decode(inbound.cls, payload, inbound.key)
            except InputError:
                counts["rejected"] += 1
                continue
            before = loop.consumed
            try:
                run_flow(loop.feed(inbound.key, message), answer)
            except Exception as exc:  # what the benchmark counts
                counts["crash"] += 1
                print(f"  crash on {inbound.key}: {type(exc).__name__}: {exc}")
                continue
            counts["accepted" if loop.consumed > before else "rejected"] += 1
        crashes += counts["crash"]
        tally = (sum(counts.values()), counts["rejected"], counts["accepted"], counts["crash"])
        _row(inbound.key, tally, "to the loop")
    return crashes


# --- forgery ---------------------------------------------------------------------------------------------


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
        (  # a forger sends any bytes: built past the model's own bound
            "sim_time 1e300 on gauge/ops",
            "gauge/ops",
            ModelOp.model_construct(**{**ModelOp(sim_time=1.0, operation=at_goal).__dict__, "sim_time": 1e300}),
        ),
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
            try:
                await bus.query(keys.key(*where.split("/")), message, 0.5)
                answered[(who, what)] = "ACCEPTED (answered)"
            except BusError:
                answered.setdefault((who, what), "refused (no answer)")
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), 0.5)


async def _mission(
    harness: ZenohSettings, forgers: list[tuple[str, ZenohSettings]], folder: Path, answered: dict[tuple[str, str], str]
) -> tuple[RunSummary, list[str]]:
    """Run CP1's sample mission as the harness while the forgers forge; also return the forgers the hub refused."""
    stop = asyncio.Event()
    refused: list[str] = []
    async with contextlib.AsyncExitStack() as stack:
        tasks = []
        for who, network in forgers:
            try:
                bus = await stack.enter_async_context(ZenohBus(Keys(RUN), network))
            except BusError:  # a password under another identity's name: the hub does not let it log in
                refused.append(who)
                continue
            tasks.append(asyncio.create_task(_forge(bus, who, answered, stop)))
        try:
            return (await _attached_mission(RUN, harness, folder))[0], refused
        finally:
            stop.set()
            for failed in await asyncio.gather(*tasks, return_exceptions=True):
                if isinstance(failed, Exception):
                    raise failed


def _as(credentials: RunCredentials, identity: str, endpoint: str) -> ZenohSettings:
    """A session logging in as ``identity`` with the one password ``credentials`` (one member's file) holds."""
    (password,) = credentials.passwords.values()
    forged = RunCredentials(credentials.run_id, credentials.robot, {identity: password})
    return member_settings(forged, identity, [endpoint], join_timeout_s=3.0)


def _tls_as(credentials: RunCredentials, identity: str, endpoint: str) -> ZenohSettings:
    """A TLS session claiming ``identity`` with the one certificate ``credentials`` (one member's bundle) holds: the
    hub knows it by the certificate's common name, whatever it claims."""
    ((held, certificate),) = credentials.certificates.items()
    forged = RunCredentials(
        credentials.run_id,
        credentials.robot,
        {identity: credentials.password(held)},
        credentials.authority,
        {identity: certificate},
    )
    return member_settings(forged, identity, [endpoint], join_timeout_s=3.0)


def forgery(open_run: bool, tls: bool = False, daemon_netns: str | None = None, daemon_host: str = "") -> bool:
    """The forgery part; with ``tls`` over mutual TLS, with ``daemon_netns`` the daemon in that network namespace at
    ``daemon_host`` (this process, the robot, the harness and the forgers in another: ``--netns``)."""
    print("\n== forgery: the issue's forged messages from outside the run and with each command's own file")
    folder = Path(tempfile.mkdtemp(prefix="arcus-forgery-"))
    endpoint = free_endpoint()
    if tls:
        endpoint = f"tls/{daemon_host}:7447" if daemon_netns else endpoint.replace("tcp/", "tls/")
        print(
            f"   over mutual TLS on {endpoint}" + (f", the daemon in namespace {daemon_netns}" if daemon_netns else "")
        )
    keys = Keys(RUN)
    credentials_dir = folder / "run.credentials"  # the daemon makes it: one file per member
    member = {i: credentials_dir / f"{i}.credentials" for i in ("robot", "harness", "perturber")}
    secure = [] if open_run else ["--credentials", str(member["robot"])]
    daemon = _daemon(RUN, endpoint, folder / "daemon.log", None if open_run else credentials_dir, daemon_netns)
    robot: subprocess.Popen[str] | None = None
    answered: dict[tuple[str, str], str] = {}
    try:
        robot = _robot(RUN, folder / "robot.log", "--connect", endpoint, *secure)
        forgers: list[tuple[str, ZenohSettings]] = [("outsider", ZenohSettings(connect=[endpoint]))]
        harness = ZenohSettings(connect=[endpoint])
        if tls:  # an outsider cannot even offer a TLS session without a certificate: it holds another run's CA's
            harness = member_settings(RunCredentials.read(member["harness"]), "harness", [endpoint])
            perturber = RunCredentials.read(member["perturber"])
            robot_file = RunCredentials.read(member["robot"])
            other = RunCredentials.new(keys).with_authority(lifetime_s=3600, hub_hosts=[])  # same run id, its own CA
            forgers = [
                ("another-runs-ca-as-robot", member_settings(other, "robot", [endpoint], join_timeout_s=3.0)),
                ("perturber", member_settings(perturber, "perturber", [endpoint])),  # what arcus perturb holds
                ("perturber-cert-as-daemon", _tls_as(perturber, "daemon", endpoint)),
                ("perturber-cert-as-robot", _tls_as(perturber, "robot", endpoint)),
                ("robot-cert-as-daemon", _tls_as(robot_file, "daemon", endpoint)),
            ]
        elif not open_run:
            harness = member_settings(RunCredentials.read(member["harness"]), "harness", [endpoint])
            perturber = RunCredentials.read(member["perturber"])
            robot_file = RunCredentials.read(member["robot"])
            forgers += [
                ("perturber", member_settings(perturber, "perturber", [endpoint])),  # what arcus perturb holds
                ("perturber-file-as-daemon", _as(perturber, "daemon", endpoint)),  # issue 22, finding 1
                ("perturber-file-as-robot", _as(perturber, "robot", endpoint)),
                ("robot-file-as-daemon", _as(robot_file, "daemon", endpoint)),
            ]
        summary, refused = asyncio.run(_mission(harness, forgers, folder, answered))
    finally:
        stop_children(robot, daemon)
    recorded = read_recording(summary.recording).messages
    forged_in_recording: Callable[[str, str], int] = lambda key, who: sum(  # noqa: E731 - one short counter
        1
        for m in recorded
        if m.topic == keys.key(*key.split("/")) and json.loads(m.data).get("source") == f"{FORGER}-{who}"
    )
    accepted = 0
    print(f"\n{'sender':<25} {'forgery':<40} result")
    for who, _network in forgers:
        if who in refused:
            print(f"{who:<25} {'(every forgery)':<40} refused: the hub did not let it log in")
            continue
        for what, where, _message in _forged_samples():
            n = forged_in_recording(where, who)
            if tls and who.startswith("robot-cert") and where.startswith("sim/"):
                # Over TLS a session is the identity of its certificate, whatever it claims: this is the robot.
                print(
                    f"{who:<25} {what:<40} {'delivered: its own key (the robot, by certificate)' if n else 'dropped'}"
                )
                continue
            accepted += n > 0
            print(f"{who:<25} {what:<40} {'ACCEPTED (recorded)' if n else 'dropped (never delivered)'}")
        for what, _where, _message in _forged_queries():
            if (who, what) in answered:
                accepted += answered[(who, what)].startswith("ACCEPTED")
                print(f"{who:<25} {what:<40} {answered[(who, what)]}")
    reached = sum(1 for t in summary.tasks if t["reached_at"] is not None)
    print(f"\nmission    {summary.outcome}, {reached}/{len(summary.tasks)} tasks, {summary.sim_seconds:.0f} sim s")
    print(
        f"accepted   {accepted} forgeries ({'open run' if open_run else 'secured run'}); logins refused {len(refused)}"
    )
    return accepted == 0 and summary.outcome == "at-goal" and reached == len(summary.tasks)


# --- kills -----------------------------------------------------------------------------------------------


def _recording_state(path: Path) -> str:
    if not path.exists():
        return "no file yet"
    try:
        recording = read_recording(path)
    except RecordingError as exc:
        return f"UNREADABLE ({exc})"
    return f"{'finished' if recording.complete else 'cut, readable'} ({len(recording.messages)} messages)"


def _left(word: str, within_s: float = 10.0) -> list[int]:
    deadline = time.monotonic() + within_s
    while True:
        left = _processes_naming(word)
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.2)


def kills(count: int, seed: int) -> bool:
    """The kills part; True when every recording reads back, no process is left, and every run killed under it
    ended other-outcome with a finished recording."""
    rng = random.Random(seed)
    folder = Path(tempfile.mkdtemp(prefix="arcus-kills-"))
    ok = True
    print(f"\n== kills: {count} of each (seed {seed}; recordings in {folder})")
    print("\nSIGKILL of arcus run at a random moment")
    for i in range(count):
        run_id = f"kill-run-{i}"
        run = subprocess.Popen(
            [*ARCUS, "run", "--out", str(folder), "--run-id", run_id],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        moment = rng.uniform(2.0, 30.0)
        time.sleep(moment)  # a wall-clock moment: what a user's kill is
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
        left = _left(run_id)
        state = _recording_state(folder / f"{run_id}.mcap")
        good = not left and not state.startswith("UNREADABLE")
        ok &= good
        print(f"  {i + 1:>2}. killed after {moment:4.1f} s: recording {state}; processes left: {left or 'none'}")
        for pid in left:  # ours (the run's robot): do not leave it behind
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    print("\nSIGKILL of the robot process under arcus run")
    for i in range(count):
        run_id = f"kill-robot-{i}"
        run = subprocess.Popen(
            [*ARCUS, "run", "--out", str(folder), "--run-id", run_id, "--json"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        deadline = time.monotonic() + 120
        robot = None
        run_log = folder / f"{run_id}.log"  # the run's own log lines, one flushed line each
        while time.monotonic() < deadline and run.poll() is None:  # kill during the mission, not its start-up
            robot = next((pid for pid, argv in _children(run.pid) if "robot_sim" in argv), None)
            if robot is not None and run_log.exists() and b"mission_started" in run_log.read_bytes():
                break
            time.sleep(0.1)
        moment = rng.uniform(0.5, 10.0)
        time.sleep(moment)
        if robot is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(robot, signal.SIGKILL)
        try:
            stdout, _ = run.communicate(timeout=60)
            summary = json.loads(stdout) if stdout.strip() else {}
        except (subprocess.TimeoutExpired, ValueError):
            run.kill()
            run.wait()
            summary = {}
        state = _recording_state(folder / f"{run_id}.mcap")
        outcome = summary.get("outcome", f"no summary (exit {run.returncode})")
        good = outcome == "other-outcome" and state.startswith("finished")
        ok &= good
        print(f"  {i + 1:>2}. robot killed {moment:4.1f} s in: {outcome} ({summary.get('reason', '')}); {state}")
    print("\nSIGKILL of a secured daemon under arcus run --attach")
    for i in range(count):
        run_id = f"kill-daemon-{i}"
        endpoint = free_endpoint()
        credentials = folder / f"{run_id}.credentials"  # the daemon's folder: one file per member
        daemon = _daemon(run_id, endpoint, folder / f"{run_id}.daemon.log", credentials)
        robot_process = _robot(
            run_id,
            folder / f"{run_id}.robot.log",
            "--connect",
            endpoint,
            "--credentials",
            str(credentials / "robot.credentials"),
        )
        run = subprocess.Popen(
            [
                *ARCUS,
                "run",
                "--attach",
                run_id,
                "--connect",
                endpoint,
                "--credentials",
                str(credentials / "harness.credentials"),
                "--out",
                str(folder),
                "--json",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        moment = rng.uniform(2.0, 200.0)
        try:
            watcher = member_settings(
                RunCredentials.read(credentials / "perturber.credentials"), "perturber", [endpoint]
            )
            seen = asyncio.run(_until_sim_time(watcher, Keys(run_id), moment))
            os.kill(daemon.pid, signal.SIGKILL)
            killed = time.monotonic()
            stdout, _ = run.communicate(timeout=60)
            took = time.monotonic() - killed
            summary = json.loads(stdout) if stdout.strip() else {}
        except (subprocess.TimeoutExpired, ValueError, TimeoutError) as exc:
            run.kill()
            run.wait()
            summary, seen, took = {"outcome": f"FAILED: {type(exc).__name__}"}, 0.0, 0.0
        finally:
            stop_children(run, robot_process, daemon)
        state = _recording_state(folder / f"{run_id}.mcap")
        good = summary.get("outcome") == "other-outcome" and state.startswith("finished")
        ok &= good
        print(f"  {i + 1:>2}. daemon killed at sim {seen:5.1f} s: {summary.get('outcome')} {took:.1f} s later; {state}")
    return ok


# --- soak ------------------------------------------------------------------------------------------------


def soak(missions: int) -> bool:
    """The soak part; True when every mission ended at-goal and the daemon's memory held within 10 %."""
    print(f"\n== soak: {missions} missions back to back on one daemon")
    folder = Path(tempfile.mkdtemp(prefix="arcus-soak-"))
    endpoint = free_endpoint()
    daemon = _daemon("soak", endpoint, folder / "daemon.log")
    robot = _robot("soak", folder / "robot.log", "--connect", endpoint)
    targets = len(cp1.default_spec().targets)
    outcomes: Counter[str] = Counter()
    rss: list[float] = []
    parts: list[str] = []
    started = time.monotonic()
    try:
        for i in range(missions):
            network = ZenohSettings(connect=[endpoint])
            summary, outcome = asyncio.run(_attached_mission("soak", network, folder / f"mission-{i}"))
            outcomes[outcome] += 1
            rss.append(_rss_mb(daemon.pid))
            parts.append(_rss_parts(daemon.pid))
            with contextlib.suppress(OSError):
                for old in (folder / f"mission-{i}").iterdir():  # keep the disk small: only the count matters
                    old.unlink()
            if i <= 1 or (i + 1) % 10 == 0 or i == missions - 1:
                print(
                    f"  mission {i + 1:>3}: {summary.outcome}, daemon RSS {rss[-1]:.1f} MB ({parts[-1]}), robot "
                    f"{_rss_mb(robot.pid):.1f} MB, {time.monotonic() - started:.0f} s so far"
                )
    finally:
        stop_children(robot, daemon)
    growth = (rss[-1] - rss[0]) / rss[0] if rss and rss[0] else 0.0
    all_at_goal = outcomes.get(f"at-goal {targets}/{targets}", 0) == missions
    print(
        f"outcomes {dict(outcomes)}; daemon RSS after the first {rss[0]:.1f} MB, at the end {rss[-1]:.1f} MB "
        f"({growth:+.1%}); {time.monotonic() - started:.0f} s"
    )
    if len(rss) > 2:
        print(f"daemon RSS after the second {rss[1]:.1f} MB, at the end {(rss[-1] - rss[1]) / rss[1]:+.1%} from there")
        print(f"daemon RSS per mission, MB: {' '.join(f'{r:.1f}' for r in rss)}")
    return all_at_goal and abs(growth) <= 0.10


# --- issue 22: torn campaign row, connection flood, bit flips ---------------------------------------------


def torn() -> bool:
    """A campaign row torn mid-write, then two resumes: said once, its pair run again once, the file readable."""
    print("\n== torn: a results.jsonl row cut mid-write, resumed twice")
    folder = Path(tempfile.mkdtemp(prefix="arcus-torn-"))
    specs, out = folder / "specs", folder / "results"
    specs.mkdir()
    for name, targets in (("T1", ["l2"]), ("T2", ["l4"])):
        body = {"test_configuration": {"level": "a", "start-loc": "l1", "target-locs": targets}, "perturbation": {}}
        (specs / f"{name}_a.json").write_text(json.dumps(body))

    def campaign() -> subprocess.CompletedProcess[str]:
        command = [*ARCUS, "harness", "run", str(specs), "--levels", "a", "--jobs", "1", "-o", str(out)]
        return subprocess.run(command, capture_output=True, text=True, timeout=900, check=False)

    first = campaign()
    results = out / "results.jsonl"
    rows = results.read_text().splitlines()
    results.write_text("\n".join(rows[:-1]) + "\n" + rows[-1][: len(rows[-1]) // 2])  # the kill mid-write
    second = campaign()
    third = campaign()
    report = subprocess.run(
        [*ARCUS, "harness", "report", str(out), "-o", str(folder / "report.html")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    final = [json.loads(line) for line in results.read_text().splitlines()]
    said = [line for line in second.stderr.splitlines() if "cut short" in line]
    ran_again = second.stdout.count("at-goal")
    print(f"first run      exit {first.returncode}, {len(rows)} rows")
    print(f"torn           the last row cut at half its length ({len(rows[-1]) // 2} of {len(rows[-1])} bytes)")
    print(f"first resume   exit {second.returncode}; pairs run: {ran_again}; said: {said[0] if said else 'NOTHING'}")
    print(f"second resume  exit {third.returncode}; pairs run: {third.stdout.count('at-goal')}")
    print(f"report         exit {report.returncode}; rows now {len(final)} ({sorted(r['test'] for r in final)})")
    print(f"set aside      {(out / 'results.torn').read_text().strip()[:60]!r}...")
    return (
        first.returncode == second.returncode == third.returncode == report.returncode == 0
        and len(said) == 1
        and ran_again >= 1
        and sorted(r["test"] for r in final) == ["T1", "T2"]
    )


_ATTACKER = """
import resource, socket, sys, time
soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
port, count = int(sys.argv[1]), int(sys.argv[2])
held, failed = [], 0
for i in range(count):
    try:
        held.append(socket.create_connection(("127.0.0.1", port), timeout=10))
    except OSError:
        failed += 1
    if i % 1000 == 999:
        print(f"opened {len(held)} failed {failed}", flush=True)
print(f"opened {len(held)} failed {failed}", flush=True)
sys.stdin.read()  # hold every socket until told to go
closed = 0
for s in held:
    s.setblocking(False)
    try:
        closed += s.recv(1) == b""
    except BlockingIOError:
        pass
    except OSError:
        closed += 1
print(f"closed-by-server {closed}", flush=True)
"""


def flood(sockets: int) -> bool:
    """``sockets`` idle connections against ``arcus serve-cp1`` during CP1's sample mission: /done still arrives."""
    import threading
    from http.server import BaseHTTPRequestHandler, HTTPServer

    print(f"\n== flood: {sockets:,} idle sockets against arcus serve-cp1 during CP1's sample mission")
    folder = Path(tempfile.mkdtemp(prefix="arcus-flood-"))
    received: list[dict[str, Any]] = []
    arrived = threading.Condition()
    spec = cp1.default_spec()
    config = {"level": "a", "start-loc": spec.start, "target-locs": list(spec.targets)}

    class Harness(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            pass

        def do_POST(self) -> None:
            length = int(self.headers.get("Content-Length") or 0)
            body = json.loads(self.rfile.read(length)) if length else {}
            with arrived:
                received.append({"path": self.path, **body})
                arrived.notify_all()
            data = json.dumps(config if self.path == "/ready" else {"ack": True}).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    def wait_for(what: Callable[[dict[str, Any]], bool], timeout: float = 600) -> dict[str, Any] | None:
        deadline = time.monotonic() + timeout
        with arrived:
            while True:
                found = next((r for r in received if what(r)), None)
                if found is not None or time.monotonic() > deadline:
                    return found
                arrived.wait(1.0)

    server = HTTPServer(("127.0.0.1", 0), Harness)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    with socket_free() as port:
        pass
    log = folder / "serve.log"
    command = [*ARCUS, "serve-cp1", "--th", f"http://127.0.0.1:{server.server_address[1]}", "--port", str(port)]
    with log.open("wb") as out:
        adapter = subprocess.Popen(
            [*command, "--out", str(folder / "runs"), "--rtf", "10"], stdout=out, stderr=subprocess.STDOUT
        )
    attackers: list[subprocess.Popen[str]] = []
    fds: list[int] = []
    try:
        if wait_for(lambda r: r.get("status") == "live", 120) is None:
            print("the adapter never said live")
            return False
        per = 5000
        for i in range(0, sockets, per):
            attackers.append(
                subprocess.Popen(
                    [sys.executable, "-c", _ATTACKER, str(port), str(min(per, sockets - i))],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    text=True,
                )
            )
        time.sleep(1.0)  # the flood under way
        fds.append(len(os.listdir(f"/proc/{adapter.pid}/fd")))
        import httpx

        def ask(method: str, path: str) -> int:
            """One request on a connection of its own, as RoboTest's harness makes them (requests, no session)."""
            try:
                return httpx.request(method, f"http://127.0.0.1:{port}{path}", timeout=30).status_code
            except httpx.HTTPError:
                return 0

        started = ask("POST", "/start")
        observed = sum(ask("GET", "/observe") == 200 for _ in range(5))
        deadline = time.monotonic() + 300
        while (
            started == 200
            and wait_for(lambda r: r["path"] in ("/done", "/error"), 1.0) is None
            and adapter.poll() is None
            and time.monotonic() < deadline
        ):
            fds.append(len(os.listdir(f"/proc/{adapter.pid}/fd")))
        done = wait_for(lambda r: r["path"] in ("/done", "/error"), 60 if started == 200 else 0)
        code = adapter.wait(120) if done is not None else -1
    finally:
        opened = closed = 0
        for attacker in attackers:
            with contextlib.suppress(subprocess.TimeoutExpired, OSError, ValueError):
                output, _ = attacker.communicate(input="", timeout=120)  # closes its stdin: it counts, then goes
                lines = output.splitlines()
                opened += int(next((ln.split()[1] for ln in reversed(lines) if ln.startswith("opened")), "0"))
                closed += int(next((ln.split()[1] for ln in lines if ln.startswith("closed-by-server")), "0"))
        stop_children(adapter, *attackers)
        server.shutdown()
    statuses = [r["status"] for r in received if r["path"] == "/status"]
    output = log.read_text()
    print(f"sockets        {opened:,} opened by the attackers; {closed:,} of them closed by the adapter")
    print(f"adapter fds    at most {max(fds) if fds else 0} open during the flood")
    print(f"/start         HTTP {started}; /observe 200 {observed} of 5 during the flood")
    print(
        f"harness got    {len(statuses)} statuses ({', '.join(sorted(set(statuses)))}), "
        f"then {done['path'] if done else 'NOTHING'}"
    )
    if done and done["path"] == "/done":
        print(f"/done          {done['outcome']}, {len(done['tasks-finished'])} tasks, sim {done['sim-time']} s")
    print(
        f"adapter        exit {code}, {len(output.splitlines())} lines of output, "
        f"tracebacks {output.count('Traceback')}"
    )
    return (
        done is not None
        and done["path"] == "/done"
        and done["outcome"] == "at-goal"
        and code == 0
        and "Traceback" not in output
        and opened >= sockets * 0.9
    )


@contextlib.contextmanager
def socket_free() -> Iterator[int]:
    """A free port on 127.0.0.1."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
    yield port


def bitflip(flips: int, seed: int, golden: Path) -> bool:
    """``flips`` single-bit flips of a golden recording, each through info and regress (and a sample through replay
    and rerun), in process: every flip caught (exit 4 with a damage note) or harmless (exit 0), none crashing, none
    called a decision difference without a note."""
    import io

    from arcus.runtime.cli.main import main as arcus

    print(f"\n== bitflip: {flips:,} single-bit flips of {golden.name}, each through info and regress")
    original = golden.read_bytes()
    rng = random.Random(seed)
    folder = Path(tempfile.mkdtemp(prefix="arcus-bitflip-"))
    flipped = folder / "flipped.mcap"
    outcomes: Counter[tuple[str, str]] = Counter()
    bad: list[str] = []
    started = time.monotonic()

    def run(*argv: str) -> tuple[int | str, str]:
        said = io.StringIO()
        try:
            with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
                code: int | str = arcus([*argv])
        except BaseException as exc:  # a crash is what is being counted
            code = f"crash {type(exc).__name__}"
        return code, said.getvalue()

    replay_every, rerun_at = max(1, flips // 20), set(rng.sample(range(flips), min(3, flips)))
    for i in range(flips):
        data = bytearray(original)
        at = rng.randrange(len(data))
        data[at] ^= 1 << rng.randrange(8)
        flipped.write_bytes(bytes(data))
        commands: list[tuple[str, ...]] = [("info",), ("regress",)]
        if i % replay_every == 0:
            commands.append(("replay", "--rate", "0", "--until", "0.5"))
        if i in rerun_at:
            commands.append(("rerun", "--out", str(folder / "runs")))
        for argv in commands:
            code, said = run(argv[0], str(flipped), *argv[1:])
            noted = "is damaged" in said or "damage" in said.lower()
            if isinstance(code, str) or "Traceback" in said:
                verdict = "CRASH"
            elif code == 3 and not noted:
                verdict = "DIFFERS, NO NOTE"
            elif code == 3:
                verdict = "differs, with the unchecked-metadata note"
            elif code == 4 and noted:
                verdict = "caught (exit 4, where)"
            elif code == 0:
                verdict = "harmless (exit 0)"
            elif code == 2:
                verdict = "refused (exit 2, one line)"
            else:
                verdict = f"exit {code}"
            outcomes[(argv[0], verdict)] += 1
            if verdict in ("CRASH", "DIFFERS, NO NOTE") or verdict.startswith("exit"):
                bad.append(f"byte {at}: {argv[0]} {verdict}: {said.strip().splitlines()[-1:]}")
    print(f"\n{'command':<8} {'result':<45} flips")
    for (command, verdict), count in sorted(outcomes.items()):
        print(f"{command:<8} {verdict:<45} {count}")
    for line in bad[:10]:
        print(f"  {line}")
    print(f"{flips} flips in {time.monotonic() - started:.0f} s; crashes and unnoted differences: {len(bad)}")
    return not bad


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--parts",
        default="fuzz,forgery,kills,soak,torn,flood,bitflip",
        help="comma-separated: fuzz,forgery,kills,soak,torn,flood,bitflip",
    )
    parser.add_argument("--sockets", type=int, default=20000, help="flood: idle sockets (default 20,000)")
    parser.add_argument(
        "--flips", type=int, help="bitflip: single-bit flips (default 1,000 with --full, 200 otherwise)"
    )
    parser.add_argument(
        "--golden",
        default=str(Path(__file__).resolve().parents[1] / "tests" / "golden" / "a_default.mcap"),
        help="bitflip: the recording to flip bits of (default tests/golden/a_default.mcap)",
    )
    parser.add_argument(
        "--full", action="store_true", help="the issue's sizes: 1,000 inputs per type, 10 kills, 50 missions"
    )
    parser.add_argument("--fuzz", type=int, help="inputs per type (default 1,000 with --full, 60 otherwise)")
    parser.add_argument("--kills", type=int, help="kills of each kind (default 10 with --full, 3 otherwise)")
    parser.add_argument("--missions", type=int, help="soak missions (default 50 with --full, 5 otherwise)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fuzz and of the kill moments")
    parser.add_argument("--open", action="store_true", help="forgery: run unsecured, to show what it did before")
    parser.add_argument("--tls", action="store_true", help="forgery: the run's links over mutual TLS")
    parser.add_argument(
        "--netns",
        action="store_true",
        help="forgery over TLS between two network namespaces: the daemon on one, this process, the robot, the "
        "harness and the forgers on the other (root, ip)",
    )
    parser.add_argument("--daemon-netns", help=argparse.SUPPRESS)
    parser.add_argument("--daemon-host", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.netns:
        from arcus.runtime.bus.netns import two_hosts, unavailable

        why = unavailable()
        if why is not None:
            parser.error(f"--netns: {why}")
        with two_hosts("arcus-f") as hosts:  # this script again, on host b, its daemon on host a
            again = [sys.executable, __file__, "--parts", "forgery", "--tls", "--daemon-netns", hosts.a]
            return subprocess.run([*hosts.run("b", again), "--daemon-host", hosts.address_a], check=False).returncode
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)  # this process's own warnings (refused inputs in the loop part) stay off the table
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = sorted(set(parts) - {"fuzz", "forgery", "kills", "soak", "torn", "flood", "bitflip"})
    if unknown:
        parser.error(f"--parts: unknown {', '.join(unknown)}")
    results: dict[str, bool] = {}
    for part in parts:
        started = time.monotonic()
        if part == "fuzz":
            results[part] = fuzz(args.fuzz or (1000 if args.full else 60), args.seed)
        elif part == "forgery":
            results[part] = forgery(args.open, args.tls, args.daemon_netns, args.daemon_host)
        elif part == "kills":
            results[part] = kills(args.kills or (10 if args.full else 3), args.seed)
        elif part == "torn":
            results[part] = torn()
        elif part == "flood":
            results[part] = flood(args.sockets)
        elif part == "bitflip":
            results[part] = bitflip(args.flips or (1000 if args.full else 200), args.seed, Path(args.golden))
        else:
            results[part] = soak(args.missions or (50 if args.full else 5))
        print(f"[{part}: {'met' if results[part] else 'NOT MET'}, {time.monotonic() - started:.0f} s]")
    print("\n" + ", ".join(f"{p} {'met' if ok else 'NOT MET'}" for p, ok in results.items()))
    return 0 if all(results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
