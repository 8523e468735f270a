"""Bad input to `arcus run` and friends: one line naming the file and field, exit 2, nothing started."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def _arcus(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "arcus", *args], capture_output=True, text=True, cwd=cwd, timeout=60, check=False
    )


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ({"start-loc": "l1", "target-locs": ["l77"]}, "target-locs[0]: unknown waypoint 'l77'"),
        ({"start-loc": "l1", "target-locs": []}, "target-locs: the target list is empty"),
        ({"start-loc": "l1", "target-locs": ["l1"]}, "target-locs[0]: equals the start 'l1'"),
        ({"start-loc": "l1", "target-locs": ["l2", "l2"]}, "target-locs[1]: repeats the previous target 'l2'"),
        ({"start-loc": "l1", "target-locs": ["l2"], "power-model": 100}, "power-model: CP1 has models 0-99"),
    ],
)
def test_bad_spec_exits_2_with_one_line(tmp_path: Path, spec: dict[str, object], expected: str) -> None:
    """A spec CP1 would refuse gives exit 2, one stderr line naming file and field, and no recording."""
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    result = _arcus("run", str(path), "--out", str(tmp_path / "runs"), cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert expected in lines[0]
    assert not (tmp_path / "runs").exists()


def test_map_that_does_not_parse(tmp_path: Path) -> None:
    """A map file that is not JSON gives exit 2 naming the file and the line."""
    bad = tmp_path / "map.json"
    bad.write_text("{ not json")
    result = _arcus("run", "--map", str(bad), cwd=tmp_path)
    assert result.returncode == 2
    assert f"{bad}: line 1" in result.stderr


def test_model_that_does_not_parse(tmp_path: Path) -> None:
    """A power-model file that does not parse gives exit 2 naming the file and the column."""
    model = tmp_path / "model.txt"
    model.write_text("1.0 * o1 + banana")
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"start-loc": "l1", "target-locs": ["l2"], "power-model": str(model)}))
    result = _arcus("run", str(spec), cwd=tmp_path)
    assert result.returncode == 2
    assert f"{model}: column 12" in result.stderr


def test_settings_with_unknown_field(tmp_path: Path) -> None:
    """A settings file with an unknown field gives exit 2 naming it."""
    config = tmp_path / "arcus.toml"
    config.write_text("[sim]\nwarp = 9\n")
    result = _arcus("run", "--config", str(config), cwd=tmp_path)
    assert result.returncode == 2
    assert "sim.warp" in result.stderr


def test_info_on_a_file_that_is_not_mcap(tmp_path: Path) -> None:
    """`arcus info` on a non-MCAP file gives exit 2 and says so."""
    junk = tmp_path / "x.mcap"
    junk.write_bytes(b"hello")
    result = _arcus("info", str(junk), cwd=tmp_path)
    assert result.returncode == 2
    assert "not an MCAP file" in result.stderr
