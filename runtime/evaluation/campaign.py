"""``arcus harness run``: every (test, level) of a spec directory as a headless lockstep run, on a Dask cluster.

One code path for one machine and for many: the pairs are Dask tasks, on a local cluster of ``--jobs`` worker
processes (one thread each: one mission per worker at a time) by default, or on a running scheduler
(``--scheduler tcp://HOST:8786``). A task gets the spec's bytes (not its path) and returns the result row and the
recording's bytes, so a remote worker needs Arcus installed and nothing else; the recordings land in the client's
``results/recordings/``. Each run's robot runs in the worker's own process on the run's hub session (``--robot
in-process``, the default: a run keeps one core busy, so two workers use two) or in a robot process of its own
(``--robot process``); the rows are the same (``runtime/cli/robot_process.py``). Each finished pair's row is appended
to ``results.jsonl`` at once, so an interrupted campaign loses nothing it finished and a second ``run`` skips it.

Levels: RoboTest's a-d, each run with the spec's level replaced, and ``o``: level c given the true Pareto front
(what perfect learning would give). The same perturbations land at the same sim times in b, c, d and o, since every
run steps in lockstep and the driver decides on the model alone.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import faulthandler
import json
import signal
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.campaign_bound import (
    ALLOWED_FAILURES,
    RUN_TIMEOUT_S,
    TRIES,
    RunBound,
    hung_folder,
    hung_reports,
    report_name,
)
from arcus.runtime.evaluation.campaign_measures import BatteryMeter, kind_and_severity, power_class
from arcus.runtime.evaluation.campaign_plan import Pair, discover, open_results, plan_campaign
from arcus.runtime.evaluation.campaign_progress import CampaignCounts
from arcus.runtime.evaluation.results import ResultRow, append_row, resume_rows

__all__ = ["BatteryMeter", "Pair", "discover", "plan_campaign", "run_campaign", "run_pair"]

#: How long to wait for ``--scheduler`` to answer.
SCHEDULER_TIMEOUT_S = 10.0


# --- one pair, on a worker ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Learned:
    """What a level learns, computed once per campaign for every pair of the same :func:`learning_key_of`: the level
    inputs of level d (the learned front and its measurements), or of level o (the true front)."""

    key: str
    inputs: Any  # arcus.runtime.harness.levels.LevelInputs


def _pair_spec(pair: Pair) -> Any:
    """The pair's spec at the level it runs (o runs as c). Raises InputError as the run would."""
    from arcus.runtime.domain.spec import parse_spec

    try:
        data = json.loads(pair.spec_bytes)
    except ValueError as exc:
        raise InputError(pair.spec_name, "", f"not JSON: {exc}") from None
    spec = parse_spec(data, pair.spec_name)
    return dataclasses.replace(spec, level="c" if pair.level == "o" else pair.level)


def learning_key_of(pair: Pair, seed: int) -> str:
    """The content key of what ``pair`` learns (``arcus.runtime.harness.levels.learning_key``), ``""`` when it learns
    nothing or its spec is bad (the run itself then says why, as an error row)."""
    from arcus.runtime.harness.levels import learning_key

    try:
        return learning_key(_pair_spec(pair), seed, pair.spec_name, oracle=pair.level == "o")
    except InputError:
        return ""


def learn_for(pair: Pair, seed: int, key: str, *, hung: str, bound_s: float = RUN_TIMEOUT_S) -> Learned | None:
    """Learn what ``pair`` (and every pair of the same ``key``) is given: a Dask task of its own, run once per key,
    under the runs' bound (``hung`` and ``bound_s`` as :func:`run_pair`'s).

    None when it cannot (a bad budget, say; past its bound ``TRIES`` times): each run then learns itself, and its row
    says why, as without sharing.
    """
    name = ("learning", key[:16])
    if len(hung_reports(Path(hung), *name)) >= TRIES:
        return None
    try:
        with RunBound(bound_s, " ".join(name), Path(hung), report_name(*name)):
            given = _learn(pair, seed)
    except Exception:  # the pair's own run meets the same fault and reports it as its row
        return None
    return Learned(key, given)


def _learn(pair: Pair, seed: int) -> Any:
    from arcus.runtime.harness.levels import level_inputs

    spec = _pair_spec(pair)
    spec.check_budget(pair.spec_name)
    oracle = pair.level == "o"
    # Levels c and d learn the same front; d's inputs also hold the measurements, so one learning serves both.
    return level_inputs(spec if oracle else dataclasses.replace(spec, level="d"), seed, pair.spec_name, oracle=oracle)


def run_pair(
    pair: Pair,
    seed: int,
    settings_json: str,
    learned: Learned | None = None,
    *,
    robot: str = "in-process",
    hung: str,
    bound_s: float = RUN_TIMEOUT_S,
) -> dict[str, Any]:
    """Run one pair to its end; return ``{"row": ..., "recording": bytes | None}``. Never raises for a bad spec
    or a broken run: those are error rows (the campaign goes on).

    ``learned`` is the campaign's shared learning for this pair's :func:`learning_key_of` (None: learn here).
    ``robot`` is where the run's robot runs (``arcus.runtime.cli.app.RobotPlacement``; a robot process of its own is
    started from a spare, the worker's next run's robot left waiting). A run that takes more than ``bound_s`` wall
    seconds ends this worker's process, after writing every thread's stack in the folder ``hung``
    (:class:`arcus.runtime.evaluation.campaign_bound.RunBound`); one that finds ``TRIES`` of its stack files there
    already is an error row at once.
    """
    with contextlib.suppress(OSError, ValueError, RuntimeError):  # kill -USR1 WORKER: its stacks on stderr, as arcus's
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    base = _base(pair, seed)
    wall_start = time.monotonic()
    tried = hung_reports(Path(hung), pair.test, pair.level)
    if len(tried) >= TRIES:
        return _hung_row(pair, seed, tried, bound_s)
    try:
        with RunBound(bound_s, f"{pair.test} {pair.level}", Path(hung), report_name(pair.test, pair.level)) as bound:
            return _run_pair(pair, seed, settings_json, base, wall_start, learned=learned, robot=robot, bound=bound)
    except InputError as exc:
        row = ResultRow(**base, status="error", error=str(exc), wall_seconds=time.monotonic() - wall_start)
    except Exception as exc:  # the run itself broke: reported apart, never a verdict
        row = ResultRow(
            **base,
            status="error",
            error=f"the run broke: {type(exc).__name__}: {exc}",
            wall_seconds=time.monotonic() - wall_start,
        )
    return {"row": row.model_dump(), "recording": None}


def _run_pair(
    pair: Pair,
    seed: int,
    settings_json: str,
    base: dict[str, Any],
    wall_start: float,
    *,
    learned: Learned | None,
    robot: str,
    bound: RunBound,
) -> dict[str, Any]:
    from arcus.runtime.domain import cp1
    from arcus.runtime.harness.driver import schedule_of
    from arcus.runtime.settings import ArcusSettings

    source = pair.spec_name
    spec = _pair_spec(pair)
    spec.check_budget(source)
    env = cp1.default_map()
    spec.check_against(env, source)
    schedule_of(spec, source)
    base |= _spec_fields(spec)  # an error row from here on says what the spec was
    learning_began = time.monotonic()
    key, given = _given(spec, seed, source, oracle=pair.level == "o", learned=learned)
    learning_wall = time.monotonic() - learning_began
    settings = ArcusSettings.model_validate_json(settings_json)
    settings = settings.model_copy(update={"timing": settings.timing.model_copy(update={"mode": "lockstep"})})

    from arcus.runtime.cli.app import run_at_level
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    meter = BatteryMeter()
    with tempfile.TemporaryDirectory(prefix="arcus-campaign-") as tmp:

        async def mission() -> Any:
            watch = asyncio.create_task(bound.watch_tasks())  # what is awaited, should the run pass its bound
            try:
                return await run_at_level(
                    spec,
                    env,
                    given,
                    settings,
                    out_dir=tmp,
                    seed=seed,
                    observers=[meter],
                    metadata={"learning_key": key, "learning": _learning_note(key, learned)} if key else None,
                    robot="in-process" if robot == "in-process" else "spare",
                )
            finally:
                watch.cancel()

        summary = asyncio.run(mission())
        recording = Path(summary.recording).read_bytes()
    wall = time.monotonic() - wall_start
    row = _ok_row(base, summary, meter, pair, wall=wall, key=key, learning_wall=learning_wall)
    return {"row": row.model_dump(), "recording": recording}


def _spec_fields(spec: Any) -> dict[str, Any]:
    """The row's fields that describe the spec: its budget, power model, perturbations and tasks."""
    kind, severity = kind_and_severity(spec.perturbation)
    return {
        "budget": spec.discharge_budget,
        "power_model": spec.power_model if isinstance(spec.power_model, int) else -1,
        "power_class": power_class(spec.power_model),
        "perturbation_kind": kind,
        "severity": severity,
        "tasks_total": len(spec.targets),
    }


def _given(spec: Any, seed: int, source: str, *, oracle: bool, learned: Learned | None) -> tuple[str, Any]:
    """The run's learning key and level inputs: the campaign's shared learning when it is of this key, else learned
    here."""
    from arcus.runtime.harness.levels import learning_key, level_inputs

    key = learning_key(spec, seed, source, oracle=oracle)
    if learned is not None and learned.key == key:  # the campaign's one learning of this key
        given = learned.inputs if spec.level == "d" else dataclasses.replace(learned.inputs, learning=None)
    else:
        given = level_inputs(spec, seed, source, oracle=oracle)
    return key, given


def _ok_row(
    base: dict[str, Any], summary: Any, meter: BatteryMeter, pair: Pair, *, wall: float, key: str, learning_wall: float
) -> ResultRow:
    """The row of a run that ended: what its mission summary, its battery meter and its learning say."""
    perturbations = summary.perturbations
    return ResultRow(
        **base,
        status="ok",
        outcome=summary.outcome,
        reason=summary.reason,
        tasks_reached=sum(1 for t in summary.tasks if t["reached_at"] is not None),
        sim_seconds=summary.sim_seconds,
        wall_seconds=wall,  # the whole pair: learning, starting the robot, the mission, reading the recording
        final_charge_mwh=summary.final_charge_mwh,
        energy_mwh=meter.energy_mwh,
        charge_stops=meter.charge_stops,
        adaptations=summary.adaptations,
        perturbations=[p for p in perturbations if p.get("cause") != "skipped"],
        skipped=[p for p in perturbations if p.get("cause") == "skipped"],
        recording=f"recordings/{pair.test}_{pair.level}.mcap",
        learning_key=key,
        phases_wall_s={"learning": learning_wall, **summary.phases_wall_s},
    )


def _learning_note(key: str, learned: Learned | None) -> str:
    """What the recording says of where its front came from."""
    if learned is not None and learned.key == key:
        return f"the campaign's shared learning {key[:12]} (learned once for every run of that key)"
    return f"learned by this run ({key[:12]})"


# --- the client: schedule, collect, show progress ----------------------------------------------------------


def _store(out: Path, result: dict[str, Any]) -> ResultRow:
    row = ResultRow.model_validate(result["row"])
    if result.get("recording") is not None:
        path = out / row.recording
        part = path.with_suffix(".mcap.part")
        part.write_bytes(result["recording"])
        part.replace(path)  # a kill mid-write leaves no truncated .mcap behind
    append_row(out, row)
    return row


@contextlib.contextmanager
def _client(jobs: int, scheduler: str | None, dashboard: int | None = None) -> Iterator[Any]:
    """A Dask client on a running scheduler, or on a local cluster of ``jobs`` single-threaded worker processes
    (with its dashboard on loopback port ``dashboard``, if given).

    Raises:
        InputError: when the scheduler does not answer, or the dashboard cannot be served (bokeh missing).
    """
    import logging

    from distributed import Client, LocalCluster

    if dashboard is not None and not scheduler:
        try:
            import bokeh  # noqa: F401 - what Dask's dashboard is drawn with
        except ImportError:
            raise InputError(
                "arguments", "--dashboard", "Dask's dashboard needs bokeh: pip install 'arcus[dashboard]'"
            ) from None

    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise InputError(
                "arguments", "--scheduler", f"{scheduler} did not answer in {SCHEDULER_TIMEOUT_S:.0f} s ({exc})"
            ) from None
        with client:
            yield client
        return
    import dask

    # A run that passes its bound ends its worker (campaign_bound.py) and the scheduler gives it to a fresh one; the
    # run counts its own tries, this bounds what Dask will retry (the scheduler reads it when it starts).
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        cluster = LocalCluster(
            n_workers=jobs,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None if dashboard is None else f"127.0.0.1:{dashboard}",
            silence_logs=logging.ERROR,
        )
    with cluster, Client(cluster) as client:
        yield client


def run_campaign(
    specs: Path,
    out: Path,
    levels: Sequence[str],
    *,
    jobs: int = 2,
    scheduler: str | None = None,
    seed: int = 0,
    settings_json: str = "{}",
    retry_errors: bool = False,
    progress: Any = None,
    dashboard: int | None = None,
    on_dashboard: Any = None,
    robot: str = "in-process",
    bound_s: float = RUN_TIMEOUT_S,
) -> CampaignCounts:
    """Run what is left of a campaign; return its counts. ``progress`` gets ``update(counts, row | None)``.

    ``dashboard`` serves the local cluster's Dask dashboard on that loopback port; ``on_dashboard`` is called with
    its link (or the running scheduler's) once the cluster is up. ``robot`` is where each run's robot runs
    (``in-process`` or ``process``: the same rows). A run that takes more than ``bound_s`` wall seconds is given to a
    fresh worker; one whose every worker ended is an error row (:func:`_lost_row`).

    Raises:
        InputError: for a specs path with no spec, a results directory of another campaign, a scheduler that does
            not answer.
    """
    from distributed import as_completed

    tests = discover(specs)
    out.mkdir(parents=True, exist_ok=True)
    open_results(out, tests, seed, settings_json)
    rows = resume_rows(out)  # a torn last row set aside, and said
    done: set[tuple[str, str]] = {(r.test, r.level) for r in rows if r.status == "ok" or not retry_errors}
    pairs = plan_campaign(tests, levels, done)
    counts = CampaignCounts(total=len(pairs))
    if not pairs:
        return counts
    hung = hung_folder(out)
    with _client(jobs, scheduler, dashboard) as client:
        if on_dashboard is not None and (dashboard is not None or scheduler):
            on_dashboard(client.dashboard_link or "")
        pair_of = _submit(client, pairs, seed, settings_json, robot=robot, bound_s=bound_s, hung=hung)
        futures = list(pair_of)
        counts.running = min(len(futures), _slots(client))
        if progress is not None:
            progress.update(counts, None)
        for future in as_completed(futures):
            try:
                result = future.result()
            except Exception as exc:  # its workers ended (its bound, a crash): that run's error row, and go on
                result = _lost_row(pair_of[future], seed, exc, hung, bound_s)
            row = _store(out, result)
            counts.done += 1
            counts.failed += row.status == "error"
            counts.outcomes[row.outcome or "error"] += 1
            counts.running = min(counts.total - counts.done, _slots(client))
            if progress is not None:
                progress.update(counts, row)
            future.release()
    for folder in (hung, hung.parent):  # kept only when a run left its stacks there
        with contextlib.suppress(OSError):
            folder.rmdir()
    return counts


def _submit(
    client: Any, pairs: Sequence[Pair], seed: int, settings_json: str, *, robot: str, bound_s: float, hung: Path
) -> dict[Any, Pair]:
    """Submit every pair's run; return each run's future with its pair.

    Learning once per content key (levels c, d and o of a test, and tests of the same model, budget and seed): a Dask
    task of its own, whose result every run of that key is handed, on whichever worker it runs.
    """
    learnings: dict[str, Any] = {}
    pair_of: dict[Any, Pair] = {}
    for p in pairs:
        key = learning_key_of(p, seed)
        if key and key not in learnings:
            learnings[key] = client.submit(
                learn_for, p, seed, key, hung=str(hung), bound_s=bound_s, key=f"learn-{key}", pure=False
            )
        future = client.submit(
            run_pair,
            p,
            seed,
            settings_json,
            learnings.get(key),
            robot=robot,
            bound_s=bound_s,
            hung=str(hung),
            key=f"{p.test}-{p.level}-{seed}",
            pure=False,
        )
        pair_of[future] = p
    return pair_of


def _hung_row(pair: Pair, seed: int, reports: list[Path], bound_s: float) -> dict[str, Any]:
    """The error row of a run that passed its bound on each of its tries, naming the stacks they left."""
    where = ", ".join(str(Path(*p.parts[-3:])) for p in reports)  # relative to the results directory
    return _error_row(pair, seed, f"the run passed its {bound_s:g} s bound (--run-timeout) {len(reports)} times; "
                      f"every thread's stack: {where}")  # fmt: skip


def _lost_row(pair: Pair, seed: int, exc: Exception, hung: Path, bound_s: float) -> dict[str, Any]:
    """The error row of a run whose workers all ended before it returned (Dask gave up on it)."""
    reports = hung_reports(hung, pair.test, pair.level)
    if len(reports) >= TRIES:
        return _hung_row(pair, seed, reports, bound_s)
    return _error_row(pair, seed, f"its workers ended while it ran ({type(exc).__name__}: {exc})")


def _base(pair: Pair, seed: int) -> dict[str, Any]:
    """What every row of ``pair`` says, whatever became of its run."""
    from arcus.runtime.cli.main import version

    return {"test": pair.test, "spec": pair.spec_name, "level": pair.level, "arcus_version": version(), "seed": seed}


def _error_row(pair: Pair, seed: int, why: str) -> dict[str, Any]:
    row = ResultRow(**_base(pair, seed), status="error", error=why)
    return {"row": row.model_dump(), "recording": None}


def _slots(client: Any) -> int:
    try:
        return max(1, sum(int(w["nthreads"]) for w in client.scheduler_info()["workers"].values()))
    except (KeyError, TypeError):
        return 1
