"""FoxgloveLiveView: what the recorder writes, served live over the Foxglove WebSocket protocol. The only module that
imports foxglove-sdk (the ``arcus[live]`` extra).

The recorder hands it every message it writes (the bus's samples, the derived transform and track, the log lines), so
the live view has the same channels, schema documents and log times (sim time) as the recording. It listens on
127.0.0.1 only; Foxglove connects to ``ws://127.0.0.1:<port>``.

Complete from the first message: a WebSocket client can only subscribe to a channel it has seen advertised, so

- the channels a run writes (:data:`RUN_CHANNELS`) are advertised when the server opens, before any data flows, and a
  channel met later is advertised on its first message;
- each channel's latest message (the last :data:`LOG_BACKLOG` on the log channel) is kept, and sent to a client when
  it subscribes, to that client alone: one that connects mid-run gets the scene, the mission's status, the current
  graph and plan at once, and one that subscribes to a channel advertised by its first message gets that message.

Lockstep's markers (``arcus.Tick`` on ``sim/tick`` and ``lockstep/*``, about three a sim second, for the harness)
are left off unless ``markers=True``.
"""

from __future__ import annotations

import asyncio
import importlib.util
import threading
import time
from collections import deque
from typing import Any

from arcus.recordings.mcap_recorder import derive_safely, log
from arcus.recordings.schemas import channel_schema
from arcus.recordings.topics import topic_of
from arcus.recordings.view import ViewDeriver, log_sample, sim_time_ns
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.errors import InputError, RecordingError
from arcus.runtime.logs import LogEvent, tap_logs
from arcus.runtime.ports import Bus, Sample

__all__ = ["DEFAULT_PORT", "LOG_BACKLOG", "MARKER_SCHEMA", "RUN_CHANNELS", "FoxgloveLiveView", "feed_live"]

#: Foxglove's default port for its WebSocket data source.
DEFAULT_PORT = 8765

#: Log lines kept for a client that subscribes to the log channel late.
LOG_BACKLOG = 200

#: The schema of lockstep's markers, which the live view leaves off by default.
MARKER_SCHEMA = "arcus.Tick"

#: The channels a run writes (topic as recorded: schema name), advertised before its data flows. A channel not
#: listed here is advertised on its first message. ``tests/integration/spine/test_live.py`` checks the list against
#: what a level c run writes.
RUN_CHANNELS = {
    "/analysis/ops": "arcus.ModelOp",
    "/analysis/problems": "arcus.Problem",
    "/gauge/heartbeat": "arcus.Heartbeat",
    "/gauge/ops": "arcus.ModelOp",
    "/log/daemon": "foxglove.Log",
    "/loop/inputs": "arcus.LoopInput",
    "/mission/done": "arcus.MissionDone",
    "/mission/status": "arcus.MissionStatus",
    "/model/changes": "arcus.ModelChange",
    "/perturb/applied": "arcus.Perturbed",
    "/perturb/report": "arcus.PerturbReport",
    "/plan/plans": "arcus.Plan",
    "/probe/battery": "arcus.BatteryReport",
    "/probe/heartbeat": "arcus.Heartbeat",
    "/probe/ig": "arcus.IgReport",
    "/probe/location": "arcus.LocationReport",
    "/probe/obstacle": "arcus.ObstacleReport",
    "/sim/battery": "arcus.Battery",
    "/sim/clock": "arcus.Clock",
    "/sim/ig": "arcus.IgEvent",
    "/sim/pose": "foxglove.PoseInFrame",
    "/sim/scan": "foxglove.LaserScan",
    "/sim/scene": "foxglove.SceneUpdate",
    "/tactic/effects": "arcus.EffectExchange",
    "/tactic/graph": "arcus.RunGraph",
    "/tactic/ops": "arcus.ModelOp",
    "/tactic/outcome": "arcus.TacticOutcome",
    "/view/tf": "foxglove.FrameTransform",
    "/view/track": "foxglove.PosesInFrame",
}

#: How long the server stays up after the run's last message, so clients receive what was sent last (wall clock,
#: pacing only).
_LINGER_S = 0.5

#: Outgoing messages buffered per client before the oldest is dropped (the SDK's default is 1024; a viewer that
#: stalls a second at a fast run's pace would lose messages).
_BACKLOG = 16384


class FoxgloveLiveView:
    """A Foxglove WebSocket server with one channel per recorded topic. ``with FoxgloveLiveView(port) as live: ...``.

    Args:
        port: the TCP port on 127.0.0.1 (0: any free one; :attr:`port` says which).
        on_subscribe: called with a topic's name when a client subscribes to it (tests wait on it).
        markers: serve lockstep's markers too (``arcus.Tick``).
        advertise: the channels to advertise at once (topic: schema name; default :data:`RUN_CHANNELS`).
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        *,
        on_subscribe: Any = None,
        markers: bool = False,
        advertise: dict[str, str] | None = None,
    ) -> None:
        if importlib.util.find_spec("foxglove") is None:
            raise InputError(
                "--live", "", "the live view needs foxglove-sdk, which is optional: pip install 'arcus[live]'"
            )
        if not 0 <= port <= 65535:
            raise InputError("--live", "", f"{port} is not a TCP port (0 to 65535)")
        self._requested_port = port
        self._on_subscribe = on_subscribe
        self._markers = markers
        self._advertise = RUN_CHANNELS if advertise is None else advertise
        self._server: Any = None
        self._context: Any = None
        self._channels: dict[str, Any] = {}
        self._latest: dict[str, deque[tuple[bytes, int]]] = {}
        self._lock = threading.Lock()  # publish runs on the recorder's thread, on_subscribe on the server's
        self._sent_since_open = False
        self.port = 0

    def __enter__(self) -> FoxgloveLiveView:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Start the server and advertise the run's channels; a no-op if it is already open (a caller may open it
        before handing it to the recorder, to connect viewers before the run starts).

        Raises:
            RecordingError: when the port cannot be listened on.
        """
        if self._server is not None:
            return
        import foxglove
        from foxglove.websocket import ServerListener

        view = self

        class _Listener(ServerListener):  # the Protocol's other callbacks keep their no-op defaults
            def on_subscribe(self, client: Any, channel: Any) -> None:
                view._subscribed(client.id, channel.topic)

        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name="arcus",
                host="127.0.0.1",
                port=self._requested_port,
                context=self._context,
                server_listener=_Listener(),
                message_backlog_size=_BACKLOG,
            )
        except Exception as exc:  # foxglove raises its own error types for a port in use
            raise RecordingError(f"cannot serve the live view on 127.0.0.1:{self._requested_port}: {exc}") from exc
        self.port = int(self._server.port)
        from arcus.recordings.schemas import channel_schema

        with self._lock:
            for topic, schema in self._advertise.items():
                self._channel(topic, schema, channel_schema(schema))

    def _channel(self, topic: str, schema: str, document: bytes) -> Any:
        channel = self._channels.get(topic)
        if channel is None:
            import foxglove

            definition = foxglove.Schema(name=schema or "json", encoding="jsonschema", data=document)
            channel = foxglove.Channel(topic, schema=definition, message_encoding="json", context=self._context)
            self._channels[topic] = channel
        return channel

    def _subscribed(self, client_id: int, topic: str) -> None:
        """A client subscribed to ``topic``: send it, and it alone, what the channel holds so far."""
        with self._lock:
            channel = self._channels.get(topic)
            for payload, log_ns in self._latest.get(topic, ()):
                if channel is not None:
                    channel.log(payload, log_time=log_ns, sink_id=client_id)
        if self._on_subscribe is not None:
            self._on_subscribe(topic)

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        """Send one message on ``topic`` (advertised with ``schema`` and its ``document`` if it was not yet), and
        keep it for clients that subscribe later."""
        if self._server is None or (schema == MARKER_SCHEMA and not self._markers):
            return
        with self._lock:
            kept = self._latest.get(topic)
            if kept is None:
                kept = self._latest[topic] = deque(maxlen=LOG_BACKLOG if schema == "foxglove.Log" else 1)
            kept.append((payload, log_ns))
            self._channel(topic, schema, document).log(payload, log_time=log_ns)
            self._sent_since_open = True

    def close(self) -> None:
        """Stop the server (after a moment, so clients receive the last messages). Idempotent."""
        server, self._server = self._server, None
        if server is not None:
            if self._sent_since_open:
                time.sleep(_LINGER_S)
            for channel in self._channels.values():
                channel.close()
            server.stop()


async def feed_live(bus: Bus, live: FoxgloveLiveView, ready: asyncio.Event | None = None) -> None:
    """Serve every sample of ``bus.keys.all()``, what it derives (``arcus.recordings.view``) and this process's log
    lines on ``live`` until cancelled: what a recording of the run would hold, for a process that records nothing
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
