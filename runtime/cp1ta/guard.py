"""The CP1 adapter's limits: idle and header timeouts, a cap on connections and on a request's body.

Without them, idle sockets were never closed: once file descriptors ran out the accept loop logged a traceback per
try, the adapter's own client could no longer reach the harness (statuses and ``/done`` lost) and the process died
with "too many open files"; a 300 MB chunked body was read into memory before its 400 (issue 22, finding 2).

- :func:`guarded_protocol`: uvicorn's h11 protocol with a deadline on every connection that has not sent a complete
  request head (a fresh connection, and a kept-alive one between requests): past ``idle_timeout_s`` it is closed. At
  most ``max_connections`` are open: one more evicts the connection that has waited longest without ever sending a
  request (then the longest-waiting kept-alive one; or itself if every one is busy), so a connection flood cannot
  lock the harness out and the process keeps its descriptors for its own client.
- :class:`BodyLimit`: an ASGI middleware refusing a body over ``max_body_bytes`` (declared or streamed) with the
  contract's 400, before it is read whole.
- :class:`AcceptErrors`: the event loop's exception handler while serving: a failed ``accept()`` (out of descriptors)
  is logged once, then counted (one line per 10 s), never a traceback per try.

uvicorn is imported by ``runtime/cp1ta/serve.py`` and here, the adapter's two modules that run the server, both
when serving starts.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import select
import time
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass
from typing import Any

import structlog

__all__ = ["AcceptErrors", "BodyLimit", "Limits", "deepen_queue", "guarded_protocol", "raise_fd_limit"]

log = structlog.get_logger(component="cp1ta")

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
App = Callable[[Scope, Receive, Send], Awaitable[None]]


@dataclass(frozen=True)
class Limits:
    """What ``arcus serve-cp1`` allows a client (``--max-connections``, ``--idle-timeout``, ``--max-body``).

    CP1's largest legitimate request is ``/perturb/place-obstacle``, ``{"x": ..., "y": ...}``: under 100 bytes, far
    inside ``max_body_bytes``. RoboTest holds one connection at a time.
    """

    max_connections: int = 64
    idle_timeout_s: float = 10.0
    max_body_bytes: int = 64 * 1024
    max_header_bytes: int = 16 * 1024


def guarded_protocol(limits: Limits) -> type[asyncio.Protocol]:
    """uvicorn's h11 protocol under ``limits`` (pass it as ``uvicorn.Config(http=...)``)."""
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class GuardedH11(H11Protocol):
        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            self._guard_since = time.monotonic()
            self._guard_cycle: Any = None
            self._guard_timer: asyncio.TimerHandle | None = None
            self._guard_heard = False  # it has sent something
            self._guard_wait()
            if len(self.connections) > limits.max_connections:
                _evict(self, [c for c in self.connections if getattr(c, "_guard_timer", None) is not None])

        def _guard_wait(self) -> None:
            """Start the deadline for a request head."""
            self._guard_stop()
            self._guard_since = time.monotonic()
            self._guard_timer = self.loop.call_later(limits.idle_timeout_s, self._guard_close, "idle")

        def _guard_stop(self) -> None:
            if self._guard_timer is not None:
                self._guard_timer.cancel()
                self._guard_timer = None

        def _guard_close(self, why: str) -> None:
            self._guard_stop()
            guard_counts[why] = guard_counts.get(why, 0) + 1
            if not self.transport.is_closing():
                self.transport.abort()  # its descriptor goes now, not after a lingering close

        def data_received(self, data: bytes) -> None:
            self._guard_heard = True
            super().data_received(data)

        def handle_events(self) -> None:
            super().handle_events()
            if self.cycle is not None and self.cycle is not self._guard_cycle:  # a request head came in whole
                self._guard_cycle = self.cycle
                self._guard_stop()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            if not self.transport.is_closing():
                self._guard_wait()  # kept alive: the next request head has the same deadline

        def connection_lost(self, exc: Exception | None) -> None:
            self._guard_stop()
            super().connection_lost(exc)

    return GuardedH11


def _evict(newcomer: Any, waiting: list[Any]) -> None:
    """Close one connection to make room for ``newcomer``: one that has sent nothing at all (a flood's idle socket;
    bytes already waiting in the kernel count as sent, so a client accepted in the same burst as a flood keeps its
    place), the one waiting longest first; else one that sent part of a request head; else one kept alive after a
    whole request (a client's); if every connection is busy with a request, the newcomer itself."""
    ranked = sorted(waiting, key=lambda c: (c._guard_cycle is not None, c._guard_heard, c._guard_since))
    for candidate in ranked:
        if candidate._guard_heard or candidate._guard_cycle is not None or _pending(candidate):
            continue
        candidate._guard_close("connections")
        return
    (ranked[0] if ranked else newcomer)._guard_close("connections")


def _pending(connection: Any) -> bool:
    """Whether bytes (or its end) wait on the connection's socket, not yet read by the loop."""
    sock = connection.transport.get_extra_info("socket")
    if sock is None:
        return False
    try:
        readable, _, _ = select.select([sock.fileno()], [], [], 0)
    except (OSError, ValueError):
        return False
    return bool(readable)


#: How many connections the guard closed, by why ("idle", "connections"): read by the benchmark and the tests.
guard_counts: dict[str, int] = {}


class BodyLimit:
    """Refuse a request whose body is over ``max_bytes`` with the contract's 400 (``cause``, ``message``)."""

    def __init__(self, app: App, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers", ())).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.max_bytes):
            await self._refuse(send)
            return
        # CP1's bodies are tiny: read the body here, up to the limit, and hand it on whole. One over the limit is
        # refused as it streams in, never held.
        chunks: list[bytes] = []
        seen = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            body = message.get("body", b"")
            seen += len(body)
            if seen > self.max_bytes:
                await self._refuse(send)
                return
            chunks.append(body)
            if not message.get("more_body", False):
                break
        whole: Message | None = {"type": "http.request", "body": b"".join(chunks), "more_body": False}

        async def replay() -> Message:
            nonlocal whole
            if whole is not None:
                message, whole = whole, None
                return message
            return await receive()

        await self.app(scope, replay, send)

    async def _refuse(self, send: Send) -> None:
        body = json.dumps(
            {"cause": "other-error", "message": f"the body is over {self.max_bytes} bytes (--max-body)"}
        ).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
        await send({"type": "http.response.start", "status": 400, "headers": [*headers, (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})


class AcceptErrors:
    """The loop's exception handler while serving: accept failures logged once, then one count per 10 s."""

    def __init__(self, loop: asyncio.AbstractEventLoop, period_s: float = 10.0) -> None:
        self._loop = loop
        self._previous = loop.get_exception_handler()
        self._period_s = period_s
        self._count = 0
        self._unsaid = 0
        self._said_at: float | None = None

    def __enter__(self) -> AcceptErrors:
        self._loop.set_exception_handler(self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        self._loop.set_exception_handler(self._previous)
        if self._unsaid:
            log.warning("accepts_failed", count=self._count, unsaid=self._unsaid)

    def _handle(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        if "accept" not in str(context.get("message", "")):
            if self._previous is not None:
                self._previous(loop, context)
            else:
                loop.default_exception_handler(context)
            return
        self._count += 1
        now = time.monotonic()
        error = context.get("exception")
        if self._said_at is None:
            log.warning("accept_failed", error=f"{type(error).__name__}: {error}" if error else context["message"])
            self._said_at = now
        elif now - self._said_at >= self._period_s:
            log.warning("accepts_failed", count=self._count, since_last=self._unsaid + 1)
            self._said_at, self._unsaid = now, 0
        else:
            self._unsaid += 1


def raise_fd_limit() -> None:
    """Raise this process's soft limit on open files to its hard limit (what a server may hold before EMFILE)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY and (hard == resource.RLIM_INFINITY or soft < hard):
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))


async def deepen_queue(server: Any, sock: Any, depth: int = 4096) -> None:
    """Once uvicorn listens, let the kernel queue ``depth`` connections. uvicorn's ``backlog`` is also how many
    connections asyncio accepts in one go before any is seen, so it stays small (``max_connections``), and the kernel
    queue is set apart here: a flood then waits in the kernel, not in this process's descriptors."""
    while not server.started:  # noqa: ASYNC110 - uvicorn offers a flag, no event
        await asyncio.sleep(0.05)
    with contextlib.suppress(OSError):
        sock.listen(depth)
