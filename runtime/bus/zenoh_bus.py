"""ZenohBus: the bus over zenoh-python. The only module that imports zenoh.

Defaults are safe: peer mode, listening and connecting on 127.0.0.1 only, multicast scouting off. Zenoh's callbacks
run on zenoh's threads; here they only copy the sample and hand it to the event loop through an :class:`Inbox`.
What a session is told (:class:`ZenohSettings`, the hub's access control, the config they make) is
``runtime/bus/zenoh_config.py``; this module opens the session and moves messages.

With a run's credentials (``runtime/bus/security.py``) the sessions of a run form a star: the *hub*
(:func:`hub_settings`) is a Zenoh router that listens, authenticates every session that connects (user/password,
one user per identity) and enforces the run's grants on everything it receives (Zenoh access control, default
deny); the *members* (:func:`member_settings`) are Zenoh clients that connect to the hub only. A session without
the right password cannot open; a member cannot publish, serve or ask what its identity does not own.

Beyond loopback the same star runs over mutual TLS (``tls/HOST:PORT`` endpoints, issue 25): every member presents
its certificate from the run's authority and the hub grants by the certificate's common name; every member checks
the hub's certificate (from the same authority, naming the host it connects to, a server's). A run's links are all
TLS or all user/password on loopback, never both.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import os
import re
import sys
import tempfile
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterator, Sequence
from typing import Any

import structlog
import zenoh

from arcus.runtime.bus.inbox import Inbox, Subscription
from arcus.runtime.bus.zenoh_config import (
    ZenohSettings,
    free_endpoint,
    hub_settings,
    is_tls,
    member_settings,
    on_loopback,
    session_config,
)
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.messages import Keys, Message
from arcus.runtime.ports import LivelinessChange, QueryHandler, Sample

# The settings are built and checked in zenoh_config.py (no zenoh there); their importers read them from here too.
__all__ = [
    "ZenohBus",
    "ZenohSettings",
    "free_endpoint",
    "hub_settings",
    "is_tls",
    "member_settings",
    "on_loopback",
    "relay_link_refusals",
]

_CLOSE_TIMEOUT_S = 5.0
log = structlog.get_logger(component="bus")


async def _in_own_thread(work: Callable[[], Any], name: str) -> Any:
    """Return ``work()``, run in a daemon thread of its own: a Zenoh session's opening and closing.

    Not asyncio's default pool: ``asyncio.run`` joins that pool's threads, without bound on Python 3.11, when it ends,
    so one Zenoh call that never returned there (a close that hangs) would keep the process from ending, whatever
    timeout its caller gave up after. A daemon thread is left behind instead, and the process ends.
    """
    loop = asyncio.get_running_loop()
    done: asyncio.Future[Any] = loop.create_future()

    def settle(result: Any, error: BaseException | None) -> None:
        if done.done():  # the caller gave up waiting
            return
        if error is not None:
            done.set_exception(error)
        else:
            done.set_result(result)

    def run() -> None:
        result, error = None, None
        try:
            result = work()
        except BaseException as exc:  # handed to the waiting caller, as to_thread would
            error = exc
        with contextlib.suppress(RuntimeError):  # the event loop has closed: nobody waits for it
            loop.call_soon_threadsafe(settle, result, error)

    threading.Thread(target=run, name=name, daemon=True).start()
    return await done


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_TLS_WARNING = re.compile(r"\bWARN\b.*?zenoh_link_tls[\w:]*: (?P<reason>.*?)(?:\. Hint:.*)?$")
_relaying = threading.Lock()


def relay_link_refusals(on_refused: Callable[[str], None]) -> bool:
    """Hand the reason of every TLS link Zenoh refuses (no certificate, another authority's) to ``on_refused``, on a
    thread of its own; once per process (False when already done).

    Zenoh logs only through Rust's ``tracing``, to this process's stdout, and only once asked. So fd 1 becomes a pipe
    read here while ``sys.stdout`` keeps the real stdout, and only ``zenoh_link_tls`` warnings are asked for: one
    line per refused handshake, nothing per message (its access control logs a dropped message only at trace level,
    with a line for every message it lets through too, which the hot path cannot afford).
    """
    if not _relaying.acquire(blocking=False):
        return False
    sys.stdout.flush()
    read_end, write_end = os.pipe()
    real = os.dup(1)
    os.dup2(write_end, 1)
    os.close(write_end)
    sys.stdout = open(real, "w", buffering=1, encoding="utf-8", closefd=True)  # noqa: SIM115 - this process's stdout

    def relay() -> None:
        with open(read_end, encoding="utf-8", errors="replace") as lines:
            for line in lines:
                found = _TLS_WARNING.search(_ANSI.sub("", line.rstrip()))
                if found is not None:
                    with contextlib.suppress(Exception):
                        on_refused(found["reason"])

    threading.Thread(target=relay, name="zenoh-log", daemon=True).start()
    zenoh.init_log_from_env_or("zenoh_link_tls=warn")
    return True


class _Sub(Subscription[Any]):
    """A subscription that also holds the zenoh subscriber feeding it, undeclared when it closes."""

    def __init__(self, inbox: Inbox[Any]) -> None:
        super().__init__(inbox)
        self.handle: Any = None

    async def aclose(self) -> None:
        await super().aclose()
        if self.handle is not None:
            with contextlib.suppress(zenoh.ZError):
                self.handle.undeclare()
            self.handle = None


#: The threads a query waits in for its replies, apart from asyncio's default pool: a fleet's harnesses and loops
#: each wait on one (a mission start on the loop, the loop on the robot), and on the default pool (a few threads on a
#: small machine) the waits that answer each other could find no thread free until one timed out.
_QUERIES = concurrent.futures.ThreadPoolExecutor(max_workers=64, thread_name_prefix="arcus-query")


class _Session:
    """What one Zenoh session holds: the session, its publishers, its own subscribers, the event loop it serves."""

    def __init__(self) -> None:
        self.session: Any = None
        self.closed = False
        self.publishers: dict[str, Any] = {}
        # This session's own subscribers, fed in Python by what this session publishes (see _deliver_here): a tuple
        # replaced on change, so a publishing thread iterates a stable one.
        self.here: tuple[tuple[str, Callable[[Sample], None]], ...] = ()
        self.matches: dict[tuple[str, str], bool] = {}
        self.loop: asyncio.AbstractEventLoop | None = None


class ZenohBus:
    """A Zenoh peer session under one run's keys. Use as ``async with ZenohBus(keys, settings) as bus``."""

    def __init__(self, keys: Keys, settings: ZenohSettings) -> None:
        settings.check()
        held = settings.credentials
        if held is not None and (held.run_id, held.robot) != (keys.run_id, keys.robot):
            raise InputError("credentials", "run", f"made for run {held.run_id}/{held.robot}, not {keys.root}")
        self.keys = keys
        self._settings = settings
        self._s = _Session()
        self._seq: dict[str, int] = {}
        self._view = False  # a robot's view of another bus's session (for_robot): that bus opens and closes it

    def for_robot(self, robot: str) -> ZenohBus:
        """This session under robot ``robot``'s keys (a fleet's loops and harnesses on the hub's one session): its
        own keys and ``seq`` counts, the same session, subscribers and local delivery. The bus it came from opens
        and closes the session; the view's ``aclose`` does nothing."""
        view = object.__new__(ZenohBus)
        view.keys = Keys(self.keys.run_id, robot)
        view._settings = self._settings
        view._s = self._s
        view._seq = {}
        view._view = True
        return view

    @property
    def secured(self) -> bool:
        """Whether this session holds a run's credentials: what it receives from others passed the run's access control
        (enforced by the hub; the hub's own session is the run's trust root)."""
        return self._settings.credentials is not None

    async def __aenter__(self) -> ZenohBus:
        if self._view or self._s.closed or self._s.session is not None:
            raise BusError("a ZenohBus cannot be reopened")
        self._s.loop = asyncio.get_running_loop()
        settings = self._settings
        config = zenoh.Config()
        with tempfile.TemporaryDirectory(prefix="arcus-") as private:  # mode 0700: the hub's dictionary
            session_config(config, settings, private)
            try:
                self._s.session = await _in_own_thread(lambda: zenoh.open(config), "zenoh-open")
            except zenoh.ZError as exc:
                # Zenoh's message names endpoints, never the password; a refused member reads "Unable to connect".
                raise BusError(f"cannot open a zenoh session: {exc}") from None
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the session; gives up waiting after a few seconds so shutdown never hangs."""
        if self._s.closed or self._view:
            return
        self._s.closed = True
        session, self._s.session = self._s.session, None
        if session is None:
            return
        for pub in self._s.publishers.values():
            with contextlib.suppress(zenoh.ZError):
                pub.undeclare()
        self._s.publishers.clear()
        with contextlib.suppress(zenoh.ZError):
            try:
                async with asyncio.timeout(_CLOSE_TIMEOUT_S):
                    await _in_own_thread(session.close, "zenoh-close")
            except TimeoutError:  # left to its thread: this process goes on, and can end
                log.warning("session_close_timeout", run=self.keys.run_id, timeout_s=_CLOSE_TIMEOUT_S)

    def _live(self) -> Any:
        if self._s.session is None:
            raise BusError("the bus is not open")
        return self._s.session

    def _next_seq(self, source: str) -> int:
        seq = self._seq.get(source, 0) + 1
        self._seq[source] = seq
        return seq

    async def publish(self, key: str, message: Message, source: str) -> Message:
        """Publish ``message`` on ``key``; sets ``source`` and ``seq`` (one count per source, across keys).

        A message that already carries a ``seq`` keeps it: the loop numbers its own outputs, so a replay numbers
        them the same way.
        """
        return self.publish_now(key, message, source)

    def publish_now(self, key: str, message: Message, source: str) -> Message:
        """:meth:`publish` from any thread (Zenoh's ``put`` is thread-safe). One source publishes from one thread, so
        its ``seq`` stays one count in publishing order."""
        seq = message.seq if message.seq else self._next_seq(source)
        sent = message.model_copy(update={"seq": seq, "source": source})
        payload = sent.to_bytes()
        self._put(key, payload, type(message).SCHEMA)
        return sent

    def publish_raw(self, key: str, payload: bytes, schema: str) -> None:
        """Publish bytes as they are (replay): no seq is set, the payload keeps the recorded one."""
        self._put(key, payload, schema)

    def _put(self, key: str, payload: bytes, schema: str) -> None:
        """Send to the other sessions through Zenoh, and to this session's own subscribers directly."""
        pub = self._s.publishers.get(key)
        if pub is None:
            pub = self._live().declare_publisher(
                key,
                encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(schema),
                congestion_control=zenoh.CongestionControl.BLOCK,
                allowed_destination=zenoh.Locality.REMOTE,
            )
            self._s.publishers[key] = pub
        try:
            pub.put(payload)
        except zenoh.ZError as exc:
            raise BusError(f"cannot publish on {key}: {exc}") from exc
        if self._s.here:
            self._deliver_here(Sample(key, payload, schema, time.time_ns()))

    def _deliver_here(self, sample: Sample) -> None:
        """Hand what this session published to its own subscribers, in the publishing thread.

        Zenoh's own delivery to the publishing session released the GIL inside ``put`` and ran each subscriber's
        callback on another thread, which then had to win the GIL back while samples from the robot arrived: a third
        of the runtime's time in a lockstep run (the daemon, the harness and the recorder share the hub's session).
        So publishers send only to other sessions (``Locality.REMOTE``), subscribers take only other sessions'
        samples from Zenoh, and this fan-out gives the same samples, in publishing order, without the round trip.
        """
        for expr, deliver in self._s.here:
            hit = self._s.matches.get((expr, sample.key))
            if hit is None:
                hit = self._s.matches[(expr, sample.key)] = zenoh.KeyExpr(expr).intersects(zenoh.KeyExpr(sample.key))
            if hit:
                deliver(sample)

    @contextlib.contextmanager
    def _here_while(self, exprs: Sequence[str], deliver: Callable[[Sample], None]) -> Iterator[None]:
        """Feed ``deliver`` with this session's own samples on ``exprs`` while the block runs."""
        entries = tuple((expr, deliver) for expr in exprs)
        self._s.here = (*self._s.here, *entries)
        try:
            yield
        finally:
            self._s.here = tuple(e for e in self._s.here if e not in entries)

    async def has_subscribers(self, key: str, within_s: float) -> bool:
        """Whether any session subscribes to ``key`` (a concrete key), waiting up to ``within_s`` wall seconds for
        one to be seen (Zenoh's matching status). A session the run's hub refused sees none, ever."""
        publisher = self._live().declare_publisher(key)
        try:
            deadline = time.monotonic() + within_s
            while not publisher.matching_status.matching:
                if time.monotonic() >= deadline:
                    return False
                await asyncio.sleep(0.05)
            return True
        finally:
            with contextlib.suppress(zenoh.ZError):
                publisher.undeclare()

    @contextlib.asynccontextmanager
    async def subscribe(self, key_expr: str, *more: str) -> AsyncIterator[_Sub]:
        """Receive samples matching ``key_expr`` or any of ``more`` until the context exits, in one stream.

        One zenoh subscriber per expression, all putting into one inbox from zenoh's receiving thread, so samples
        from one publisher keep their order across the expressions.
        """
        assert self._s.loop is not None
        sub = _Sub(Inbox[Sample](self._s.loop))

        def on_sample(sample: Any) -> None:
            sub.inbox.put(_received(sample))

        exprs = (key_expr, *more)
        remote = zenoh.Locality.REMOTE  # this session's own samples come through _deliver_here
        handles = [self._live().declare_subscriber(expr, on_sample, allowed_origin=remote) for expr in exprs]
        sub.handle = handles[0]
        try:
            with self._here_while(exprs, sub.inbox.put):
                yield sub
        finally:
            await sub.aclose()
            for handle in handles[1:]:
                with contextlib.suppress(zenoh.ZError):
                    handle.undeclare()

    @contextlib.asynccontextmanager
    async def listen(self, key_expr: str, callback: Callable[[Sample], None]) -> AsyncIterator[None]:
        """Call ``callback`` with every sample matching ``key_expr`` on Zenoh's receiving thread until the context
        exits (it must not block); an exception it raises is its own, never the session's."""

        def on_sample(sample: Any) -> None:
            with contextlib.suppress(Exception):
                callback(_received(sample))

        def here(sample: Sample) -> None:
            with contextlib.suppress(Exception):
                callback(sample)

        handle = self._live().declare_subscriber(key_expr, on_sample, allowed_origin=zenoh.Locality.REMOTE)
        try:
            with self._here_while((key_expr,), here):
                yield
        finally:
            with contextlib.suppress(zenoh.ZError):
                handle.undeclare()

    async def query(self, key: str, message: Message, timeout: float = 5.0) -> Sample:
        """Send ``message`` to the queryable on ``key``; return the first reply.

        Raises:
            BusError: when nobody answers in time, or the answer is an error.
        """
        return await self.query_raw(key, message.to_bytes(), type(message).SCHEMA, timeout)

    async def query_raw(self, key: str, payload: bytes, schema: str, timeout: float = 5.0) -> Sample:
        """Send ``payload`` as it is to the queryable on ``key`` (a fuzzer's bytes); return the first reply.

        Raises:
            BusError: when nobody answers in time, or the answer is an error.
        """
        session = self._live()
        encoding = zenoh.Encoding.APPLICATION_JSON.with_schema(schema)

        def ask() -> list[Any]:
            return list(session.get(key, payload=payload, encoding=encoding, timeout=timeout))

        replies = await asyncio.get_running_loop().run_in_executor(_QUERIES, ask)
        for reply in replies:
            if reply.ok is not None:
                ok = reply.ok
                return _received(ok)
        errors = [r.err.payload.to_string() for r in replies if r.err is not None]
        raise BusError(f"no answer on {key}" + (f": {errors[0]}" if errors else f" within {timeout} s"))

    @contextlib.asynccontextmanager
    async def serve(self, key: str, handler: QueryHandler) -> AsyncIterator[None]:
        """Answer queries on ``key``: each is handed to the loop and answered by ``handler``."""
        loop = self._s.loop
        assert loop is not None
        tasks: set[asyncio.Task[None]] = set()

        async def answer(query: Any, request: Sample) -> None:
            try:
                reply = await handler(request)
                query.reply(
                    query.key_expr,
                    reply.to_bytes(),
                    encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(type(reply).SCHEMA),
                )
            except Exception as exc:  # a handler fault is the caller's error reply, not our crash
                with contextlib.suppress(zenoh.ZError):
                    query.reply_err(f"{type(exc).__name__}: {exc}".encode())
            finally:
                with contextlib.suppress(zenoh.ZError):
                    query.drop()

        def start(query: Any, request: Sample) -> None:
            task = loop.create_task(answer(query, request))
            tasks.add(task)
            task.add_done_callback(tasks.discard)

        def on_query(query: Any) -> None:
            body = query.payload.to_bytes() if query.payload is not None else b""
            schema = _schema(query.encoding) if query.encoding is not None else ""
            request = Sample(str(query.key_expr), body, schema, time.time_ns())
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(start, query, request)

        queryable = self._live().declare_queryable(key, on_query)
        try:
            yield
        finally:
            with contextlib.suppress(zenoh.ZError):
                queryable.undeclare()
            for task in list(tasks):
                task.cancel()

    @contextlib.asynccontextmanager
    async def alive(self, component: str) -> AsyncIterator[None]:
        """Hold the liveliness token ``alive/<component>`` until the context exits."""
        token = self._live().liveliness().declare_token(self.keys.alive(component))
        try:
            yield
        finally:
            with contextlib.suppress(zenoh.ZError):
                token.undeclare()

    @contextlib.asynccontextmanager
    async def watch_alive(self, key_expr: str) -> AsyncIterator[_Sub]:
        """Receive liveliness changes under ``key_expr``, tokens already present first."""
        assert self._s.loop is not None
        sub = _Sub(Inbox[LivelinessChange](self._s.loop))

        def on_sample(sample: Any) -> None:
            sub.inbox.put(LivelinessChange(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

        sub.handle = self._live().liveliness().declare_subscriber(key_expr, on_sample, history=True)
        try:
            yield sub
        finally:
            await sub.aclose()


def _received(sample: Any) -> Sample:
    """Our Sample of a Zenoh sample (or reply), stamped with the wall time it arrived."""
    return Sample(str(sample.key_expr), sample.payload.to_bytes(), _schema(sample.encoding), time.time_ns())


def _schema(encoding: Any) -> str:
    text = str(encoding)
    return text.split(";", 1)[1] if ";" in text else ""
