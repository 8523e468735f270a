"""The client of CP1's test-harness API (``cp1-th.yaml``) on HTTPX: the only module that imports it.

A harness of this contract handles one request at a time, so every call goes through one sender task, in order;
the run never waits on it (a status is queued and the gate goes on). ``/ready`` is retried with backoff until the
harness answers or a stated time has passed; a status, ``/done`` or ``/error`` is retried a few times, then given up
with a log line.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from dataclasses import dataclass
from typing import Any, Self

import httpx
import structlog
from pydantic import ValidationError

from arcus.runtime.cp1ta.contract import DoneParams, ErrorParams, ReadyReply, StatusParams
from arcus.runtime.errors import ArcusError, InputError

__all__ = ["HarnessClient", "HarnessUnreachable"]

log = structlog.get_logger(component="cp1ta")

_BACKOFF_S = (0.25, 0.5, 1.0, 2.0, 4.0)  # then 4 s between tries
_ATTEMPTS = 3  # per status, /done, /error
_STOP_TIMEOUT_S = 10.0


class HarnessUnreachable(ArcusError):
    """Raised when the harness did not answer ``/ready`` in the time given, or a message could not be delivered."""


@dataclass
class _Outgoing:
    path: str
    body: dict[str, Any]
    sent: asyncio.Future[bool] | None


class HarnessClient:
    """Talks to one harness at ``base_url``; an async context manager (``async with HarnessClient(url) as th``)."""

    def __init__(self, base_url: str, *, timeout_s: float = 10.0) -> None:
        self._client = httpx.AsyncClient(base_url=base_url.rstrip("/"), timeout=timeout_s)
        self._queue: asyncio.Queue[_Outgoing | None] = asyncio.Queue()
        self._sender: asyncio.Task[None] | None = None
        self.base_url = base_url.rstrip("/")
        self.sent: list[dict[str, Any]] = []  # every body delivered, with its path (for the summary and tests)

    async def __aenter__(self) -> Self:
        await self._client.__aenter__()
        self._sender = asyncio.create_task(self._send_all())
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Deliver what is queued (under a deadline), then close."""
        if self._sender is not None:
            self._queue.put_nowait(None)
            with contextlib.suppress(TimeoutError, asyncio.CancelledError):
                await asyncio.wait_for(asyncio.shield(self._sender), _STOP_TIMEOUT_S)
            self._sender.cancel()
            await asyncio.gather(self._sender, return_exceptions=True)
            self._sender = None
        await self._client.aclose()

    async def ready(self, within_s: float) -> ReadyReply:
        """Post ``/ready`` until the harness answers 200 (backing off), and return the test configuration.

        Raises:
            HarnessUnreachable: no 200 within ``within_s`` wall seconds.
            InputError: the harness answered with a body that is not a configuration.
        """
        deadline = time.monotonic() + within_s
        attempt = 0
        last = "no answer"
        while True:
            try:
                response = await self._client.post("/ready")
                if response.status_code == 200:
                    break
                last = f"HTTP {response.status_code}"
            except httpx.HTTPError as exc:
                last = type(exc).__name__
            wait = _BACKOFF_S[min(attempt, len(_BACKOFF_S) - 1)]
            attempt += 1
            if time.monotonic() + wait > deadline:
                raise HarnessUnreachable(
                    f"the harness at {self.base_url} did not answer /ready in {within_s:g} s ({attempt} tries, "
                    f"last: {last})"
                )
            log.info("ready_retry", harness=self.base_url, attempt=attempt, last=last)
            await asyncio.sleep(wait)
        source = f"{self.base_url}/ready"
        try:
            data = response.json()
        except ValueError:
            raise InputError(source, "", "the reply is not JSON") from None
        try:
            return ReadyReply.model_validate(data)
        except ValidationError as exc:
            first = exc.errors()[0]
            field = ".".join(str(p) for p in first["loc"])
            raise InputError(source, field, first["msg"]) from None

    def status(self, status: StatusParams) -> None:
        """Queue a status message; it is sent after the ones before it, and the caller does not wait."""
        self._queue.put_nowait(_Outgoing("/status", status.body(), None))

    async def done(self, done: DoneParams) -> bool:
        """Send ``/done`` after every status queued before it; whether the harness took it."""
        return await self._deliver("/done", done.body())

    async def error(self, error: ErrorParams) -> bool:
        """Send ``/error`` after every status queued before it; whether the harness took it."""
        return await self._deliver("/error", error.body())

    async def _deliver(self, path: str, body: dict[str, Any]) -> bool:
        sent = asyncio.get_running_loop().create_future()
        self._queue.put_nowait(_Outgoing(path, body, sent))
        result: bool = await sent
        return result

    async def _send_all(self) -> None:
        while (item := await self._queue.get()) is not None:
            ok = await self._post(item.path, item.body)
            if item.sent is not None and not item.sent.done():
                item.sent.set_result(ok)

    async def _post(self, path: str, body: dict[str, Any]) -> bool:
        last = ""
        for attempt in range(_ATTEMPTS):
            try:
                response = await self._client.post(path, json=body)
            except httpx.HTTPError as exc:
                last = type(exc).__name__
            else:
                if response.status_code == 200:
                    self.sent.append({"path": path, **body})
                    log.info("harness_told", path=path, status=body.get("status", ""))
                    return True
                last = f"HTTP {response.status_code}: {response.text[:200]}"
                if 400 <= response.status_code < 500:
                    break  # the harness refused this body: sending it again changes nothing
            await asyncio.sleep(_BACKOFF_S[attempt])
        log.warning("harness_not_told", path=path, status=body.get("status", ""), last=last)
        return False
