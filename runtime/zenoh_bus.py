"""ZenohBus: the bus over zenoh-python. The only module that imports zenoh.

Defaults are safe: peer mode, listening and connecting on 127.0.0.1 only, multicast scouting off. Zenoh's callbacks
run on zenoh's threads; here they only copy the sample and hand it to the event loop through an :class:`Inbox`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import time
from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import zenoh

from runtime.errors import BusError, InputError
from runtime.inbox import Inbox
from runtime.messages import Keys, Message
from runtime.ports import LivelinessChange, QueryHandler, Sample

__all__ = ["ZenohBus", "ZenohSettings", "free_endpoint"]

_CLOSE_TIMEOUT_S = 5.0


def free_endpoint() -> str:
    """Return a TCP endpoint on a free loopback port (for a session that others will connect to)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@dataclass(frozen=True)
class ZenohSettings:
    """How a session joins the network. Endpoints must be on loopback unless ``allow_remote``."""

    listen: Sequence[str] = ()
    connect: Sequence[str] = ()
    allow_remote: bool = False

    def check(self) -> None:
        """Refuse non-loopback endpoints unless asked for.

        Raises:
            InputError: naming the endpoint.
        """
        if self.allow_remote:
            return
        for kind, endpoints in (("listen", self.listen), ("connect", self.connect)):
            for endpoint in endpoints:
                host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0]
                if host not in ("127.0.0.1", "localhost", "[::1]"):
                    raise InputError("zenoh", kind, f"{endpoint!r} is not on loopback (set allow_remote)")


@dataclass
class _Sub:
    inbox: Inbox[Any]
    handle: Any = field(default=None)

    def __aiter__(self) -> AsyncIterator[Any]:
        return self.inbox.__aiter__()

    def drain(self) -> list[Any]:
        return self.inbox.drain()

    async def aclose(self) -> None:
        self.inbox.close()
        if self.handle is not None:
            with contextlib.suppress(zenoh.ZError):
                self.handle.undeclare()
            self.handle = None


class ZenohBus:
    """A Zenoh peer session under one run's keys. Use as ``async with ZenohBus(keys, settings) as bus``."""

    def __init__(self, keys: Keys, settings: ZenohSettings) -> None:
        settings.check()
        self.keys = keys
        self._settings = settings
        self._session: Any = None
        self._closed = False
        self._publishers: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._loop: asyncio.AbstractEventLoop | None = None

    async def __aenter__(self) -> ZenohBus:
        if self._closed or self._session is not None:
            raise BusError("a ZenohBus cannot be reopened")
        self._loop = asyncio.get_running_loop()
        config = zenoh.Config()
        config.insert_json5("mode", '"peer"')
        config.insert_json5("scouting/multicast/enabled", "false")
        # A peer that only connects still listens on a free loopback port, so that gossip can link peers that
        # met through a third one directly (peers do not route for each other).
        listen = list(self._settings.listen) or ["tcp/127.0.0.1:0"]
        config.insert_json5("listen/endpoints", json.dumps(listen))
        config.insert_json5("connect/endpoints", json.dumps(list(self._settings.connect)))
        try:
            self._session = await asyncio.to_thread(zenoh.open, config)
        except zenoh.ZError as exc:
            raise BusError(f"cannot open a zenoh session: {exc}") from exc
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the session; gives up waiting after a few seconds so shutdown never hangs."""
        if self._closed:
            return
        self._closed = True
        session, self._session = self._session, None
        if session is None:
            return
        for pub in self._publishers.values():
            with contextlib.suppress(zenoh.ZError):
                pub.undeclare()
        self._publishers.clear()
        with contextlib.suppress(TimeoutError, zenoh.ZError):
            async with asyncio.timeout(_CLOSE_TIMEOUT_S):
                await asyncio.to_thread(session.close)

    def _live(self) -> Any:
        if self._session is None:
            raise BusError("the bus is not open")
        return self._session

    def _next_seq(self, source: str) -> int:
        seq = self._seq.get(source, 0) + 1
        self._seq[source] = seq
        return seq

    async def publish(self, key: str, message: Message, source: str) -> Message:
        """Publish ``message`` on ``key``; sets ``source`` and ``seq`` (one count per source, across keys).

        A message that already carries a ``seq`` keeps it: the loop numbers its own outputs, so a replay numbers
        them the same way.
        """
        seq = message.seq if message.seq else self._next_seq(source)
        sent = message.model_copy(update={"seq": seq, "source": source})
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._live().declare_publisher(
                key,
                encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(type(message).SCHEMA),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            self._publishers[key] = pub
        try:
            pub.put(sent.to_bytes())
        except zenoh.ZError as exc:
            raise BusError(f"cannot publish on {key}: {exc}") from exc
        return sent

    def publish_raw(self, key: str, payload: bytes, schema: str) -> None:
        """Publish bytes as they are (replay): no seq is set, the payload keeps the recorded one."""
        self._live().put(
            key,
            payload,
            encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(schema),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )

    @contextlib.asynccontextmanager
    async def subscribe(self, key_expr: str, *more: str) -> AsyncIterator[_Sub]:
        """Receive samples matching ``key_expr`` or any of ``more`` until the context exits, in one stream.

        One zenoh subscriber per expression, all putting into one inbox from zenoh's receiving thread, so samples
        from one publisher keep their order across the expressions.
        """
        assert self._loop is not None
        sub = _Sub(Inbox[Sample](self._loop))

        def on_sample(sample: Any) -> None:
            sub.inbox.put(
                Sample(str(sample.key_expr), sample.payload.to_bytes(), _schema(sample.encoding), time.time_ns())
            )

        handles = [self._live().declare_subscriber(expr, on_sample) for expr in (key_expr, *more)]
        sub.handle = handles[0]
        try:
            yield sub
        finally:
            await sub.aclose()
            for handle in handles[1:]:
                with contextlib.suppress(zenoh.ZError):
                    handle.undeclare()

    async def query(self, key: str, message: Message, timeout: float = 5.0) -> Sample:
        """Send ``message`` to the queryable on ``key``; return the first reply.

        Raises:
            BusError: when nobody answers in time, or the answer is an error.
        """
        session = self._live()
        payload = message.to_bytes()
        encoding = zenoh.Encoding.APPLICATION_JSON.with_schema(type(message).SCHEMA)

        def ask() -> list[Any]:
            return list(session.get(key, payload=payload, encoding=encoding, timeout=timeout))

        replies = await asyncio.to_thread(ask)
        for reply in replies:
            if reply.ok is not None:
                ok = reply.ok
                return Sample(str(ok.key_expr), ok.payload.to_bytes(), _schema(ok.encoding), time.time_ns())
        errors = [r.err.payload.to_string() for r in replies if r.err is not None]
        raise BusError(f"no answer on {key}" + (f": {errors[0]}" if errors else f" within {timeout} s"))

    @contextlib.asynccontextmanager
    async def serve(self, key: str, handler: QueryHandler) -> AsyncIterator[None]:
        """Answer queries on ``key``: each is handed to the loop and answered by ``handler``."""
        loop = self._loop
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
        assert self._loop is not None
        sub = _Sub(Inbox[LivelinessChange](self._loop))

        def on_sample(sample: Any) -> None:
            sub.inbox.put(LivelinessChange(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

        sub.handle = self._live().liveliness().declare_subscriber(key_expr, on_sample, history=True)
        try:
            yield sub
        finally:
            await sub.aclose()


def _schema(encoding: Any) -> str:
    text = str(encoding)
    return text.split(";", 1)[1] if ";" in text else ""
