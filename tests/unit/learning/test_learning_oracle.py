"""The budgeted oracle: it answers, counts, adds seeded noise, and refuses past its budget."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.errors import InputError
from arcus.runtime.learning.generate import shipped_speed_model
from arcus.runtime.learning.oracle import BudgetExhausted, ModelOracle, TableOracle, load_table

PERF = Path(__file__).resolve().parents[3] / ".." / "shared" / "reference" / "perf_datasets"


def _oracle(budget: int = 10, noise: float = 0.0, seed: int = 0) -> ModelOracle:
    return ModelOracle(power_model(17), shipped_speed_model(17), budget, noise, seed)


class TestModelOracle:
    """Answers from a model pair."""

    def test_answers_truth(self) -> None:
        """Without noise the oracle returns the models' values."""
        got = _oracle().measure([0, 5, 2**20 - 1])
        assert got["power"] == pytest.approx(power_model(17).predict([0, 5, 2**20 - 1]))
        assert got["speed"] == pytest.approx(shipped_speed_model(17).predict([0, 5, 2**20 - 1]))

    def test_counts_and_refuses_past_budget(self) -> None:
        """Queries count against the budget; one more than it allows raises BudgetExhausted."""
        oracle = _oracle(budget=3)
        oracle.measure([1, 2])
        assert (oracle.used, oracle.remaining) == (2, 1)
        with pytest.raises(BudgetExhausted, match="after 2 of a budget of 3"):
            oracle.measure([3, 4])
        assert oracle.used == 2

    def test_budget_exhausted_is_input_error(self) -> None:
        """Asking past the budget is bad input, so the CLI exits 2 on it."""
        assert issubclass(BudgetExhausted, InputError)

    @pytest.mark.parametrize("budget", [1, 0, 2**20 + 1])
    def test_budget_outside_space(self, budget: int) -> None:
        """A budget below 2 or above the space is refused with the allowed range."""
        with pytest.raises(InputError, match="from 2 to 1,048,576"):
            _oracle(budget=budget)

    def test_noise_is_seeded_and_relative(self) -> None:
        """The same seed gives the same noisy answers; the noise is about sigma times the value."""
        ids = np.arange(1000, 3000)
        a = _oracle(budget=5000, noise=0.05, seed=3).measure(ids)["power"]
        b = _oracle(budget=5000, noise=0.05, seed=3).measure(ids)["power"]
        truth = power_model(17).predict(ids)
        assert np.array_equal(a, b)
        rel = a[truth > 0] / truth[truth > 0] - 1
        assert 0.04 < rel.std() < 0.06

    def test_options_must_agree(self) -> None:
        """A speed model over other options is refused."""
        other = PolynomialModel(("x",), 1.0, (Term((0,), 0.1),))
        with pytest.raises(InputError, match="different options"):
            ModelOracle(power_model(0), other, 10)


class TestTableOracle:
    """Answers from a table of measured configurations."""

    def test_reads_table_and_answers_rows(self, tmp_path: Path) -> None:
        """Each row is a configuration id over the option columns; repeated rows are averaged."""
        path = tmp_path / "t.csv"
        path.write_text("a,b,PERF\n0,0,1.0\n1,0,2.0\n0,1,3.0\n0,1,5.0\n")
        table = load_table(path)
        assert table.options == ("a", "b")
        assert table.configs.tolist() == [0, 1, 2]
        assert table.values.tolist() == [1.0, 2.0, 4.0]
        assert table.rows.tolist() == [0, 1, 2, 2]  # the file's lines, in order, repeats kept
        oracle = TableOracle(table, 3)
        assert oracle.measure([2, 0])["perf"].tolist() == [4.0, 1.0]
        with pytest.raises(InputError, match="was not measured"):
            TableOracle(table, 3).measure([3])

    def test_bad_cell_named(self, tmp_path: Path) -> None:
        """A cell that is not 0 or 1 is named by line and column."""
        path = tmp_path / "t.csv"
        path.write_text("a,b,PERF\n0,0,1.0\n1,2,2.0\n")
        with pytest.raises(InputError, match="line 3 column 2"):
            load_table(path)

    def test_budget_bounded_by_rows(self, tmp_path: Path) -> None:
        """The space of a table is its rows."""
        path = tmp_path / "t.csv"
        path.write_text("a,PERF\n0,1.0\n1,2.0\n")
        with pytest.raises(InputError, match="from 2 to 2"):
            TableOracle(load_table(path), 3)

    def test_reads_x264(self) -> None:
        """The real x264 table loads with its 13 options and 1,152 configurations."""
        if not (PERF / "x264.csv").is_file():
            pytest.skip("shared/reference/perf_datasets is not beside this checkout")
        table = load_table(PERF / "x264.csv")
        assert (len(table.options), len(table.configs)) == (13, 1152)
