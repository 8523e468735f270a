"""Recordings that know they are damaged (issue 22, findings 8 and 9): CRCs written and checked; a flipped bit is
reported with where it is, exit 4, never a traceback and never a decision difference; FIFOs refused with exit 2."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from arcus.recordings.mcap_recorder import McapRecorder, read_recording
from arcus.runtime.ports import Sample

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]
GOLDEN = Path(__file__).resolve().parents[2] / "golden"


def _arcus(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*ARCUS, *argv], capture_output=True, text=True, timeout=timeout, check=False)


def _chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(offset, length) of every chunk record of a file, from its summary (read with mcap, as a viewer would)."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


def _without_data_crc(source: Path, into: Path) -> Path:
    """A copy of ``source`` as the recorder wrote it before issue 22: its data end record's CRC 0 (not computed)."""
    data = bytearray(source.read_bytes())
    footer = len(data) - 8 - (1 + 8 + 8 + 8 + 4)  # the footer record, before the closing magic
    assert data[footer] == 0x02
    summary_start = int.from_bytes(data[footer + 9 : footer + 17], "little")
    data_end = (summary_start or footer) - (1 + 8 + 4)  # the data end record ends where the summary (or footer) starts
    assert data[data_end] == 0x0F
    assert int.from_bytes(data[data_end + 1 : data_end + 9], "little") == 4
    data[data_end + 9 : data_end + 13] = bytes(4)
    into.write_bytes(bytes(data))
    return into


def _flipped(source: Path, at: int, into: Path) -> Path:
    data = bytearray(source.read_bytes())
    data[at] ^= 0x10
    into.write_bytes(bytes(data))
    return into


class TestOneBitFlippedInAChunk:
    """One bit inside the middle chunk's compressed bytes of a golden recording (whose chunks carry CRCs)."""

    def test_info_regress_and_replay_say_where_and_exit_4(self, tmp_path: Path) -> None:
        """Each names the damaged chunk by byte offset and sim span and exits 4; regress compares what comes
        before it and reports no decision difference; no traceback (info exited 0 listing fewer messages, regress
        crashed with a validation traceback, replay exited 0)."""
        golden = GOLDEN / "c_obstacle_reroute.mcap"
        offset, length = _chunk_offsets(golden)[len(_chunk_offsets(golden)) // 2]
        damaged = _flipped(golden, offset + length // 2, tmp_path / "flipped.mcap")
        for argv in (["info"], ["regress"], ["replay", "--rate", "0", "--until", "1"]):
            done = _arcus(argv[0], str(damaged), *argv[1:])
            said = done.stdout + done.stderr
            assert done.returncode == 4, (argv, said)
            assert "Traceback" not in said
            assert f"is damaged: chunk at byte {offset} ({length} bytes, sim " in said, argv
            assert "CRC mismatch" in said
            assert "differs" not in said
        info = _arcus("info", str(damaged)).stdout
        assert f"damage     chunk at byte {offset}" in info
        assert "more messages readable after the first damage, not used" in info

    def test_rerun_runs_and_compares_up_to_the_damage(self, tmp_path: Path) -> None:
        """rerun re-executes the run (its spec and settings are intact) and compares up to the damaged chunk: exit
        4, the note, no traceback, no decision difference."""
        golden = GOLDEN / "b_obstacle_fails.mcap"
        offset, length = _chunk_offsets(golden)[-1]
        damaged = _flipped(golden, offset + length // 2, tmp_path / "flipped.mcap")
        done = _arcus("rerun", str(damaged), "--out", str(tmp_path / "runs"))
        said = done.stdout + done.stderr
        assert done.returncode == 4, said
        assert "Traceback" not in said
        assert "is damaged: chunk at byte" in said
        assert "the rerun made every recorded decision" in done.stdout


class TestCrcsAreWritten:
    def test_a_new_recording_carries_a_data_section_crc_that_catches_a_metadata_flip(self, tmp_path: Path) -> None:
        """The recorder writes the data-section CRC (beside the chunk CRCs): a bit flipped in the metadata, which
        no chunk CRC covers, is reported as damage of the data section."""
        path = tmp_path / "fresh.mcap"
        with McapRecorder(path, metadata={"run_id": "fresh", "robot": "bot", "settings": '{"x": 0.2}'}) as recorder:
            for i in range(5):
                payload = b'{"sim_time": %d.0}' % i
                recorder.write(Sample("arcus/fresh/bot/sim/clock", payload, "arcus.Clock", time.time_ns()))
        clean = read_recording(path)
        assert clean.complete
        assert clean.data_crc
        assert clean.damage == []
        data = bytearray(path.read_bytes())
        at = data.index(b'{"x": 0.2}') + 7  # the 2 of 0.2: one bit makes it 0.3, still valid settings
        data[at] ^= 0x01
        damaged = tmp_path / "damaged.mcap"
        damaged.write_bytes(bytes(data))
        back = read_recording(damaged)
        assert not back.complete
        assert [(d.what, d.why) for d in back.damage] == [
            ("data section", "CRC mismatch outside every chunk (header, metadata or indexes)")
        ]

    def test_the_golden_recordings_read_as_before(self, tmp_path: Path) -> None:
        """Every golden reads whole and undamaged, and so does each as recorded before this change (chunk CRCs, no
        data-section CRC): a golden re-recorded since carries the CRC, so the old form is made from it."""
        for golden in sorted(GOLDEN.glob("*.mcap")):
            for path in (golden, _without_data_crc(golden, tmp_path / golden.name)):
                recording = read_recording(path)
                assert recording.complete, path
                assert recording.damage == [], path
            assert recording.data_crc is False, path


class TestOddPaths:
    @pytest.mark.parametrize("command", ["info", "regress", "replay", "rerun"])
    def test_a_fifo_is_refused_not_waited_on(self, tmp_path: Path, command: str) -> None:
        """A FIFO with no writer (it hung) and one with a writer (it was an io.UnsupportedOperation traceback): one
        line, exit 2, at once."""
        fifo = tmp_path / "run.mcap"
        os.mkfifo(fifo)
        done = _arcus(command, str(fifo), timeout=60)
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines() == [
            f"arcus: {fifo}: {fifo} is not a regular file (a FIFO, a device or a folder): give a recording"
        ]

        def write() -> None:
            with open(fifo, "wb") as f:  # blocks until a reader opens it; the test opens it below if nobody did
                f.write(GOLDEN.joinpath("b_obstacle_fails.mcap").read_bytes()[:1000])

        writer = threading.Thread(target=write, daemon=True)
        writer.start()
        done = _arcus(command, str(fifo), timeout=60)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr
        with open(fifo, "rb") as f:  # let the writer finish
            f.read()
        writer.join(5)

    def test_a_folder_is_refused(self, tmp_path: Path) -> None:
        """A folder given as the recording: one line, exit 2."""
        done = _arcus("info", str(tmp_path))
        assert done.returncode == 2
        assert "is not a regular file" in done.stderr


class TestTheWalkPastDamage:
    def test_a_broken_record_frame_is_skipped_to_the_next_chunk(self, tmp_path: Path) -> None:
        """An opcode flipped between two chunks (no record starts there any more): the reader says where, skips to
        the next chunk whose header adds up, uses the messages before the damage and counts the ones after."""
        from mcap.reader import make_reader

        path = tmp_path / "chunks.mcap"
        with McapRecorder(path, metadata={"run_id": "walk", "robot": "bot"}, chunk_size=512, views=False) as recorder:
            for i in range(200):
                payload = b'{"sim_time": %d.0}' % i
                recorder.write(Sample("arcus/walk/bot/sim/clock", payload, "arcus.Clock", time.time_ns()))
                recorder.flush()  # a chunk per message
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        chunk = summary.chunk_indexes[100]
        after = chunk.chunk_start_offset + chunk.chunk_length  # the first message index record after that chunk
        data = bytearray(path.read_bytes())
        data[after] = 0xEE  # no MCAP opcode
        damaged = tmp_path / "damaged.mcap"
        damaged.write_bytes(bytes(data))
        back = read_recording(damaged)
        assert [(d.what, d.why, d.offset, d.lost) for d in back.damage] == [("bytes", "no record there", after, True)]
        assert [int(m.log_time_ns / 1e9) for m in back.messages] == list(range(101))
        assert back.beyond == 99
