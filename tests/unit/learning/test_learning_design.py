"""Which design the default measures at each budget: pairwise below 50, I-optimal from 50 to 99, pairwise again
from 100 (where budgets learn what they learned before the third pass on issue 16)."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.learning import DEFAULT_LEARNER, ModelOracle, learn, learner
from arcus.runtime.learning.generate import shipped_speed_model
from arcus.runtime.learning.oracle import TableOracle, load_table
from arcus.runtime.learning.runner import IOPTIMAL_FROM, ONE_ROUND_FROM, design_sampler, front_schedule
from arcus.runtime.learning.sampling import sample


def _oracle(budget: int, number: int = 5) -> ModelOracle:
    return ModelOracle(power_model(number), shipped_speed_model(number), budget, seed=number)


class TestDesignSampler:
    """The default's design by budget; other learners and tables keep their own sampler."""

    @pytest.mark.parametrize(
        ("budget", "expected"),
        [
            (10, "pairwise"),
            (IOPTIMAL_FROM - 1, "pairwise"),
            (IOPTIMAL_FROM, "ioptimal"),
            (99, "ioptimal"),
            (ONE_ROUND_FROM, "pairwise"),
            (250, "pairwise"),
        ],
    )
    def test_by_budget(self, budget: int, expected: str) -> None:
        """The default learner on a model oracle: I-optimal from 50 to 99, pairwise elsewhere."""
        assert design_sampler(learner(DEFAULT_LEARNER), _oracle(budget)) == expected

    def test_other_learners_keep_their_own(self) -> None:
        """Stepwise samples at random and CART too, whatever the budget; sparse keeps the pairwise design."""
        assert design_sampler(learner("stepwise"), _oracle(60)) == "random"
        assert design_sampler(learner("sparse"), _oracle(60)) == "pairwise"
        assert design_sampler(learner("cart"), _oracle(60)) == "random"

    def test_a_table_keeps_the_learners_own(self, tmp_path: object) -> None:
        """A measured table is sampled by the learner's own sampler (DeepPerf's protocol is a fixed sample)."""
        from pathlib import Path

        path = Path(str(tmp_path)) / "t.csv"
        rows = ["a,b,c,PERF"] + [f"{i & 1},{i >> 1 & 1},{i >> 2 & 1},{1 + i}" for i in range(8)]
        path.write_text("\n".join(rows) + "\n")
        oracle = TableOracle(load_table(path), 6)
        assert design_sampler(learner(DEFAULT_LEARNER), oracle) == "pairwise"


def test_budget_fifty_measures_the_ioptimal_design_then_the_front() -> None:
    """At budget 50 the default measures the I-optimal design's first rows, then the learned front: exactly the
    budget, no configuration twice, and the result says which sampler it used."""
    oracle = _oracle(50, 12)
    result = learn(oracle, DEFAULT_LEARNER, seed=12)
    reserve, _ = front_schedule(50, learner(DEFAULT_LEARNER).front_share)
    assert result.sampler == "ioptimal"
    assert oracle.remaining == 0
    assert len(set(result.configs.tolist())) == result.configs.size == 50
    assert np.array_equal(result.configs[: 50 - reserve], sample("ioptimal", 20, 50 - reserve, seed=12))


def test_budget_hundred_is_the_pairwise_design() -> None:
    """From budget 100 the design is the pairwise one, as before the third pass."""
    result = learn(_oracle(100, 7), DEFAULT_LEARNER, seed=7)
    assert result.sampler == "pairwise"
    assert np.array_equal(result.configs[:90], sample("pairwise", 20, 90, seed=7))
