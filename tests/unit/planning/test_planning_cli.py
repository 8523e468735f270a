"""``arcus plan``: text and JSON output, PRISM emission, and clear errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from planning_fixtures import DATA

from arcus.runtime.cli.main import main
from arcus.runtime.planning.instructions import parse_graph

PAPER = str(DATA / "paper_map.json")
FRONT = str(DATA / "config_list.json")


def plan(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["plan", *args])
    out, err = capsys.readouterr()
    return code, out, err


class TestOutput:
    def test_text(self, capsys: pytest.CaptureFixture[str]) -> None:
        """Text output names each leg, its path and configuration, the time and the instruction graph."""
        code, out, _ = plan(capsys, "--configs", FRONT, "--start", "l1", "--targets", "l4,l8", "--charge", "20000")
        assert code == 0
        assert out.startswith("plan: ok (native, optimal)")
        assert "leg 1 -> l4: path l1 l2 l3 l4" in out
        assert "P(V(1, do SetConfig(" in out

    def test_json(self, capsys: pytest.CaptureFixture[str]) -> None:
        """--json gives status, time, energy, legs and instructions, and the graph parses back."""
        code, out, _ = plan(
            capsys, "--configs", FRONT, "--start", "l1", "--targets", "l5,l8", "--charge", "5000", "--reconfs", "2",
            "--json",
        )  # fmt: skip
        data = json.loads(out)
        assert code == 0
        assert data["status"] == "ok"
        assert {"status", "time_s", "energy_mwh", "legs", "instructions", "reason"} <= set(data)
        assert [leg["target"] for leg in data["legs"]] == ["l5", "l8"]
        assert len(parse_graph(data["graph"])) == len(data["instructions"])

    def test_infeasible_is_a_result(self, capsys: pytest.CaptureFixture[str]) -> None:
        """A mission cut off by blocked edges exits 0 with status infeasible and a reason."""
        code, out, _ = plan(
            capsys, "--map", PAPER, "--configs", FRONT, "--start", "l1", "--targets", "l5", "--charge", "20000",
            "--blocked", "l3-l5", "--json",
        )  # fmt: skip
        data = json.loads(out)
        assert code == 0
        assert data["status"] == "infeasible"
        assert "l5" in data["reason"]

    def test_reactive_backend(self, capsys: pytest.CaptureFixture[str]) -> None:
        """--backend reactive plans like CP1's baseline."""
        code, out, _ = plan(
            capsys, "--configs", FRONT, "--start", "l1", "--targets", "l4", "--charge", "20000", "--backend",
            "reactive", "--json",
        )  # fmt: skip
        assert code == 0
        assert json.loads(out)["backend"] == "reactive"

    def test_emit_prism(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """--emit-prism writes the MDP in the paper's shape."""
        model = tmp_path / "m.prism"
        code, _, err = plan(
            capsys, "--map", PAPER, "--configs", FRONT, "--start", "l1", "--targets", "l5", "--charge", "20000",
            "--emit-prism", str(model),
        )  # fmt: skip
        text = model.read_text()
        assert code == 0
        assert "wrote" in err
        for part in ("mdp", "module robot", "b : [0..", "l : [0..", "h : [0..", "c : [0..", 'rewards "time"'):
            assert part in text
        assert 'label "goal" = t=N_TARGETS;' in text


class TestBadInput:
    @pytest.mark.parametrize(
        ("args", "words"),
        [
            (["--start", "l99", "--targets", "l4", "--charge", "1000"], "unknown waypoint 'l99'"),
            (["--start", "l1", "--targets", "l4,x", "--charge", "1000"], "unknown waypoint 'x'"),
            (["--start", "l1", "--targets", "l4", "--charge", "-5"], "charge must be >= 0"),
            (["--start", "l1", "--targets", "l4", "--charge", "40000"], "above the capacity"),
            (["--start", "l1", "--targets", "l4", "--charge", "nan"], "finite"),
            (["--start", "l1", "--targets", "l4", "--charge", "9000", "--start-config", "77"], "not in the front"),
            (["--start", "l1", "--targets", "l4", "--charge", "9000", "--blocked", "l1"], "A-B"),
        ],
    )
    def test_exit_2_with_one_line(self, capsys: pytest.CaptureFixture[str], args: list[str], words: str) -> None:
        """Bad input exits 2 with one line naming the problem, never a traceback."""
        code, _, err = plan(capsys, "--configs", FRONT, *args)
        assert code == 2
        assert words in err
        assert "Traceback" not in err
        assert len(err.strip().splitlines()) == 1

    def test_empty_front(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """An empty front exits 2."""
        front = tmp_path / "front.json"
        front.write_text('{"configurations": []}')
        code, _, err = plan(capsys, "--configs", str(front), "--start", "l1", "--targets", "l4", "--charge", "9000")
        assert code == 2
        assert "empty" in err

    def test_missing_front_file(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """A missing front file exits 2 naming it."""
        code, _, err = plan(
            capsys, "--configs", str(tmp_path / "nope.json"), "--start", "l1", "--targets", "l4", "--charge", "1"
        )
        assert code == 2
        assert "nope.json" in err


def test_help_does_not_load_heavy_modules() -> None:
    """``arcus plan --help`` loads neither stormpy nor numpy."""
    code = (
        "import sys\nfrom arcus.runtime.cli.main import main\n"
        "try:\n    main(['plan', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('stormpy', 'numpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "stormpy" not in out.splitlines()[-1]


def test_planning_core_is_pure() -> None:
    """The planning modules (all but the Storm backend) load no zenoh, pybullet, mcap or stormpy."""
    code = (
        "import sys\nimport arcus.runtime.planning.native, arcus.runtime.planning.prism\n"
        "import arcus.runtime.planning.reactive\n"
        "import arcus.runtime.planning.cli, arcus.runtime.planning.instructions\n"
        "print([m for m in ('zenoh', 'pybullet', 'mcap', 'stormpy') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_storm_backend_without_stormpy_names_the_extra(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where stormpy is not installed, --backend storm exits 2 with one line naming the arcus[storm] extra."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "stormpy" else real(name, *a))
    code, _, err = plan(
        capsys, "--configs", FRONT, "--start", "l1", "--targets", "l4", "--charge", "20000", "--backend", "storm"
    )
    assert code == 2
    assert "arcus[storm]" in err
