"""Input that used to be taken: each is now refused with one line naming the file or argument and field, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from arcus.runtime.cli.main import main
from arcus.runtime.errors import InputError
from arcus.runtime.messages import Clock, Scan, decode


def _refused(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``arcus argv`` in this process; return its one stderr line, having checked exit 2."""
    assert main(list(argv)) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def _spec(tmp_path: Path, body: dict[str, object], perturbation: dict[str, object] | None = None) -> str:
    path = tmp_path / "spec.json"
    data: dict[str, object] = {"test_configuration": {"start-loc": "l1", "target-locs": ["l2"], **body}}
    if perturbation is not None:
        data["perturbation"] = perturbation
    path.write_text(json.dumps(data))
    return str(path)


class TestSpecs:
    @pytest.mark.parametrize(
        ("body", "expected"),
        [
            ({"level": "c", "discharge-budget": 0}, "test_configuration.discharge-budget: level c learns"),
            ({"level": "c", "discharge-budget": 1}, "test_configuration.discharge-budget: level c learns"),
            (
                {"discharge-budget": 10**12},
                "test_configuration.discharge-budget: expected an integer from 0 to 1,048,576",
            ),
            (
                {"target-locs": ["l2", "l3"] * 5000},
                "test_configuration.target-locs: 10000 targets; a mission has at most",
            ),
            ({"power-model": "x"}, "power-model: 'x'"),
        ],
    )
    def test_spec_field_refused(
        self, tmp_path: Path, capsys: pytest.CaptureFixture[str], body: dict[str, object], expected: str
    ) -> None:
        """Budgets a level cannot learn from or too large, too many targets and a missing model file name the field."""
        path = _spec(tmp_path, body)
        line = _refused(capsys, "run", path, "--out", str(tmp_path / "runs"))
        assert line.startswith(f"arcus: {path}: ")
        assert expected in line
        assert not (tmp_path / "runs").exists()

    def test_unknown_perturbation_type(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """A perturbation type that is not one of RoboTest's six (bp_nuclear) is refused, naming the entry."""
        seqs = {"perturbSeqs": {"Target1": [{"type": "bp_nuclear", "ratio": 0.5}]}}
        path = _spec(tmp_path, {"level": "b"}, seqs)
        line = _refused(capsys, "run", path)
        assert "perturbation.perturbSeqs.Target1[0].type: expected one of op_easy" in line
        assert "'bp_nuclear'" in line

    def test_level_given_on_the_command_line_is_checked_too(
        self, tmp_path: Path, capsys: pytest.CaptureFixture[str]
    ) -> None:
        """A level-a spec with budget 1 run with --level c is refused like a level-c spec."""
        path = _spec(tmp_path, {"discharge-budget": 1})
        assert "discharge-budget: level c learns" in _refused(capsys, "run", path, "--level", "c")


class TestPerturbArguments:
    @pytest.mark.parametrize(
        ("args", "expected"),
        [
            (["battery", "--charge", "nan"], "--charge: expected a finite number, got 'nan'"),
            (["battery", "--charge", "inf"], "--charge: expected a finite number, got 'inf'"),
            (["battery", "--charge", "-5"], "--charge: expected a number 0 or more"),
            (["battery", "--ratio", "1.5"], "--ratio: expected a number from 0 to 1"),
            (["obstacle", "--at", "nan,0"], "--at: expected a finite number, got 'nan'"),
            (["obstacle", "--at", "1"], "--at: expected X,Y in metres"),
            (["obstacle", "--on-path", "-0.1"], "--on-path: expected a number from 0 to 1"),
        ],
    )
    def test_bad_number_is_refused_before_connecting(
        self, capsys: pytest.CaptureFixture[str], args: list[str], expected: str
    ) -> None:
        """Non-finite or out-of-range numbers give one line naming the argument, without touching the bus."""
        assert f"arcus: arguments: {expected}" in _refused(capsys, "perturb", "--run", "r", *args)

    def test_negative_x_is_a_coordinate_not_a_flag(self) -> None:
        """``--at -21.081,11.081`` parses as the pair it is."""
        from arcus.runtime.cli.main import build_parser

        args = build_parser().parse_args(["perturb", "--run", "r", "obstacle", "--at", "-21.081,11.081"])
        assert args.at == "-21.081,11.081"


class TestMessages:
    @pytest.mark.parametrize(
        ("payload", "field"),
        [
            ('{"sim_time": Infinity, "running": true}', "sim_time"),
            ('{"sim_time": NaN, "running": true}', "sim_time"),
            ('{"sim_time": 1.0, "running": true, "schema_version": 99}', "schema_version"),
        ],
    )
    def test_refused_naming_the_key_and_field(self, payload: str, field: str) -> None:
        """A non-finite sim_time or another schema version is refused at decoding, naming key and field."""
        with pytest.raises(InputError, match=f"arcus/r/bot/sim/clock: {field}"):
            decode(Clock, payload.encode(), "arcus/r/bot/sim/clock")

    def test_scan_with_arrays_of_different_lengths(self) -> None:
        """The scan that crashed the scan probe (2 ranges, 1 intensity) is refused at decoding, naming intensities."""
        scan = {
            "sim_time": 1.0,
            "timestamp": {"sec": 1, "nsec": 0},
            "pose": {"position": {"x": 0, "y": 0}, "orientation": {}},
            "start_angle": 0.0,
            "end_angle": 1.0,
            "ranges": [1.0, 2.0],
            "intensities": [1.0],
        }
        with pytest.raises(InputError, match=r"sim/scan: intensities: .*2 ranges but 1 intensities"):
            decode(Scan, json.dumps(scan).encode(), "arcus/r/bot/sim/scan")


class TestRecorder:
    @pytest.mark.parametrize("sim_time", ["1e300", "Infinity", "-1", "NaN", '"soon"'])
    def test_a_sample_with_an_absurd_sim_time_is_recorded_at_the_last_time(self, tmp_path: Path, sim_time: str) -> None:
        """A sample whose sim_time no log time can hold (it overflowed the recorder before) is kept at the last
        log time; the recording goes on."""
        from arcus.recordings.mcap_recorder import McapRecorder, read_recording
        from arcus.runtime.ports import Sample

        path = tmp_path / "r.mcap"
        with McapRecorder(path, metadata={"run_id": "r"}) as recorder:
            recorder.write(Sample("k", b'{"sim_time": 2.0}', "", 0))
            recorder.write(Sample("k", f'{{"sim_time": {sim_time}}}'.encode(), "", 0))
            recorder.write(Sample("k", b'{"sim_time": 3.0}', "", 0))
        times = [m.log_time_ns for m in read_recording(path).messages]
        assert times == [2_000_000_000, 2_000_000_000, 3_000_000_000]


class TestFiniteEverywhere:
    @pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity", "1e400"])
    def test_a_number_that_is_not_finite_is_refused_in_any_field(self, number: str) -> None:
        """Not only sim_time: a pose at x NaN (or an overflowing 1e400) is refused, naming the field."""
        from arcus.runtime.messages import IgEvent

        fields = '"sim_time": 1, "graph_id": "g", "index": 0, "status": "started", "y": 0, "charge_mwh": 1'
        payload = "{" + fields + f', "x": {number}' + "}"
        with pytest.raises(InputError, match=f"x: {number} is not a finite number"):
            decode(IgEvent, payload.encode(), "arcus/r/bot/sim/ig")

    def test_a_sim_time_beyond_a_billion_seconds_is_refused(self) -> None:
        """A finite but absurd sim time (1e300) is refused at the edge: timestamps derived from it overflowed the
        recorder's view of the robot's track (one forged pose ended the recording)."""
        from arcus.runtime.messages import MAX_SIM_TIME_S

        with pytest.raises(InputError, match="sim_time"):
            decode(Clock, b'{"sim_time": 1e300, "running": true}', "arcus/r/bot/sim/clock")
        assert decode(Clock, f'{{"sim_time": {MAX_SIM_TIME_S}, "running": true}}'.encode()).sim_time == MAX_SIM_TIME_S
