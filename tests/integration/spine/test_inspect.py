"""Inspection like ``mcap``: ``arcus info`` from the summary section, ``arcus cat`` as JSON lines, ``arcus layout``."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from arcus.recordings.mcap_inspect import cat, summarize
from arcus.recordings.mcap_recorder import read_recording

pytestmark = pytest.mark.integration

GOLDEN = sorted((Path(__file__).parents[2] / "golden").glob("*.mcap"))
ARCUS = [sys.executable, "-m", "arcus"]


def _arcus(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*ARCUS, *args], capture_output=True, text=True, timeout=120, check=False, cwd=cwd)


class TestInfo:
    @pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
    def test_the_summary_says_what_reading_every_message_says(self, path: Path) -> None:
        """Per channel, the summary's walk gives the count, schema and payload bytes that decoding every message
        gives; duration and metadata agree too."""
        info = summarize(path)
        recording = read_recording(path)
        counts: Counter[str] = Counter()
        sizes: Counter[str] = Counter()
        schemas: dict[str, str] = {}
        for m in recording.messages:
            topic = recording.file_topics.get(m.topic, m.topic)
            counts[topic] += 1
            sizes[topic] += len(m.data)
            schemas[topic] = m.schema
        assert {c.topic: c.count for c in info.channels} == dict(counts)
        assert {c.topic: c.payload_bytes for c in info.channels} == dict(sizes)
        assert {c.topic: c.schema for c in info.channels} == schemas
        times = [m.log_time_ns for m in recording.messages]
        assert (info.start_ns, info.end_ns) == (min(times), max(times))
        assert info.metadata == recording.metadata
        assert info.attachments == {name: len(data) for name, data in recording.attachments.items()}
        assert set(info.compression) == {"zstd"}

    def test_info_prints_rates_sizes_and_compression(self) -> None:
        """The text form lists each channel with its schema, count, sim rate and bytes, and the chunks' compression."""
        path = next(p for p in GOLDEN if p.stem == "c_obstacle_reroute")
        result = _arcus("info", str(path))
        assert result.returncode == 0, result.stderr
        pose = next(line for line in result.stdout.splitlines() if line.strip().startswith("/sim/pose"))
        assert pose.split()[1:3] == ["1406", "5.01"]
        assert pose.endswith("foxglove.PoseInFrame")
        assert "compression zstd: 20 chunks" in result.stdout
        data = json.loads(_arcus("info", "--json", str(path)).stdout)
        assert data["channel_details"]["/sim/pose"]["rate_hz"] == pytest.approx(1406 / 280.82, abs=1e-3)
        assert data["channels"]["/sim/pose"] == 1406  # the fields it had before stay

    def test_info_decodes_no_message(self) -> None:
        """arcus info on a complete file loads neither the recorder's module nor pydantic nor structlog: it reads the
        summary and the chunks' record headers (why it answers in a tenth of a second)."""
        code = (
            "import sys, arcus.runtime.cli.main\n"
            f"arcus.runtime.cli.main.main(['info', {str(GOLDEN[0])!r}])\n"
            "print(sorted(m for m in ('arcus.recordings.mcap_recorder', 'pydantic', 'structlog') if m in sys.modules))"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        assert out.stdout.strip().splitlines()[-1] == "[]"


class TestCat:
    def test_cat_prints_every_message_as_a_json_line(self) -> None:
        """Each line is one message, as mcap cat --json gives it: topic, sequence, log time (sim s), data."""
        path = next(p for p in GOLDEN if p.stem == "b_obstacle_fails")
        result = _arcus("cat", str(path))
        assert result.returncode == 0, result.stderr
        lines = [json.loads(line) for line in result.stdout.splitlines()]
        recording = read_recording(path)
        assert len(lines) == len(recording.messages)
        first = recording.messages[0]
        assert lines[0]["data"] == json.loads(first.data)
        assert lines[0]["log_time"] == first.log_time_ns / 1e9

    def test_several_topics_and_a_time_window(self) -> None:
        """--topics given twice takes both; --start and --until keep the sim seconds between them."""
        path = next(p for p in GOLDEN if p.stem == "c_obstacle_reroute")
        result = _arcus("cat", str(path), "--topics", "/plan/*", "--topics", "/mission/done", "--start", "1")
        lines = [json.loads(line) for line in result.stdout.splitlines()]
        assert Counter(line["topic"] for line in lines) == {"/plan/plans": 1, "/mission/done": 1}
        window = list(cat(path, ["/sim/pose"], start_ns=10_000_000_000, until_ns=11_000_000_000))
        assert [round(line.log_ns / 1e9, 2) for line in window] == [round(10 + k * 0.2, 2) for k in range(6)]

    def test_a_topic_glob_that_matches_no_channel_is_bad_input(self) -> None:
        """As for arcus replay: one line naming the glob and some channels the file has, exit 2, nothing printed."""
        path = next(p for p in GOLDEN if p.stem == "a_default")
        result = _arcus("cat", str(path), "--topics", "/mission/*", "--topics", "/nope")
        assert result.returncode == 2, result.stderr
        assert "--topics: '/nope' matches no channel" in result.stderr
        assert result.stdout == ""

    def test_cat_streams_a_cut_file_as_far_as_it_reads(self, tmp_path: Path) -> None:
        """A file cut short: the messages before the cut are printed, then one line says so, and exit 4."""
        data = next(p for p in GOLDEN if p.stem == "c_obstacle_reroute").read_bytes()
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[: len(data) // 2])
        result = _arcus("cat", str(cut))
        assert result.returncode == 4
        assert len(result.stdout.splitlines()) > 1000
        assert result.stderr.strip().endswith("messages read")

    def test_bad_input_is_one_line_and_exit_2(self, tmp_path: Path) -> None:
        """Not an MCAP file, or --until before --start: one line, exit 2."""
        junk = tmp_path / "x.mcap"
        junk.write_text("hello")
        for args in (["cat", str(junk)], ["cat", str(GOLDEN[0]), "--start", "5", "--until", "1"]):
            result = _arcus(*args)
            assert result.returncode == 2, args
            assert len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_layout_is_shipped_and_written(tmp_path: Path) -> None:
    """arcus layout -o FILE writes the package's layout (a Foxglove layout naming /sim/scene); it is package data."""
    from importlib import resources

    result = _arcus("layout", "-o", str(tmp_path / "arcus.json"))
    assert result.returncode == 0, result.stderr
    written = json.loads((tmp_path / "arcus.json").read_text())
    assert written == json.loads(resources.files("arcus.runtime").joinpath("data", "foxglove-layout.json").read_text())
    assert "configById" in written
    assert "/sim/scene" in json.dumps(written)
