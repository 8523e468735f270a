"""The shrunk fit: every sample fitted, options alike and pairs alike where the samples leave them open."""

from __future__ import annotations

import numpy as np
import pytest

from arcus.runtime.domain.cp1 import power_model
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.learning.features import pairwise_terms
from arcus.runtime.learning.sampling import sample
from arcus.runtime.learning.shrunk import fit_shrunk, shrunk_coefficients


class TestShrunkFit:
    """What the shrunk polynomial promises, on CP1's power models and on constructed cases."""

    @pytest.mark.parametrize("nonneg", [True, False])
    def test_fits_every_sample(self, nonneg: bool) -> None:
        """Forty samples of CP1 model 63 are predicted to rounding error, with or without the sign constraint."""
        truth = power_model(63)
        ids = sample("pairwise", 20, 40, seed=63)
        learned = fit_shrunk(ids, truth.predict(ids), truth.options, nonneg=nonneg)
        assert learned.predict(ids) == pytest.approx(truth.predict(ids), abs=1e-3)

    def test_nonneg_keeps_every_coefficient_non_negative(self) -> None:
        """With ``nonneg`` no option or pair coefficient is below zero."""
        truth = power_model(80)
        ids = sample("pairwise", 20, 30, seed=80)
        learned = fit_shrunk(ids, truth.predict(ids), truth.options)
        assert min(t.coef for t in learned.terms) >= 0.0

    def test_options_alike_when_the_samples_cannot_tell_them_apart(self) -> None:
        """From all-off, all-on and a half-on configuration, options the samples treat alike get equal effects."""
        options = tuple("abcdef")
        ids = np.asarray([0, 63, 0b000111], dtype=np.int64)
        y = np.asarray([1.0, 31.0, 10.0])
        learned = fit_shrunk(ids, y, options)
        mains = {t.indices[0]: t.coef for t in learned.terms if len(t.indices) == 1}
        assert mains[0] == pytest.approx(mains[1]) == pytest.approx(mains[2])
        assert mains[3] == pytest.approx(mains[4]) == pytest.approx(mains[5])
        assert learned.predict(ids) == pytest.approx(y, abs=1e-4)

    def test_many_samples_recover_the_truth(self) -> None:
        """With every configuration of a 5-option polynomial measured, the shrunk fit is that polynomial."""
        truth = PolynomialModel.from_json(
            {
                "options": list("abcde"),
                "intercept": 1.0,
                "terms": [{"options": ["a"], "coef": 2.0}, {"options": ["b", "d"], "coef": 5.0}],
            }
        )
        ids = np.arange(32, dtype=np.int64)
        learned = fit_shrunk(ids, truth.predict(ids), truth.options, nonneg=False)
        assert learned.predict(ids) == pytest.approx(truth.predict(ids), abs=1e-5)

    def test_coefficients_have_one_per_column(self) -> None:
        """The low-level fit returns an intercept and one coefficient per design column."""
        x = pairwise_terms(4).matrix(np.arange(8, dtype=np.int64))
        intercept, coef = shrunk_coefficients(x, np.arange(8, dtype=np.float64), 4, nonneg=True)
        assert np.isfinite(intercept)
        assert coef.shape == (x.shape[1],)
