"""``arcus serve-cp1``: one CP1 test, driven by an external harness over REST, run and recorded like ``arcus run``.

The order, as CP1's harness expects it: serve the test-adapter API on ``--port``; post ``/ready`` to the harness
(retried with backoff) and take the test configuration from the reply; at levels c and d learn the power model under
its budget (``learning-started`` / ``learning-done``); start the robot process, the runtime and the recorder
(``arcus.runtime.cli.app.run_at_level``, with this adapter as the harness); once the robot is placed post ``live`` and
wait for ``/start``; run the mission, reporting statuses as they arise; post ``/done`` (or ``/error``) and exit.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import structlog

from arcus.runtime.cp1ta.adapter import TestAdapter
from arcus.runtime.cp1ta.client import HarnessClient
from arcus.runtime.cp1ta.contract import ErrorParams, ReadyReply, StatusCode, StatusParams
from arcus.runtime.cp1ta.guard import AcceptErrors, BodyLimit, Limits, deepen_queue, guarded_protocol, raise_fd_limit
from arcus.runtime.cp1ta.statuses import where
from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.domain.spec import MissionSpec, parse_spec
from arcus.runtime.errors import ArcusError, InputError
from arcus.runtime.settings import ArcusSettings

if TYPE_CHECKING:
    from arcus.runtime.cli.summary import RunSummary
    from arcus.runtime.harness.levels import LevelInputs

__all__ = ["ServeOptions", "ServeResult", "bind", "serve_cp1", "spec_of"]

log = structlog.get_logger(component="cp1ta")

_SERVER_STOP_S = 5.0
_INTERRUPTED = ErrorParams(error="other-error", message="arcus serve-cp1 was stopped (SIGTERM or SIGINT)")


@dataclass(frozen=True)
class ServeOptions:
    """What ``arcus serve-cp1`` was told."""

    th_url: str
    port: int = 5000
    host: str = "127.0.0.1"
    level: str | None = None  # overrides the harness's
    ready_timeout_s: float = 120.0
    seed: int = 0
    out_dir: str | None = None
    limits: Limits = field(default_factory=Limits)


@dataclass
class ServeResult:
    """How the test ended: the exit code, and what to print."""

    code: int
    line: str
    recording: str = ""


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0: a free one).

    Raises:
        InputError: the address cannot be bound (taken, not local, not an address).
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET  # "::1", or an IPv4 address or name
    try:
        sock = socket.create_server((host.strip("[]"), port), family=family)
    except OSError as exc:
        raise InputError("arguments", "--port", f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


def spec_of(reply: ReadyReply, env: EnvMap, level: str | None, source: str) -> MissionSpec:
    """The mission spec of the harness's ``/ready`` reply (``level`` overriding its level), checked on the map.

    Raises:
        InputError: naming the field of the reply that is wrong.
    """
    body = {
        "level": level or reply.level,
        "start-loc": reply.start_loc,
        "target-locs": list(reply.target_locs),
        "power-model": reply.power_model,
        "discharge-budget": reply.discharge_budget,
    }
    spec = parse_spec(body, source)
    spec.check_against(env, source)
    return spec


async def serve_cp1(options: ServeOptions, settings: ArcusSettings, env: EnvMap) -> ServeResult:
    """Serve one test to the harness at ``options.th_url``; return how it ended.

    Raises:
        InputError: the port cannot be bound, or the harness's configuration is not one (after posting ``/error``).
        HarnessUnreachable: the harness never answered ``/ready``.
    """
    sock = bind(options.host, options.port)  # a port that is taken is the first thing to say
    raise_fd_limit()  # headroom for the adapter's own client, whatever a flood of connections does

    # The run's modules load now, before the test adapter serves, not while the harness waits on it.
    import arcus.runtime.cli.app  # noqa: F401
    from arcus.runtime.cp1ta.server import build_app

    address = sock.getsockname()
    async with HarnessClient(options.th_url) as th:
        adapter = TestAdapter(env, settings.sim.capacity_mwh, th.status)
        async with _serving(BodyLimit(build_app(adapter), options.limits.max_body_bytes), sock, options.limits):
            host = f"[{address[0]}]" if ":" in address[0] else address[0]
            print(f"arcus serve-cp1: test adapter on http://{host}:{address[1]}, harness {th.base_url}", flush=True)
            return await _serve_test(th, adapter, options, settings, env)


@contextlib.asynccontextmanager
async def _serving(app: Any, sock: socket.socket, limits: Limits) -> AsyncIterator[None]:
    """Serve ``app`` on ``sock`` within; then stop the server (under a deadline) and close the socket."""
    import uvicorn

    config = uvicorn.Config(
        app,
        log_level="warning",
        access_log=False,
        lifespan="off",
        http=guarded_protocol(limits),  # idle and header deadlines, a cap on connections (guard.py)
        timeout_keep_alive=max(1, round(limits.idle_timeout_s)),
        h11_max_incomplete_event_size=limits.max_header_bytes,
        # asyncio accepts up to `backlog` connections in one go before any is seen: bound that burst too.
        backlog=limits.max_connections,
    )
    server = uvicorn.Server(config)
    accept_errors = AcceptErrors(asyncio.get_running_loop()).__enter__()
    server_task = asyncio.create_task(server.serve(sockets=[sock]))
    deepen = asyncio.create_task(deepen_queue(server, sock))
    try:
        yield
    finally:
        server.should_exit = True
        with contextlib.suppress(TimeoutError, asyncio.CancelledError):
            await asyncio.wait_for(asyncio.shield(server_task), _SERVER_STOP_S)
        server_task.cancel()
        deepen.cancel()
        await asyncio.gather(server_task, deepen, return_exceptions=True)
        accept_errors.__exit__()
        sock.close()


async def _serve_test(
    th: HarnessClient, adapter: TestAdapter, options: ServeOptions, settings: ArcusSettings, env: EnvMap
) -> ServeResult:
    """Take the test's configuration from ``/ready``, learn (levels c, d), run the mission and post ``/done``.

    Every way out tells the harness, once: a configuration that is none and a run that broke are ``/error`` here; an
    interruption, or any other fault of ours, is ``/error`` on the way out.
    """
    from arcus.runtime.cli.app import run_at_level

    told = False  # whether /error was posted
    try:
        source = f"{th.base_url}/ready"
        try:
            # Both halves refuse what is no configuration: the reply's schema (a wrong type, NaN) in ready(),
            # its sense on the map in spec_of(); the harness is told either way (issue 22, finding 5).
            reply = await th.ready(options.ready_timeout_s)
            spec = spec_of(reply, env, options.level, source)
        except InputError as exc:
            told = True
            await th.error(ErrorParams(error="parsing-error", message=str(exc)))
            raise
        adapter.configure(spec)
        log.info("configured", level=spec.level, start=spec.start, targets=list(spec.targets))
        given = await _learn(th, env, spec, source, seed=options.seed, capacity=settings.sim.capacity_mwh)
        if isinstance(given, ServeResult):
            return given
        try:
            summary = await run_at_level(
                spec,
                env,
                given,
                settings,
                out_dir=options.out_dir,
                seed=options.seed,
                harness_factory=adapter.harness_factory,
                before_start=adapter.before_start,
            )
        except ArcusError as exc:
            told = True
            await th.error(ErrorParams(error="other-error", message=f"{type(exc).__name__}: {exc}"))
            return ServeResult(1, f"arcus: {type(exc).__name__}: {exc}")
        return await _done(th, adapter, spec, summary)
    except asyncio.CancelledError:  # SIGTERM or SIGINT (any recording is closed by now): tell the harness
        with contextlib.suppress(Exception):
            await asyncio.wait_for(th.error(_INTERRUPTED), _SERVER_STOP_S)
        raise
    except Exception as exc:  # a fault of ours, or a harness that never answered: still say why, if it listens
        if not told:
            message = f"{type(exc).__name__}: {exc}"
            with contextlib.suppress(Exception):
                await asyncio.wait_for(th.error(ErrorParams(error="other-error", message=message)), _SERVER_STOP_S)
        raise


async def _learn(
    th: HarnessClient, env: EnvMap, spec: MissionSpec, source: str, *, seed: int, capacity: float
) -> LevelInputs | ServeResult:
    """What the spec's level gives the runtime; at levels c and d learned (``learning-started`` and ``-done``), and
    a learner that broke is the harness's ``learning-error`` (then the result to exit with)."""
    from arcus.runtime.harness.levels import level_inputs

    if spec.level not in ("c", "d"):
        return level_inputs(spec, seed, source)
    th.status(_early("learning-started", env, spec, capacity))
    try:
        given = await asyncio.to_thread(level_inputs, spec, seed, source)
    except Exception as exc:  # a learner that broke is the harness's learning-error
        await th.error(ErrorParams(error="learning-error", message=f"{type(exc).__name__}: {exc}"))
        return ServeResult(1, f"arcus: learning failed: {exc}")
    th.status(_early("learning-done", env, spec, capacity))
    return given


async def _done(th: HarnessClient, adapter: TestAdapter, spec: MissionSpec, summary: RunSummary) -> ServeResult:
    """Post the test's ``/done``; the result says whether the harness took it."""
    done = adapter.done_body(summary.outcome, summary.reason, summary.final_charge_mwh, summary.sim_seconds)
    delivered = await th.done(done)
    line = (
        f"outcome    {summary.outcome} (sent as {done.outcome}), "
        f"{len(done.tasks_finished)}/{len(spec.targets)} tasks, t = {summary.sim_seconds:.1f} s\n"
        f"recording  {summary.recording} ({summary.messages_recorded} messages)"
    )
    if not delivered:
        return ServeResult(1, f"{line}\narcus: the harness did not take /done", summary.recording)
    return ServeResult(0, line, summary.recording)


def _early(code: StatusCode, env: EnvMap, spec: MissionSpec, capacity: float) -> StatusParams:
    """A status before the robot exists: at the start waypoint, full, sim time 0."""
    from arcus.runtime.model.knowledge import Knowledge

    x, y, charge, sim_time = where(Knowledge(), env, spec.start, capacity)
    return StatusParams(status=code, x=x, y=y, charge=charge, sim_time=sim_time)
