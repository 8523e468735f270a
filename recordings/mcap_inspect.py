"""Reading a recording the way ``mcap info`` and ``mcap cat`` do: the summary section, and messages as a stream.

``arcus info`` answers from the file's summary (schemas, channels, statistics, chunk, attachment and metadata
indexes) and a walk over the chunks' records that reads each message's channel, log time and size but decodes no
payload, so it takes milliseconds where reading every message took a second. ``arcus cat`` streams messages in file
order and prints them as JSON lines. Neither imports anything of Arcus beyond the errors: a second module that
imports mcap beside ``mcap_recorder`` (which writes, and reads whole recordings for replay and regress), kept apart so
the inspecting commands start in a tenth of a second.

A file without a summary (cut short) or whose chunks do not read back (damaged) is not described here:
:func:`summarize` raises :class:`Unreadable`, and ``arcus info`` falls back to reading what is readable.
"""

from __future__ import annotations

import fnmatch
import json
import stat
import struct
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from arcus.runtime.errors import RecordingError

__all__ = ["CatLine", "ChannelInfo", "FileInfo", "Unreadable", "cat", "matching_topics", "summarize"]

_MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = 0x05
_CHUNK = 0x06
#: A message record's fields before its payload: channel id (2), sequence (4), log time (8), publish time (8).
_MESSAGE_HEAD = struct.Struct("<HIQQ")


class Unreadable(Exception):
    """The file has no summary, or a chunk that does not read back: describe it by reading what is readable."""


@dataclass
class ChannelInfo:
    """One channel as ``arcus info`` lists it."""

    topic: str
    schema: str
    count: int = 0
    payload_bytes: int = 0
    first_ns: int | None = None
    last_ns: int | None = None


@dataclass
class FileInfo:
    """What a complete recording's summary and chunk records say, without decoding a payload."""

    path: str
    size: int
    channels: list[ChannelInfo]
    start_ns: int
    end_ns: int
    message_count: int
    compression: dict[str, dict[str, int]]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, int] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Sim seconds from the first message to the last."""
        return (self.end_ns - self.start_ns) / 1e9

    def rate_hz(self, channel: ChannelInfo) -> float:
        """A channel's messages per sim second, over the recording's duration (0 for an instant)."""
        return channel.count / self.duration_s if self.duration_s > 0 else 0.0

    def to_json(self) -> dict[str, Any]:
        """The ``arcus info --json`` form: what it printed before (channels, counts, schemas, duration, metadata,
        attachment sizes) and, per channel, rate and bytes; the compression of the chunks."""
        return {
            "complete": True,
            "messages": self.message_count,
            "duration_s": self.duration_s,
            "start_s": self.start_ns / 1e9,
            "channels": {c.topic: c.count for c in self.channels},
            "schemas": {c.topic: c.schema for c in self.channels},
            "channel_details": {
                c.topic: {
                    "schema": c.schema,
                    "count": c.count,
                    "rate_hz": round(self.rate_hz(c), 3),
                    "payload_bytes": c.payload_bytes,
                }
                for c in self.channels
            },
            "compression": self.compression,
            "file_bytes": self.size,
            "metadata": self.metadata,
            "attachments": self.attachments,
        }


def summarize(path: str | Path) -> FileInfo:
    """Describe a finished MCAP file from its summary section and its chunks' record headers.

    Raises:
        RecordingError: the file is missing or not MCAP.
        Unreadable: it has no summary, or a chunk does not read back.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    stream = _open(path)
    with stream:
        stream.seek(-len(_MAGIC), 2)
        if stream.read(len(_MAGIC)) != _MAGIC:
            raise Unreadable(f"{path} has no footer")
        stream.seek(0)
        try:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise Unreadable(f"{path} has no summary")
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except (McapError, ValueError, EOFError, KeyError, struct.error) as exc:
            raise Unreadable(f"{path}: {exc}") from exc
        schemas = {sid: s.name for sid, s in summary.schemas.items()}
        channels = {
            cid: ChannelInfo(c.topic, schemas.get(c.schema_id, "")) for cid, c in sorted(summary.channels.items())
        }
        compression: dict[str, dict[str, int]] = {}
        for index in summary.chunk_indexes:
            kind = compression.setdefault(index.compression or "none", {"chunks": 0, "bytes": 0, "uncompressed": 0})
            kind["chunks"] += 1
            kind["bytes"] += index.compressed_size
            kind["uncompressed"] += index.uncompressed_size
            stream.seek(index.chunk_start_offset)
            _count_chunk(stream.read(index.chunk_length), channels, path)
        _check_data_crc(stream, path)
        stats = summary.statistics
        if sum(c.count for c in channels.values()) != stats.message_count:
            raise Unreadable(f"{path}: its chunks hold another number of messages than its summary says")
        return FileInfo(
            path=str(path),
            size=path.stat().st_size,
            channels=sorted(channels.values(), key=lambda c: c.topic),
            start_ns=stats.message_start_time,
            end_ns=stats.message_end_time,
            message_count=stats.message_count,
            compression=compression,
            metadata=metadata,
            attachments={a.name: a.data_size for a in summary.attachment_indexes},
        )


_DATA_END = 0x0F
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, summary CRC


def _check_data_crc(stream: BinaryIO, path: Path) -> None:
    """The data section's CRC, where the file carries one (recordings made before issue 22 do not): a flip in the
    metadata or an attachment, which no chunk CRC covers, then sends ``info`` to the slow reader."""
    stream.seek(-(len(_MAGIC) + _FOOTER.size), 2)
    _op, _length, summary_start, _offset, _crc = _FOOTER.unpack(stream.read(_FOOTER.size))
    if summary_start < 13:
        return
    stream.seek(summary_start - 13)
    record = stream.read(13)
    opcode, length, crc = struct.unpack("<BQI", record)
    if opcode != _DATA_END or length != 4:
        raise Unreadable(f"{path}: no data-end record before the summary")
    if crc:
        stream.seek(0)
        if zlib.crc32(stream.read(summary_start - 13)) != crc:
            raise Unreadable(f"{path}: the data section's CRC does not match")


def _open(path: Path) -> BinaryIO:
    try:
        kind = path.stat().st_mode
    except OSError as exc:
        raise RecordingError(f"cannot open {path}: {exc.strerror}") from exc
    if not stat.S_ISREG(kind):  # a FIFO would block for ever, a folder is no file (issue 22, finding 9)
        raise RecordingError(f"{path} is not a regular file (a FIFO, a device or a folder): give a recording")
    try:
        stream = path.open("rb")
    except OSError as exc:
        raise RecordingError(f"cannot open {path}: {exc.strerror}") from exc
    if stream.read(len(_MAGIC)) != _MAGIC:
        stream.close()
        raise RecordingError(f"{path} is not an MCAP file")
    return stream


def _count_chunk(record: bytes, channels: dict[int, ChannelInfo], path: Path) -> None:
    """Add one chunk's messages (channel, log time, payload size) to ``channels``; decode no payload."""
    try:
        opcode, _length = struct.unpack_from("<BQ", record)
        if opcode != _CHUNK:
            raise Unreadable(f"{path}: a chunk index points at a record that is not a chunk")
        offset = 9 + 8 + 8  # message start and end time
        uncompressed_size, crc, name_length = struct.unpack_from("<QII", record, offset)
        offset += 16
        kind = record[offset : offset + name_length].decode()
        offset += name_length
        (records_length,) = struct.unpack_from("<Q", record, offset)
        offset += 8
        records = _decompress(kind, record[offset : offset + records_length], uncompressed_size)
    except (struct.error, UnicodeDecodeError, ValueError) as exc:
        raise Unreadable(f"{path}: {exc}") from exc
    if crc and zlib.crc32(records) != crc:  # a damaged chunk: the slow reader says where (issue 22, finding 8)
        raise Unreadable(f"{path}: a chunk's CRC does not match")
    position, end = 0, len(records)
    while position < end:
        opcode, length = struct.unpack_from("<BQ", records, position)
        body = position + 9
        if body + length > end:
            raise Unreadable(f"{path}: a chunk's records run past its end")
        if opcode == _MESSAGE:
            channel_id, _seq, log_time, _publish = _MESSAGE_HEAD.unpack_from(records, body)
            channel = channels.get(channel_id)
            if channel is None:
                raise Unreadable(f"{path}: a message on channel {channel_id}, which the summary does not list")
            channel.count += 1
            channel.payload_bytes += length - _MESSAGE_HEAD.size
            channel.first_ns = log_time if channel.first_ns is None else min(channel.first_ns, log_time)
            channel.last_ns = log_time if channel.last_ns is None else max(channel.last_ns, log_time)
        position = body + length


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise Unreadable(f"a zstd chunk does not decompress: {exc}") from exc
    if kind == "lz4":
        import lz4.frame  # type: ignore[import-untyped,unused-ignore]  # lz4 is optional and untyped

        return bytes(lz4.frame.decompress(data))
    raise Unreadable(f"unknown chunk compression {kind!r}")


# --- cat ---------------------------------------------------------------------------------------------


def matching_topics(topics: Sequence[str], globs: Sequence[str]) -> list[str]:
    """The topics any of ``globs`` matches (``fnmatch``, case-sensitive), in the order given."""
    return [t for t in topics if any(fnmatch.fnmatchcase(t, g) for g in globs)]


@dataclass(frozen=True, slots=True)
class CatLine:
    """One message as ``arcus cat`` prints it."""

    topic: str
    schema: str
    sequence: int
    log_ns: int
    publish_ns: int
    data: bytes

    def render(self) -> str:
        """A JSON line: ``topic``, ``schema``, ``sequence``, ``log_time`` (sim s), ``publish_time`` (wall s since the
        epoch) and the message itself as ``data`` (``mcap cat --json``'s fields)."""
        payload = self.data.decode()
        if "\n" in payload:  # keep one message to a line whatever the writer did
            payload = json.dumps(json.loads(payload), separators=(",", ":"))
        head = json.dumps(
            {
                "topic": self.topic,
                "schema": self.schema,
                "sequence": self.sequence,
                "log_time": self.log_ns / 1e9,
                "publish_time": self.publish_ns / 1e9,
            },
            separators=(",", ":"),
        )
        return f'{head[:-1]},"data":{payload}}}'


def cat(
    path: str | Path,
    globs: Sequence[str] = ("*",),
    *,
    start_ns: int = 0,
    until_ns: int | None = None,
    cut: list[bool] | None = None,
) -> Iterator[CatLine]:
    """Yield the messages of ``path`` in file order, as they are read (a cut-short file as far as it reads; then
    ``cut`` gets True appended).

    Raises:
        RecordingError: the file is missing or not MCAP.
    """
    import zstandard
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    damaged = (McapError, ValueError, EOFError, KeyError, AssertionError, OSError, struct.error, zstandard.ZstdError)
    stream = _open(Path(path))
    with stream:
        stream.seek(0)
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str, bool]] = {}
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Message):
                    topic, schema, wanted = channels[record.channel_id]
                    if wanted and record.log_time >= start_ns and (until_ns is None or record.log_time <= until_ns):
                        yield CatLine(topic, schema, record.sequence, record.log_time, record.publish_time, record.data)
                elif isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    wanted = bool(matching_topics([record.topic], globs))
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ""), wanted)
        except damaged as exc:  # what a cut or damaged file raises (as arcus.recordings.mcap_recorder reads it)
            if cut is None:
                raise RecordingError(f"{path}: {exc}") from exc
            cut.append(True)
