"""FoxgloveLiveView: what the recorder writes, served live over the Foxglove WebSocket protocol. The only module that
imports foxglove-sdk (the ``arcus[live]`` extra).

The recorder hands it every message it writes (the bus's samples, the derived transform and track, the log lines), so
the live view has the same channels, schema documents and log times (sim time) as the recording. It listens on
127.0.0.1 only; Foxglove connects to ``ws://127.0.0.1:<port>``.
"""

from __future__ import annotations

import asyncio
import importlib.util
from collections import deque
from typing import Any

from recordings.mcap_recorder import derive_safely, log, topic_of
from recordings.schemas import channel_schema
from recordings.view import ViewDeriver, log_sample, sim_time_ns
from runtime.errors import InputError, RecordingError
from runtime.logs import LogEvent, tap_logs
from runtime.ports import Bus, Sample
from runtime.ratelimit import RejectionLog

__all__ = ["DEFAULT_PORT", "FoxgloveLiveView", "feed_live"]

#: Foxglove's default port for its WebSocket data source.
DEFAULT_PORT = 8765


class FoxgloveLiveView:
    """A Foxglove WebSocket server with one channel per recorded topic. ``with FoxgloveLiveView(port) as live: ...``.

    Args:
        port: the TCP port on 127.0.0.1 (0: any free one; :attr:`port` says which).
        on_subscribe: called with a topic's name when a client subscribes to it (tests wait on it).
    """

    def __init__(self, port: int = DEFAULT_PORT, *, on_subscribe: Any = None) -> None:
        if importlib.util.find_spec("foxglove") is None:
            raise InputError(
                "--live", "", "the live view needs foxglove-sdk, which is optional: pip install 'arcus[live]'"
            )
        self._requested_port = port
        self._on_subscribe = on_subscribe
        self._server: Any = None
        self._context: Any = None
        self._channels: dict[str, Any] = {}
        self.port = 0

    def __enter__(self) -> FoxgloveLiveView:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Start the server.

        Raises:
            RecordingError: when the port cannot be listened on.
        """
        import foxglove
        from foxglove.websocket import ServerListener

        on_subscribe = self._on_subscribe

        class _Listener(ServerListener):  # the Protocol's other callbacks keep their no-op defaults
            def on_subscribe(self, client: Any, channel: Any) -> None:
                if on_subscribe is not None:
                    on_subscribe(channel.topic)

        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name="arcus",
                host="127.0.0.1",
                port=self._requested_port,
                context=self._context,
                server_listener=_Listener(),
            )
        except Exception as exc:  # foxglove raises its own error types for a port in use
            raise RecordingError(f"cannot serve the live view on 127.0.0.1:{self._requested_port}: {exc}") from exc
        self.port = int(self._server.port)

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        """Send one message on ``topic`` (advertised with ``schema`` and its ``document`` the first time)."""
        if self._server is None:
            return
        channel = self._channels.get(topic)
        if channel is None:
            import foxglove

            definition = foxglove.Schema(name=schema or "json", encoding="jsonschema", data=document)
            channel = foxglove.Channel(topic, schema=definition, message_encoding="json", context=self._context)
            self._channels[topic] = channel
        channel.log(payload, log_time=log_ns)

    def close(self) -> None:
        """Stop the server. Idempotent."""
        server, self._server = self._server, None
        if server is not None:
            for channel in self._channels.values():
                channel.close()
            server.stop()


async def feed_live(bus: Bus, live: FoxgloveLiveView, ready: asyncio.Event | None = None) -> None:
    """Serve every sample of ``bus.keys.all()``, what it derives (``recordings.view``) and this process's log lines
    on ``live`` until cancelled: what a recording of the run would hold, for a process that records nothing
    (``arcus daemon --live``). Opens and closes ``live``."""
    view = ViewDeriver()
    view_failures = RejectionLog(log, "view_failed")
    logs: deque[LogEvent] = deque()
    log_topic = bus.keys.key("log", "daemon")
    prefix = f"{bus.keys.root}/{bus.keys.robot}/"  # topics as a recording names them (``topic_of``)
    last_ns = 0
    count = 0

    def send(sample: Sample) -> None:
        nonlocal last_ns, count
        log_ns = sim_time_ns(sample.payload)
        last_ns = max(last_ns, log_ns if log_ns is not None else last_ns)
        live.publish(
            topic_of(sample.key, prefix),
            sample.schema,
            channel_schema(sample.schema),
            sample.payload,
            log_ns or last_ns,
        )
        count += 1

    with live, tap_logs(logs.append):
        async with bus.subscribe(bus.keys.all()) as inbox:
            if ready is not None:
                ready.set()
            try:
                async for sample in inbox:
                    while logs:
                        event = logs.popleft()
                        line = log_sample(
                            log_topic, event.level, event.text, event.name, sim_time=last_ns / 1e9, seq=count, wall_ns=0
                        )
                        send(line)
                    send(sample)
                    for derived in derive_safely(view, sample, view_failures):
                        send(derived)
            finally:
                view_failures.flush()
