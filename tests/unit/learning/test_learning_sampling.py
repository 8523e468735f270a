"""Samplers: distinct configurations, the two extremes first, seeded, and pairwise covering all pair values."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.errors import InputError
from arcus.runtime.learning.features import bits
from arcus.runtime.learning.sampling import sample


@pytest.mark.parametrize("name", ["uniform", "pairwise", "designed", "ioptimal"])
def test_budget_two_is_the_extremes(name: str) -> None:
    """A budget of 2 is the all-off and the all-on configuration (every sampler but the paper's ``random``)."""
    assert sample(name, 20, 2, seed=5).tolist() == [0, 2**20 - 1]


def test_random_does_not_force_the_extremes() -> None:
    """The paper's sample is uniform at random: across seeds, all-on is almost never among 10 configurations."""
    assert sum(2**20 - 1 in sample("random", 20, 10, seed).tolist() for seed in range(50)) == 0


@pytest.mark.parametrize("name", ["uniform", "random", "pairwise", "designed", "ioptimal"])
class TestEverySampler:
    """What every sampler promises."""

    def test_distinct_and_sized(self, name: str) -> None:
        """The sample has exactly budget distinct ids inside the space."""
        ids = sample(name, 20, 300, seed=1)
        assert len(ids) == 300 == len(set(ids.tolist()))
        assert ids.min() >= 0
        assert ids.max() < 2**20

    def test_seeded(self, name: str) -> None:
        """The same seed gives the same sample; another seed another."""
        assert np.array_equal(sample(name, 20, 50, 3), sample(name, 20, 50, 3))
        assert not np.array_equal(sample(name, 20, 50, 3), sample(name, 20, 50, 4))

    def test_whole_small_space(self, name: str) -> None:
        """A budget equal to the space takes every configuration."""
        assert sorted(sample(name, 4, 16, 0).tolist()) == list(range(16))

    def test_population(self, name: str) -> None:
        """With a population (a measured table) only its ids are chosen."""
        population = np.array([3, 5, 6, 9, 12, 15], dtype=np.int64)
        ids = sample(name, 4, 4, 0, population)
        assert set(ids.tolist()) <= set(population.tolist())


def test_pairwise_covers_every_pair_value() -> None:
    """Twenty pairwise-chosen configurations show every pair of 20 options in all four value combinations."""
    b = bits(sample("pairwise", 20, 20, seed=0), 20).astype(int)
    for i in range(20):
        for j in range(i + 1, 20):
            assert len(set(zip(b[:, i], b[:, j], strict=True))) == 4


class TestDesigned:
    """The designed sample: each option alone on, each alone off, then the pairwise design, within the budget."""

    @pytest.mark.parametrize("budget", [5, 22, 42, 43, 100])
    def test_exactly_the_budget_never_twice(self, budget: int) -> None:
        """Whatever the budget, the sample has that many configurations and none twice."""
        ids = sample("designed", 20, budget, seed=9).tolist()
        assert len(ids) == budget == len(set(ids))

    def test_each_option_alone_then_each_alone_off(self) -> None:
        """After all-off and all-on come the 20 one-option and the 20 all-but-one configurations."""
        full = 2**20 - 1
        ids = sample("designed", 20, 60, seed=2).tolist()
        assert ids[:2] == [0, full]
        assert ids[2:22] == [1 << i for i in range(20)]
        assert ids[22:42] == [full ^ (1 << i) for i in range(20)]

    def test_one_option_samples_pin_main_effects(self) -> None:
        """From all-off and each option alone, every learner of a pairwise model reads each main effect exactly."""
        from arcus.runtime.domain.cp1 import power_model
        from arcus.runtime.learning.shrunk import fit_shrunk

        truth = power_model(40)
        ids = sample("designed", 20, 22, seed=0)
        learned = fit_shrunk(ids, truth.predict(ids), truth.options)
        alone = np.asarray([1 << i for i in range(20)], dtype=np.int64)
        assert learned.predict(alone) == pytest.approx(truth.predict(alone), abs=1e-6)

    def test_a_table_gets_the_pairwise_design(self) -> None:
        """A measured table may lack the one-option configurations: there the designed sample is pairwise."""
        population = np.arange(3, 200, 7, dtype=np.int64)
        assert np.array_equal(sample("designed", 8, 10, 4, population), sample("pairwise", 8, 10, 4, population))


class TestIoptimal:
    """The I-optimal design: each step keeps the candidate that most lowers the prior's average prediction variance."""

    @staticmethod
    def average_variance(ids: np.ndarray, on: float) -> float:
        """The prior's prediction variance after measuring ``ids`` exactly, averaged over random configurations.

        Computed from scratch (posterior covariance by one solve, the average by sampling configurations with each
        option on with probability ``on``), not by the sampler's rank-one updates.
        """
        from arcus.runtime.learning.sampling import COMMON_VARIANCE, _pair_features

        n = 20
        pairs = n * (n - 1) // 2
        size = 1 + n + pairs
        prior = np.eye(size)
        prior[0, 0] = 0.0
        common = np.zeros((3, size))
        common[0, 0] = 1.0
        common[1, 1 : 1 + n] = 1.0 / np.sqrt(n)
        common[2, 1 + n :] = 1.0 / np.sqrt(pairs)
        prior += COMMON_VARIANCE * common.T @ common
        x = _pair_features(bits(ids, n))
        gain = prior @ x.T
        posterior = prior - gain @ np.linalg.pinv(x @ gain) @ gain.T
        rng = np.random.default_rng(0)
        z = _pair_features((rng.random((4000, n)) < on).astype(np.float64))
        return float(np.mean(np.sum((z @ posterior) * z, axis=1)))

    @pytest.mark.parametrize("on", [0.5, 0.25])
    def test_less_variance_than_pairwise(self, on: float) -> None:
        """At 40 measurements the design leaves less prediction variance than the pairwise one, over uniform
        configurations and over configurations with few options on (where fronts lie), seeds 0-2."""
        for seed in range(3):
            ioptimal = self.average_variance(sample("ioptimal", 20, 40, seed), on)
            pairwise = self.average_variance(sample("pairwise", 20, 40, seed), on)
            assert ioptimal < pairwise

    def test_a_table_is_sampled_from_its_rows(self) -> None:
        """On a measured table the moments are the population's: still distinct rows of it, the extremes first."""
        population = np.arange(0, 2**10, 3, dtype=np.int64)
        ids = sample("ioptimal", 10, 30, 4, population).tolist()
        assert len(ids) == 30 == len(set(ids))
        assert set(ids) <= set(population.tolist())


def test_unknown_sampler() -> None:
    """An unknown sampler name is an input error listing the choices."""
    with pytest.raises(InputError, match="pairwise"):
        sample("latin", 20, 10, 0)
