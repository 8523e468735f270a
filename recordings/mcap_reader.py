"""Reading a recording back: its messages, metadata and attachments, and where a damaged or cut-short file is hurt.

:func:`read_recording` walks every record of the data section, checks each CRC the file carries, resynchronises
past damage and returns a :class:`Recording` whose messages carry their keys again (``recordings/topics.py``). With
``mcap_recorder.py`` (which writes the files and re-exports these names) the only modules of the run that import
mcap; ``mcap_inspect.py`` reads files the way the ``mcap`` tool does, for ``arcus info`` and ``arcus cat``.
"""

from __future__ import annotations

import io
import stat
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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

from arcus.recordings.topics import key_of, run_prefix
from arcus.runtime.errors import RecordingError

__all__ = ["Damage", "RecordedMessage", "Recording", "read_recording"]

_MAGIC = b"\x89MCAP0\r\n"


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
