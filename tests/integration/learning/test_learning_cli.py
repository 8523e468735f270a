"""``arcus learn / pareto / predict / models generate`` end to end, and bad input as exit 2 with one clear line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arcus.runtime.cli.main import EXIT_INPUT, main
from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.domain.power import PolynomialModel, load_model
from arcus.runtime.learning.bundle import load_bundle
from arcus.runtime.learning.generate import shipped_speed_model

PERF = Path(__file__).resolve().parents[3] / ".." / "shared" / "reference" / "perf_datasets"


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bundle learned from CP1 model 17 at budget 100, seed 3 (the issue's first example)."""
    path = tmp_path_factory.mktemp("learn") / "learned.json"
    assert main(["learn", "--power-model", "17", "--budget", "100", "--seed", "3", "-o", str(path)]) == 0
    return path


class TestLearn:
    """``arcus learn``."""

    def test_round_trips_through_the_reader(self, learned: Path) -> None:
        """The learned power model reads back with the same reader as CP1's truth and predicts it."""
        raw = json.loads(learned.read_text())
        assert raw["models"]["power"]["options"][0] == "localization"
        power = PolynomialModel.from_json(raw["models"]["power"])
        models = load_bundle(learned)
        assert models["power"] == power
        ids = np.arange(0, 2**20, 331)
        assert power.predict(ids) == pytest.approx(power_model(17).predict(ids), abs=1e-6)
        assert models["speed"].predict(ids) == pytest.approx(shipped_speed_model(17).predict(ids), abs=1e-6)
        assert raw["learner"] == "shrunk"
        assert raw["queries"] == 100

    def test_prints_terms_and_accuracy(self, capsys: pytest.CaptureFixture[str]) -> None:
        """The output names the learned terms by option and ends with Spearman, MAPE and front recall."""
        code, out, _ = _run(capsys, "learn", "--power-model", "0", "--budget", "60", "--learner", "stepwise")
        assert code == 0
        assert "localization" in out
        last = out.strip().splitlines()[-1]
        assert "spearman" in last
        assert "MAPE" in last
        assert "front recall" in last

    def test_cart_bundle(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """CART writes its own JSON form inside the bundle."""
        out_path = tmp_path / "cart.json"
        code, out, _ = _run(
            capsys, "learn", "--power-model", "5", "--budget", "50", "--learner", "cart", "-o", str(out_path)
        )
        assert code == 0
        assert "regression tree" in out
        assert json.loads(out_path.read_text())["models"]["power"]["kind"] == "cart"

    def test_json_truths(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """A power model file needs a speed model file beside it."""
        p = tmp_path / "p.json"
        p.write_text(json.dumps(power_model(3).to_json()))
        v = tmp_path / "v.json"
        v.write_text(json.dumps(shipped_speed_model(3).to_json()))
        code, _, _ = _run(capsys, "learn", "--power-model", str(p), "--speed-model", str(v), "--budget", "30")
        assert code == 0
        code, _, err = _run(capsys, "learn", "--power-model", str(p), "--budget", "30")
        assert code == EXIT_INPUT
        assert "--speed-model" in err

    def test_table(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """``--data`` learns with the ensemble, reports MRE on the unmeasured rows, and ``predict`` reads it back."""
        if not (PERF / "x264.csv").is_file():
            pytest.skip("shared/reference/perf_datasets is not beside this checkout")
        bundle = tmp_path / "x264.json"
        code, out, _ = _run(
            capsys, "learn", "--data", str(PERF / "x264.csv"), "--budget", "64", "--seed", "1", "-o", str(bundle)
        )
        assert code == 0
        assert "with ensemble from 64 measurements" in out
        assert "perf: blend of 7" in out
        line = next(x for x in out.splitlines() if "1088 unmeasured rows" in x)
        assert float(line.split("MRE ")[1].split(" %")[0]) < 3.0
        assert json.loads(bundle.read_text())["learner"] == "ensemble"
        code, out, _ = _run(capsys, "predict", str(bundle), str(PERF / "x264.csv"))
        assert code == 0
        predicted = np.asarray([float(v) for v in out.split()])
        measured = np.loadtxt(PERF / "x264.csv", delimiter=",", skiprows=1)[:, -1]
        assert predicted.shape == measured.shape
        assert np.mean(np.abs(predicted - measured) / measured) < 0.03


class TestParetoAndPredict:
    """``arcus pareto`` and ``arcus predict`` on a learned bundle."""

    def test_front_file(self, learned: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """The front is CP1's config_list form, equal to the true front when the models are exact."""
        out_path = tmp_path / "front.json"
        code, _, _ = _run(capsys, "pareto", str(learned), "-o", str(out_path))
        assert code == 0
        front = json.loads(out_path.read_text())["configurations"]
        assert [c["config_id"] for c in front] == list(range(len(front)))
        true_path = tmp_path / "true.json"
        assert _run(capsys, "pareto", "--power-model", "17", "-o", str(true_path))[0] == 0
        truth = json.loads(true_path.read_text())["configurations"]
        assert [c["config"] for c in front] == [c["config"] for c in truth]

    def test_predict_rows(self, learned: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """One prediction per row, from config ids or from option columns."""
        ids = tmp_path / "ids.csv"
        ids.write_text("config\n0\n1048575\n")
        code, out, _ = _run(capsys, "predict", str(learned), str(ids), "--target", "power")
        assert code == 0
        values = [float(v) for v in out.split()]
        assert values == pytest.approx([0.0, power_model(17).value(2**20 - 1)], abs=1e-6)
        code, out, _ = _run(capsys, "predict", str(learned), str(ids))
        assert out.splitlines()[0] == "power,speed"
        assert len(out.splitlines()) == 3

    def test_predict_cp1_text(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """Any model file works, here CP1's text form, with option columns."""
        model = tmp_path / "m.txt"
        model.write_text("2.0 * o0 + 1.0 * o1 * o2")
        rows = tmp_path / "rows.csv"
        names = ",".join(load_model(model).options)
        rows.write_text(names + "\n" + ",".join(["1", "1", "1"] + ["0"] * 17) + "\n")
        code, out, _ = _run(capsys, "predict", str(model), str(rows))
        assert code == 0
        assert float(out) == 3.0

    def test_reader_closing_the_pipe_is_quiet(self, learned: Path, tmp_path: Path) -> None:
        """``arcus predict ... | head -1``: the first line arrives and no traceback follows."""
        ids = tmp_path / "ids.csv"
        ids.write_text("config\n" + "\n".join(str(i) for i in range(0, 2**20, 7)) + "\n")
        arcus = subprocess.Popen(
            [sys.executable, "-m", "arcus", "predict", str(learned), str(ids), "--target", "power"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        assert arcus.stdout is not None
        assert arcus.stderr is not None
        assert float(arcus.stdout.readline()) == pytest.approx(0.0, abs=1e-6)
        arcus.stdout.close()
        with arcus.stderr:
            assert arcus.wait(timeout=60) == 0
            assert "Traceback" not in arcus.stderr.read().decode()


def test_models_generate(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """``models generate`` writes power and speed models that the reader loads, and an index by class."""
    code, out, _ = _run(capsys, "models", "generate", "--count", "3", "--seed", "1", "-o", str(tmp_path))
    assert code == 0
    assert "1 easy" in out
    assert json.loads((tmp_path / "index.json").read_text())["hard"] == [2]
    assert load_model(tmp_path / "power_model2.json").terms
    assert load_model(tmp_path / "speed_model0.json").terms


class TestBadInput:
    """Every bad input is one line on stderr and exit 2."""

    @pytest.mark.parametrize(
        ("budget", "message"),
        [("1", "from 2 to 1,048,576"), ("1048577", "from 2 to 1,048,576")],
    )
    def test_budget_out_of_range(self, capsys: pytest.CaptureFixture[str], budget: str, message: str) -> None:
        """A budget below 2 or above the space."""
        code, _, err = _run(capsys, "learn", "--power-model", "1", "--budget", budget)
        assert code == EXIT_INPUT
        assert message in err
        assert len(err.strip().splitlines()) == 1

    @pytest.mark.parametrize(
        ("name", "text", "expected"),
        [
            pytest.param(
                "p.json",
                json.dumps({"options": ["a"], "intercept": 0, "terms": [{"options": ["zz"], "coef": 1}]}),
                ["terms[0].options: unknown option 'zz'"],
                id="json-unknown-option",
            ),
            pytest.param("p.txt", "1.0 * o0 + inf * o1", ["not finite"], id="cp1-non-finite-coefficient"),
            pytest.param(
                "p.txt", "1.0 * o0 + 2.0 * q1", ["column 12", "unknown option 'q1'"], id="cp1-bad-term-column"
            ),
        ],
    )
    def test_bad_model_file_names_what_is_wrong(
        self, capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str, text: str, expected: list[str]
    ) -> None:
        """A JSON model naming an unknown option names the field; a non-finite coefficient in a CP1 text model is
        refused; a CP1 model line that does not parse names the column of the bad term."""
        p = tmp_path / name
        p.write_text(text)
        code, _, err = _run(capsys, "learn", "--power-model", str(p), "--speed-model", "0", "--budget", "5")
        assert code == EXIT_INPUT
        for part in expected:
            assert part in err

    def test_not_a_bundle(self, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """``pareto`` on a plain model file says it wants a bundle."""
        p = tmp_path / "p.json"
        p.write_text(json.dumps(power_model(0).to_json()))
        code, _, err = _run(capsys, "pareto", str(p))
        assert code == EXIT_INPUT
        assert "bundle" in err

    def test_unknown_learner(self, capsys: pytest.CaptureFixture[str]) -> None:
        """An unknown learner lists the choices."""
        code, _, err = _run(capsys, "learn", "--power-model", "1", "--budget", "10", "--learner", "svm")
        assert code == EXIT_INPUT
        assert "stepwise" in err

    def test_bad_configs_csv(self, learned: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
        """A configurations CSV with a bad cell names its line."""
        rows = tmp_path / "rows.csv"
        rows.write_text("config\n7\nseven\n")
        code, _, err = _run(capsys, "predict", str(learned), str(rows), "--target", "power")
        assert code == EXIT_INPUT
        assert "line 3" in err


def test_help_is_fast_import() -> None:
    """``arcus --help`` lists the learning commands without importing numpy's heavy users."""
    code = (
        "import sys; from arcus.runtime.cli.main import build_parser; build_parser();"
        "print(','.join(m for m in ('statsmodels', 'sklearn', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
