"""McapRecorder: every sample of a run into one MCAP file. It and ``mcap_reader.py`` are the run's mcap imports.

One channel per key, JSON messages with JSON Schema schemas (``arcus.recordings.schemas``: Foxglove's own
documents for its well-known names, self-contained flattened ones for Arcus's), log time = the message's sim time in
ns, publish time = wall time of arrival, metadata and attachments. Beside the samples it records what viewers need
and nothing on the bus carries (``arcus.recordings.view``: the robot's transform and track), and the process's log lines
handed to :meth:`McapRecorder.log` as ``foxglove.Log`` messages. Observers see everything it writes, as written:
the live view (``arcus.recordings.live``), the terminal's status line (``arcus.recordings.status``). Chunks are finished
and flushed to the OS at least once a wall second, so after a SIGKILL everything up to the last complete chunk (at most
about a second of the run) is readable.

Nothing derived may cost the recording: a sample the view's code raises on is still recorded, its derived output
dropped and logged (``view_failed``, with key and source; rate-limited, ``runtime/bus/ratelimit.py``), and the next
samples derive as before (:func:`derive_safely`, which the live view uses too).

Topics leave out the run's prefix: the key ``arcus/<run>/<robot>/sim/pose`` is the topic ``/sim/pose`` (the run id and
robot are in the metadata), so one Foxglove layout (``arcus layout``) fits every recording. Keys of
another robot keep their full name. Reading a file gives each message its key back (:func:`key_of`), so what reads a
recording sees keys, from files of either form (recordings made before this change named topics by their keys).

How keys become topics and back is ``recordings/topics.py``; reading a file back, its damage included, is
``recordings/mcap_reader.py``. Both are re-exported here, where their importers have always found them.
"""

from __future__ import annotations

import contextlib
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Protocol

import structlog
from mcap.writer import CompressionType, Writer

from arcus.recordings.mcap_reader import Damage, RecordedMessage, Recording, read_recording
from arcus.recordings.schemas import channel_schema
from arcus.recordings.topics import key_of, run_prefix, topic_of
from arcus.recordings.view import ViewDeriver, log_sample, sim_time_ns
from arcus.runtime.bus.ratelimit import RejectionLog
from arcus.runtime.bus.receive import sample_source
from arcus.runtime.errors import RecordingError
from arcus.runtime.ports import Sample

__all__ = [
    "Attachment",
    "Damage",
    "McapRecorder",
    "RecordObserver",
    "RecordedMessage",
    "Recording",
    "derive_safely",
    "key_of",
    "read_recording",
    "run_prefix",
    "topic_of",
]

_FLUSH_EVERY_S = 1.0
log = structlog.get_logger(component="recorder")


def derive_safely(view: ViewDeriver, sample: Sample, failures: RejectionLog) -> list[Sample]:
    """Return what ``view`` derives from ``sample``; if its code raises, log that (key, source, error; through
    ``failures``, rate-limited) and return nothing: one sample's failure, never the recording's."""
    try:
        return view.derive(sample)
    except Exception as exc:  # the view is for viewers: whatever breaks in it, the samples are still recorded
        failures.rejected(sample.key, sample_source(sample.payload), f"{type(exc).__name__}: {exc}")
        return []


def finish_safely(view: ViewDeriver, wall_ns: int, failures: RejectionLog) -> list[Sample]:
    """Return ``view``'s last tracks; if its code raises, log that and return nothing (the file is still finished)."""
    try:
        return view.finish(wall_ns)
    except Exception as exc:  # as in derive_safely
        failures.rejected("view/track", "recorder", f"{type(exc).__name__}: {exc}")
        return []


@dataclass(frozen=True, slots=True)
class Attachment:
    """A file stored inside the recording."""

    name: str
    media_type: str
    data: bytes


class RecordObserver(Protocol):
    """Sees every message the recorder writes: opened when the recorder opens, closed when it closes."""

    def open(self) -> None:
        """Start (a server, a display); raise RecordingError if it cannot."""

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        """One message as recorded: its topic (``topic_of`` its key), schema name and document, JSON payload and log
        time (sim ns)."""

    def close(self) -> None:
        """Stop; called once, after the file is finished."""


class McapRecorder:
    """Writes samples to an MCAP file. ``with McapRecorder(path, ...) as rec: rec.write(sample)``.

    Args:
        path: the file to write.
        metadata: the ``arcus`` metadata record (run id, robot, ...).
        attachments: files to attach.
        chunk_size: bytes per chunk before compression.
        views: derive the viewers' transform and track (``True``: a new :class:`ViewDeriver`; or the one to use).
        observers: what sees every message written, as written.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata: dict[str, str],
        attachments: Sequence[Attachment] = (),
        chunk_size: int = 256 * 1024,
        views: bool | ViewDeriver = True,
        observers: Sequence[RecordObserver] = (),
    ) -> None:
        self.path = Path(path)
        self._metadata = metadata
        self._prefix = run_prefix(metadata)
        self._attachments = attachments
        self._chunk_size = chunk_size
        self._file: BinaryIO | None = None
        self._writer: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._last_log_ns = 0
        self._last_flush = 0.0
        self._closed = False
        self._view = views if isinstance(views, ViewDeriver) else ViewDeriver() if views else None
        self._view_failures = RejectionLog(log, "view_failed")
        self._observers = tuple(observers)
        self._logs: deque[tuple[str, int, str, str]] = deque()
        self.count = 0
        #: Why the recording stopped before its end ("" while it goes on): the disk full, the file system read-only.
        #: What was written up to there reads back as a file cut short; later samples are counted in ``dropped``.
        self.failure = ""
        self.dropped = 0

    def __enter__(self) -> McapRecorder:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Create the file and write the header, metadata and attachments.

        Raises:
            RecordingError: when the file cannot be created, or the recorder was used before.
        """
        if self._closed or self._writer is not None:
            raise RecordingError("a recorder cannot be reopened")
        for observer in self._observers:
            observer.open()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc.strerror}") from exc
        # Chunk CRCs were always written; the data-section CRC (header, metadata, attachments, indexes) since issue 22.
        self._writer = Writer(
            self._file, chunk_size=self._chunk_size, compression=CompressionType.ZSTD, enable_data_crcs=True
        )
        self._writer.start(profile="", library="arcus")
        self._writer.add_metadata("arcus", self._metadata)
        now = time.time_ns()
        for item in self._attachments:
            self._writer.add_attachment(
                create_time=now, log_time=0, name=item.name, media_type=item.media_type, data=item.data
            )
        self._writer.flush()
        self._last_flush = time.monotonic()

    def _channel(self, key: str, schema: str) -> int:
        channel = self._channels.get(key)
        if channel is not None:
            return channel
        assert self._writer is not None
        schema_id = self._schemas.get(schema)
        if schema_id is None:
            body = channel_schema(schema)
            schema_id = self._writer.register_schema(name=schema or "json", encoding="jsonschema", data=body)
            self._schemas[schema] = schema_id
        topic = topic_of(key, self._prefix)
        channel = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
        self._channels[key] = channel
        return channel

    def log(self, topic: str, level: int, message: str, name: str) -> None:
        """Queue a log line for ``topic`` (``foxglove.Log``; level 1 debug .. 5 fatal); any thread may call this.

        It is written with the next sample (or at close), at the latest sim time recorded by then.
        """
        self._logs.append((topic, level, message, name))

    def write(self, sample: Sample) -> None:
        """Append one sample and what it derives; its log time is its sim time (the last one seen if it has none).

        Once the file cannot be written (``failure``), samples are counted and dropped: the run goes on.
        """
        if self.failure:
            self.dropped += 1
            return
        if self._writer is None:
            raise RecordingError("the recorder is not open")
        try:
            self._write_logs(sample.wall_ns)
            self._write(sample)
            if self._view is not None:
                for derived in derive_safely(self._view, sample, self._view_failures):
                    self._write(derived)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """Stop writing for good (the disk is full, the file system read-only): say so once, keep the run going."""
        self.failure = f"cannot write {self.path}: {exc.strerror or exc}"
        self._writer = None
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
        log.error("recording_failed", path=str(self.path), error=exc.strerror or str(exc), messages=self.count)

    def _write_logs(self, wall_ns: int) -> None:
        while self._logs:
            topic, level, message, name = self._logs.popleft()
            self._write(
                log_sample(
                    topic, level, message, name, sim_time=self._last_log_ns / 1e9, seq=self.count, wall_ns=wall_ns
                )
            )

    def _write(self, sample: Sample) -> None:
        assert self._writer is not None
        log_ns = sim_time_ns(sample.payload)
        if log_ns is None:
            log_ns = self._last_log_ns
        self._last_log_ns = max(self._last_log_ns, log_ns)
        self._writer.add_message(
            self._channel(sample.key, sample.schema),
            log_time=log_ns,
            data=sample.payload,
            publish_time=sample.wall_ns,
            sequence=self.count,
        )
        self.count += 1
        if self._observers:
            document = channel_schema(sample.schema)
            topic = topic_of(sample.key, self._prefix)
            for observer in self._observers:
                try:
                    observer.publish(topic, sample.schema, document, sample.payload, log_ns)
                except Exception as exc:  # a viewer's fault must not cost the recording
                    self._observer_failed(observer, exc)
        if time.monotonic() - self._last_flush >= _FLUSH_EVERY_S:
            # Not self.flush(): a failure here must stop the caller's loop (logs, derived samples) through its own
            # `except OSError`, not leave it writing on with no writer.
            self._writer.flush()
            self._last_flush = time.monotonic()

    def _observer_failed(self, observer: RecordObserver, exc: Exception) -> None:
        """Drop an observer that raised, and say so once on the terminal and in the log."""
        self._observers = tuple(o for o in self._observers if o is not observer)
        log.warning("observer_failed", observer=type(observer).__name__, error=f"{type(exc).__name__}: {exc}")

    def flush(self) -> None:
        """Finish the chunk in progress and write it out."""
        if self._writer is not None:
            try:
                self._writer.flush()
            except OSError as exc:
                self._fail(exc)
            self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and close the file. Idempotent. A file that cannot be finished stays readable up to
        its last complete chunk (``failure`` says why)."""
        if self._closed:
            return
        self._closed = True
        if self._writer is not None:
            try:
                now = time.time_ns()
                self._write_logs(now)
                for derived in finish_safely(self._view, now, self._view_failures) if self._view is not None else ():
                    self._write(derived)
                self._view_failures.flush()
                self._writer.finish()
            except OSError as exc:
                self._fail(exc)
        if self._file is not None:
            try:
                self._file.close()
            except OSError as exc:  # the last buffered bytes could not be written
                if not self.failure:
                    self._fail(exc)
        for observer in self._observers:
            observer.close()
