"""Accuracy metrics: ties, zeros, hypervolume and front quality."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.learning.generate import shipped_speed_model
from arcus.runtime.learning.metrics import front_quality, hypervolume, mape, spearman
from arcus.runtime.learning.pareto import pareto_front


class TestScalar:
    """Spearman and MAPE."""

    def test_spearman_ignores_rounding_inside_ties(self) -> None:
        """A prediction that differs from tied truths only by rounding error ranks as perfect."""
        truth = np.array([1.0, 1.0, 2.0, 3.0])
        assert spearman(truth, truth + np.array([1e-13, -1e-13, 0.0, 0.0])) == pytest.approx(1.0)

    def test_spearman_constant(self) -> None:
        """A constant prediction of a varying truth has no rank correlation."""
        assert spearman([1.0, 2.0, 3.0], [5.0, 5.0, 5.0]) == 0.0

    def test_mape_skips_zero_truth(self) -> None:
        """Configurations whose true value is zero do not enter MAPE."""
        assert mape([0.0, 10.0, 20.0], [3.0, 11.0, 18.0]) == pytest.approx(10.0)


class TestFront:
    """Hypervolume and front quality."""

    def test_hypervolume_of_staircase(self) -> None:
        """Two points below a (3, 3) reference dominate 2*1 + 1*2 ... counted once: area 5 - 1 = 3... exactly 3."""
        assert hypervolume([1.0, 2.0], [2.0, 1.0], (3.0, 3.0)) == pytest.approx(3.0)

    def test_hypervolume_ignores_dominated(self) -> None:
        """A dominated point adds nothing."""
        assert hypervolume([1.0, 2.0, 2.5], [2.0, 1.0, 2.5], (3.0, 3.0)) == pytest.approx(3.0)

    def test_truth_scores_perfectly(self) -> None:
        """The true front has recall 1 and hypervolume ratio 1 against itself."""
        power, speed = power_model(5), shipped_speed_model(5)
        front = pareto_front(power, speed)
        q = front_quality(power, speed, front, front)
        assert (q.recall, q.hypervolume_ratio) == (1.0, pytest.approx(1.0))
        assert q.true_size == q.learned_size == front.configs.size


class TestRanks:
    """Average ranks and Spearman without scipy.stats, equal to scipy's on ties and on continuous values."""

    def test_ties_share_the_mean_position(self) -> None:
        """Equal values get the mean of the positions they span, from 1."""
        from arcus.runtime.learning.metrics import ranks

        assert ranks([3.0, 1.0, 3.0, 2.0, 3.0]).tolist() == [4.0, 1.0, 4.0, 2.0, 4.0]

    def test_matches_scipy(self) -> None:
        """On rounded noisy data (many ties) the ranks and the correlation are scipy's."""
        from scipy.stats import rankdata, spearmanr

        from arcus.runtime.learning.metrics import ranks, spearman

        rng = np.random.default_rng(4)
        a = np.round(rng.normal(size=500), 1)
        b = a + rng.normal(size=500)
        assert ranks(a) == pytest.approx(rankdata(a))
        assert spearman(a, b) == pytest.approx(float(spearmanr(a, b).statistic), abs=1e-12)

    @pytest.mark.parametrize(
        "values",
        [
            np.round(np.random.default_rng(5).normal(size=3000), 2) * 37.0,  # many ties
            np.random.default_rng(6).random(4097) * 1e3,  # all distinct, a size past a power of two
            np.array([2.5e-10, -2.5e-10, 1e-10, 7.0]),  # rounding to 9 decimals makes the first three tie at 0
            np.array([1e12, -1e12, 3.0]),  # too far apart to pack: the float path
            np.array([5.0]),
        ],
    )
    def test_packed_ranks_are_the_rounded_ranks(self, values: np.ndarray) -> None:
        """Spearman's packed integer sort ranks exactly as ranking the values rounded to 9 decimals does."""
        from arcus.runtime.learning.metrics import _rounded_ranks, ranks

        assert _rounded_ranks(values).tolist() == ranks(np.round(values, 9)).tolist()
