"""McapRecorder: every sample of a run into one MCAP file. The only module that imports mcap.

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
"""

from __future__ import annotations

import contextlib
import io
import stat
import struct
import time
import zlib
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Protocol

import structlog
import zstandard
from mcap.exceptions import McapError
from mcap.records import Attachment as McapAttachment
from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import DataEnd as McapDataEnd
from mcap.records import Message as McapMessage
from mcap.records import Metadata as McapMetadata
from mcap.records import Schema as McapSchema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from arcus.recordings.schemas import channel_schema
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


_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True, slots=True)
class Attachment:
    """A file stored inside the recording."""

    name: str
    media_type: str
    data: bytes


def run_prefix(metadata: Mapping[str, str]) -> str:
    """The key prefix a recording's topics leave out, ``arcus/<run>/<robot>/``; "" when the metadata names no run."""
    run = metadata.get("run_id", "")
    return f"arcus/{run}/{metadata.get('robot', 'bot')}/" if run else ""


def topic_of(key: str, prefix: str) -> str:
    """The topic a key is recorded on: ``/layer/name`` for a key under ``prefix``, any other key as it is."""
    return "/" + key[len(prefix) :] if prefix and key.startswith(prefix) else key


def key_of(topic: str, prefix: str) -> str:
    """The key a recorded topic came from (a topic that holds its whole key, as older files do, is that key)."""
    return prefix + topic[1:] if prefix and topic.startswith("/") else topic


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


# --- reading back --------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One recorded message; ``topic`` is the key it was recorded from (``key_of`` the file's topic)."""

    topic: str
    schema: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class Recording:
    """What a file holds: its messages (in file order), metadata, attachments, whether it was complete, the
    schema documents by schema name, and each key's topic in the file."""

    messages: list[RecordedMessage]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    complete: bool
    schemas: dict[str, bytes] = field(default_factory=dict)
    file_topics: dict[str, str] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)  # every damaged part found (CRC mismatch, no record there)
    beyond: int = 0  # messages readable after the first damage that lost messages (not in ``messages``)
    data_crc: bool | None = True  # whether the file carries a data-section CRC (None: cut before it could say)

    def topics(self) -> dict[str, int]:
        """Return message counts per topic."""
        counts: dict[str, int] = {}
        for m in self.messages:
            counts[m.topic] = counts.get(m.topic, 0) + 1
        return dict(sorted(counts.items()))

    def channels(self) -> dict[str, int]:
        """Return message counts per topic as the file names it (what a viewer lists)."""
        return {self.file_topics.get(key, key): count for key, count in self.topics().items()}


#: What parsing a damaged record raises: a cut inside a record's fixed-size fields (struct.error), a chunk whose
#: compressed bytes were altered (ZstdError), a CRC that does not match (a ValueError), a record that does not parse.
_DAMAGED = (McapError, ValueError, EOFError, KeyError, AssertionError, OSError, struct.error, zstandard.ZstdError)

_OP_HEADER, _OP_FOOTER, _OP_CHUNK, _OP_ATTACHMENT, _OP_METADATA, _OP_DATA_END = 0x01, 0x02, 0x06, 0x09, 0x0C, 0x0F
_KNOWN_OPS = frozenset(range(0x01, 0x11))
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc
_COMPRESSIONS = (b"zstd", b"lz4", b"")


@dataclass(frozen=True)
class Damage:
    """One damaged part of a recording: where it is (bytes), what it was, and the sim times it covered if known.

    ``lost`` says whether messages were lost with it (a chunk, or bytes that may have held one); damage to the
    summary or the indexes loses nothing (the data section holds every record).
    """

    offset: int
    length: int
    what: str  # the part: "chunk", "attachment spec.json", "summary", "bytes"...
    why: str  # "CRC mismatch", "no record there", "does not parse (...)"
    lost: bool
    from_s: float | None = None
    until_s: float | None = None

    def render(self) -> str:
        """One phrase: ``chunk at byte 12345 (2048 bytes, sim 20.1 to 41.0 s): CRC mismatch``."""
        times = ""
        if self.from_s is not None and self.until_s is not None:
            times = f", sim {self.from_s:.1f} to {self.until_s:.1f} s"
        return f"{self.what} at byte {self.offset} ({self.length} bytes{times}): {self.why}"


@dataclass
class _Scan:
    """What walking a file's bytes found: its records by kind, the damage, whether it was finished."""

    records: list[Any] = field(default_factory=list)  # (offset, mcap record) in file order, chunks broken up
    damage: list[Damage] = field(default_factory=list)
    finished: bool = False  # the footer and closing magic are there
    data_crc: bool | None = None  # the file carries a data-section CRC (written since issue 22); None: no data end
    lost_at: int | None = None  # the offset of the first damage that lost messages


def _u64(data: bytes, at: int) -> int:
    value: int = struct.unpack_from("<Q", data, at)[0]
    return value


def _u32(data: bytes, at: int) -> int:
    value: int = struct.unpack_from("<I", data, at)[0]
    return value


def _chunk_length(data: bytes, at: int, end: int) -> int | None:
    """The exact length of a chunk record's body at ``at`` (after opcode and length), or None if none is there."""
    base = at + 9
    if base + 28 > end:
        return None
    name_length = _u32(data, base + 28)
    name = data[base + 32 : base + 32 + name_length]
    if name not in _COMPRESSIONS or base + 32 + name_length + 8 > end:
        return None
    records = _u64(data, base + 32 + name_length)
    exact = 28 + 4 + name_length + 8 + records
    return exact if base + exact <= end else None


def _resync(data: bytes, start: int, end: int) -> int:
    """The offset of the next record that is surely one (a chunk whose header adds up, or the data end), or ``end``."""
    at = start
    while at < end:
        candidates = [i for i in (data.find(b"\x06", at, end), data.find(b"\x0f", at, end)) if i >= 0]
        if not candidates:
            return end
        at = min(candidates)
        if data[at] == _OP_CHUNK:
            exact = _chunk_length(data, at, end)
            if exact is not None and _u64(data, at + 1) == exact:
                return at
        elif at + 13 <= end and _u64(data, at + 1) == 4:
            return at
        at += 1
    return end


def _read_one(data: bytes, at: int, length: int) -> Any:
    """The mcap record at ``at`` (opcode, length, body), parsed as mcap reads it."""
    stream = io.BytesIO(data[at : at + 9 + length])
    return next(iter(StreamReader(stream, skip_magic=True, emit_chunks=True, record_size_limit=None).records))


def _damage(scan: _Scan, item: Damage) -> None:
    scan.damage.append(item)
    if item.lost and scan.lost_at is None:
        scan.lost_at = item.offset


def _scan(data: bytes) -> _Scan:
    """Walk every record of the data section, checking each CRC the file carries; resynchronise past damage.

    Chunks are checked against their CRC (always written) and broken up; attachments against theirs; the data section
    against the CRC in its end record and the summary against the footer's (written since issue 22; a file without
    them has its chunks and attachments checked only). A broken record frame is skipped to the next chunk that adds up.
    """
    scan = _Scan()
    end = len(data)
    summary_start = 0
    if data[-len(_MAGIC) :] == _MAGIC and end >= 2 * len(_MAGIC) + _FOOTER_SIZE:
        footer = end - len(_MAGIC) - _FOOTER_SIZE
        if data[footer] == _OP_FOOTER and _u64(data, footer + 1) == 20:
            scan.finished = True
            summary_start = _u64(data, footer + 9)
            crc = _u32(data, footer + 25)
            if not 0 < summary_start <= footer:
                _damage(scan, Damage(footer, _FOOTER_SIZE, "footer", "summary offset out of the file", lost=False))
                summary_start = 0
            elif crc and zlib.crc32(data[summary_start : footer + 25]) != crc:
                _damage(scan, Damage(summary_start, footer - summary_start, "summary", "CRC mismatch", lost=False))
            end = footer  # the data end record ends the walk; a damaged summary offset must not cut it short
    if data[: len(_MAGIC)] != _MAGIC:
        _damage(scan, Damage(0, len(_MAGIC), "magic", "not MCAP's", lost=False))
    at = len(_MAGIC)
    while at + 9 <= end:
        op, length = data[at], _u64(data, at + 1)
        if op == _OP_CHUNK:
            exact = _chunk_length(data, at, end)
            length = exact if exact is not None else length
        if op in _KNOWN_OPS and at + 9 + length > end and not scan.finished:
            break  # the record a kill cut off: the file is cut short here, not damaged
        if op not in _KNOWN_OPS or at + 9 + length > end:
            nxt = _resync(data, at + 1, end)
            _damage(scan, Damage(at, nxt - at, "bytes", "no record there", lost=True))
            at = nxt
            continue
        try:
            record = _read_one(data, at, length)
        except _DAMAGED as exc:
            _damage(scan, Damage(at, 9 + length, _OP_NAMES.get(op, "record"), _why(exc), lost=op == _OP_CHUNK))
            at += 9 + length
            continue
        if isinstance(record, McapChunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except _DAMAGED as exc:
                times = (record.message_start_time / 1e9, record.message_end_time / 1e9)
                _damage(scan, Damage(at, 9 + length, "chunk", _why(exc), lost=True, from_s=times[0], until_s=times[1]))
            else:
                scan.records.extend((at, r) for r in inner)
        elif isinstance(record, McapAttachment):
            crc = _u32(data, at + 9 + length - 4)
            if crc and zlib.crc32(data[at + 9 : at + 9 + length - 4]) != crc:
                _damage(scan, Damage(at, 9 + length, f"attachment {record.name}", "CRC mismatch", lost=False))
            else:
                scan.records.append((at, record))
        elif isinstance(record, McapDataEnd):
            scan.data_crc = record.data_section_crc != 0
            if scan.data_crc and zlib.crc32(data[:at]) != record.data_section_crc and not scan.damage:
                _damage(
                    scan,
                    Damage(
                        0,
                        at,
                        "data section",
                        "CRC mismatch outside every chunk (header, metadata or indexes)",
                        lost=False,
                    ),
                )
            break
        else:
            scan.records.append((at, record))
        at += 9 + length
    return scan


_OP_NAMES = {_OP_HEADER: "header", _OP_CHUNK: "chunk", _OP_ATTACHMENT: "attachment", _OP_METADATA: "metadata"}


def _why(exc: BaseException) -> str:
    if isinstance(exc, CRCValidationError):
        return "CRC mismatch"
    text = " ".join(str(exc).split())
    return f"does not parse ({type(exc).__name__}{': ' + text[:80] if text else ''})"


def read_recording(path: str | Path) -> Recording:
    """Read an MCAP file, checking the CRCs it carries; what a damaged or cut-short file holds up to the first loss.

    A file cut short (SIGKILL) yields what its complete chunks hold. A damaged one (a chunk whose CRC fails, bytes
    that are no record) yields the messages before the first part that lost messages, and says where each damaged
    part is (``Recording.damage``); ``complete`` is False for both.

    Raises:
        RecordingError: when the file is missing, not a regular file (a FIFO, a device: reading it could block for
            ever), or is not MCAP at all.
    """
    path = Path(path)
    try:
        kind = path.stat().st_mode
    except OSError as exc:
        raise RecordingError(f"cannot open {path}: {exc.strerror}") from exc
    if not stat.S_ISREG(kind):
        raise RecordingError(f"{path} is not a regular file (a FIFO, a device or a folder): give a recording")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from exc
    if data[: len(_MAGIC)] != _MAGIC and data[-len(_MAGIC) :] != _MAGIC:
        raise RecordingError(f"{path} is not an MCAP file")
    scan = _scan(data)
    return _recording(scan, path)


def _recording(scan: _Scan, path: Path) -> Recording:
    schemas: dict[int, str] = {}
    documents: dict[str, bytes] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: list[RecordedMessage] = []
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    beyond = 0
    for at, record in scan.records:
        if isinstance(record, McapSchema):
            schemas[record.id] = record.name
            documents.setdefault(record.name, record.data)
        elif isinstance(record, McapChannel):
            channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
        elif isinstance(record, McapMessage):
            if scan.lost_at is not None and at > scan.lost_at:
                beyond += 1
                continue
            if record.channel_id not in channels:  # its channel was in a chunk that is lost
                continue
            topic, schema = channels[record.channel_id]
            messages.append(RecordedMessage(topic, schema, record.log_time, record.publish_time, record.data))
        elif isinstance(record, McapMetadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, McapAttachment):
            attachments[record.name] = record.data
    if not messages and not metadata and scan.damage:
        raise RecordingError(f"{path} holds no readable MCAP records")
    complete = scan.finished and not scan.damage
    recording = Recording(
        messages, metadata, attachments, complete=complete, schemas=documents, damage=scan.damage, beyond=beyond
    )
    recording.data_crc = scan.data_crc
    return _with_keys(recording)


def _with_keys(recording: Recording) -> Recording:
    """Give every message its key back, and remember each key's topic in the file."""
    prefix = run_prefix(recording.metadata.get("arcus", {}))
    keyed = []
    for m in recording.messages:
        key = key_of(m.topic, prefix)
        recording.file_topics.setdefault(key, m.topic)
        keyed.append(m if key == m.topic else RecordedMessage(key, m.schema, m.log_time_ns, m.publish_time_ns, m.data))
    recording.messages = keyed
    return recording
