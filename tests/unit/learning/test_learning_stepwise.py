"""Stepwise regression: thresholds decide every step, and a known model comes back exactly."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.errors import InputError
from arcus.runtime.learning.stepwise import Step, fit_stepwise, stepwise_select

# Hald's cement data (Draper and Smith), the textbook case for stepwise regression: one row per variable x1..x4,
# a column per observation.
HALD_X = np.ascontiguousarray(
    np.array(
        [
            [7, 1, 11, 11, 7, 11, 3, 1, 2, 21, 1, 11, 10],
            [26, 29, 56, 31, 52, 55, 71, 31, 54, 47, 40, 66, 68],
            [6, 15, 8, 8, 6, 9, 17, 22, 18, 4, 23, 9, 8],
            [60, 52, 20, 47, 33, 22, 6, 44, 22, 26, 34, 12, 12],
        ],
        dtype=np.float64,
    ).T
)
HALD_Y = np.array([78.5, 74.3, 104.3, 87.6, 95.9, 109.2, 102.7, 72.5, 93.1, 115.9, 83.8, 113.3, 109.4])

OPTIONS = ("a", "b", "c", "d", "e", "f")


class TestThresholds:
    """The entry and exit thresholds decide each step, as the paper's recipe states."""

    def test_entry_at_005_stops_before_x2(self) -> None:
        """At 0.05, x4 then x1 enter; x2 (p = 0.052) does not, so nothing is removed."""
        result = stepwise_select(HALD_X, HALD_Y, 0.05, 0.05)
        assert [(s.action, s.term) for s in result.steps] == [("add", 3), ("add", 0)]
        assert result.selected == (3, 0)

    def test_entry_at_010_adds_x2_then_removes_x4(self) -> None:
        """At 0.10, x2 enters (p = 0.052) and then x4 (p = 0.205) leaves: the textbook x1 + x2 model."""
        result = stepwise_select(HALD_X, HALD_Y, 0.10, 0.10)
        assert [(s.action, s.term) for s in result.steps] == [("add", 3), ("add", 0), ("add", 1), ("remove", 3)]
        assert sorted(result.selected) == [0, 1]
        assert result.steps[2].p_value == pytest.approx(0.0517, abs=5e-4)
        assert result.steps[3].p_value == pytest.approx(0.2054, abs=5e-4)

    def test_x1_x2_coefficients_match_least_squares(self) -> None:
        """The final model's coefficients are the least-squares fit on the selected terms."""
        result = stepwise_select(HALD_X, HALD_Y, 0.10, 0.10)
        coefs = dict(zip(result.selected, result.coefs, strict=True))
        assert result.intercept == pytest.approx(52.5773, abs=1e-3)
        assert coefs[0] == pytest.approx(1.4683, abs=1e-3)
        assert coefs[1] == pytest.approx(0.6623, abs=1e-3)

    def test_exit_below_entry_is_refused(self) -> None:
        """An exit threshold below the entry threshold could cycle, so it is an input error."""
        with pytest.raises(InputError, match="below entry"):
            stepwise_select(HALD_X, HALD_Y, 0.1, 0.05)

    def test_steps_are_recorded_with_p_values(self) -> None:
        """Every step names its action, term and p-value."""
        first = stepwise_select(HALD_X, HALD_Y).steps[0]
        assert first == Step("add", 3, pytest.approx(0.000576, abs=1e-5))


class TestRecovery:
    """On noise-free samples of a sparse polynomial, stepwise finds exactly its terms."""

    def test_recovers_small_model_exactly(self) -> None:
        """All 64 configurations of a 6-option model give back its terms and coefficients."""
        truth = PolynomialModel(OPTIONS, 2.0, (Term((0,), 1.5), Term((2,), 4.0), Term((5,), 0.75), Term((1, 3), 2.25)))
        configs = np.arange(64, dtype=np.int64)
        learned = fit_stepwise(configs, truth.predict(configs), OPTIONS)
        assert learned.intercept == pytest.approx(2.0)
        assert {t.indices: round(t.coef, 9) for t in learned.terms} == {
            (0,): 1.5,
            (2,): 4.0,
            (5,): 0.75,
            (1, 3): 2.25,
        }

    def test_deterministic(self) -> None:
        """The same samples give the same model, term for term."""
        rng = np.random.default_rng(4)
        configs = rng.choice(64, size=30, replace=False)
        y = rng.normal(size=30) + (configs & 1) * 3.0
        assert fit_stepwise(configs, y, OPTIONS) == fit_stepwise(configs, y, OPTIONS)

    def test_fewer_samples_than_candidates(self) -> None:
        """With 12 samples and 21 candidates it still finds a 3-term model, leaving residual degrees of freedom."""
        truth = PolynomialModel(OPTIONS, 1.0, (Term((0,), 3.0), Term((4,), 2.0), Term((1, 2), 1.5)))
        configs = np.random.default_rng(1).choice(64, size=12, replace=False)
        learned = fit_stepwise(configs, truth.predict(configs), OPTIONS)
        assert {t.indices: round(t.coef, 9) for t in learned.terms} == {(0,): 3.0, (4,): 2.0, (1, 2): 1.5}

    def test_never_runs_out_of_degrees_of_freedom(self) -> None:
        """On 8 samples the model never grows past 6 terms (one residual degree of freedom is kept)."""
        rng = np.random.default_rng(0)
        configs = rng.choice(64, size=8, replace=False)
        learned = fit_stepwise(configs, rng.normal(size=8), OPTIONS, p_enter=0.5, p_remove=0.5)
        assert len(learned.terms) <= len(configs) - 2


def _interaction_case() -> tuple[np.ndarray, np.ndarray]:
    """Four options, every configuration three times: ``10 * a * b + 3 * c`` plus seeded noise (sigma 0.3)."""
    from arcus.runtime.learning.features import pairwise_terms

    configs = np.concatenate([np.arange(16, dtype=np.int64)] * 3)
    x = pairwise_terms(4).matrix(configs)
    y = 10.0 * x[:, 0] * x[:, 1] + 3.0 * x[:, 2] + np.random.default_rng(0).normal(0.0, 0.3, configs.size)
    return x, y


class TestHierarchy:
    """The paper's recipe: an interaction is a candidate only once both its options are in the model."""

    def test_pair_enters_only_after_both_its_options(self) -> None:
        """With the hierarchy, a and b enter before a * b, though a * b alone explains most of the variance."""
        from arcus.runtime.learning.features import pairwise_terms
        from arcus.runtime.learning.stepwise import term_parents

        candidates = pairwise_terms(4)
        x, y = _interaction_case()
        result = stepwise_select(x, y, parents=term_parents(candidates))
        added = [candidates.terms[s.term] for s in result.steps if s.action == "add"]
        for k, term in enumerate(added):
            if len(term) == 2:
                assert {(term[0],), (term[1],)} <= set(added[:k]), f"{term} entered before its options"
        assert (0, 1) in added

    def test_options_that_only_carried_the_pair_leave_again(self) -> None:
        """Once a * b is in, a and b no longer pass the exit test at 0.05 and are removed; a * b and c stay."""
        from arcus.runtime.learning.features import pairwise_terms
        from arcus.runtime.learning.stepwise import term_parents

        candidates = pairwise_terms(4)
        x, y = _interaction_case()
        result = stepwise_select(x, y, parents=term_parents(candidates))
        removed = [(candidates.terms[s.term], s.p_value) for s in result.steps if s.action == "remove"]
        assert {term for term, _ in removed} == {(0,), (1,)}
        assert all(p > 0.05 for _, p in removed)
        assert sorted(candidates.terms[k] for k in result.selected) == [(0, 1), (2,)]

    def test_without_hierarchy_the_pair_enters_first(self) -> None:
        """``parents=None`` lets every pair compete from the first step: a * b, the strongest, enters first."""
        from arcus.runtime.learning.features import pairwise_terms

        candidates = pairwise_terms(4)
        x, y = _interaction_case()
        result = stepwise_select(x, y)
        assert candidates.terms[result.steps[0].term] == (0, 1)

    def test_fit_stepwise_is_hierarchical_by_default(self) -> None:
        """The ``stepwise`` learner, given a noisy sample, keeps no pair the truth lacks."""
        truth = PolynomialModel(OPTIONS, 1.0, (Term((0,), 2.0), Term((1,), 1.0), Term((1, 4), 6.0), Term((2, 3), 4.0)))
        configs = np.random.default_rng(1).choice(64, size=40, replace=False).astype(np.int64)
        y = truth.predict(configs) + np.random.default_rng(2).normal(0.0, 0.05, configs.size)
        learned = fit_stepwise(configs, y, OPTIONS)
        pairs = {t.indices for t in learned.terms if len(t.indices) == 2}
        assert pairs <= {(1, 4), (2, 3)}

    def test_keep_parents_holds_the_options_of_a_pair(self) -> None:
        """With ``keep_parents``, a and b stay while a * b is in, though their own p-values exceed 0.05."""
        from arcus.runtime.learning.features import pairwise_terms
        from arcus.runtime.learning.stepwise import term_parents

        candidates = pairwise_terms(4)
        x, y = _interaction_case()
        result = stepwise_select(x, y, parents=term_parents(candidates), keep_parents=True)
        assert not [s for s in result.steps if s.action == "remove"]
        assert sorted(candidates.terms[k] for k in result.selected) == [(0,), (0, 1), (1,), (2,)]
