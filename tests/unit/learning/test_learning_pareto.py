"""The exact front: equal to brute force on small spaces, sorted, and written in CP1's config_list form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arcus.runtime.domain.power import PolynomialModel, Term
from arcus.runtime.errors import InputError
from arcus.runtime.learning.pareto import enumeration, front_records, nondominated, pareto_front
from arcus.runtime.learning.space import space_values


def _brute(a: list[float], b: list[float]) -> list[bool]:
    n = len(a)
    return [not any(a[j] <= a[i] and b[j] <= b[i] and (a[j] < a[i] or b[j] < b[i]) for j in range(n)) for i in range(n)]


points = st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=0, max_size=40)


class TestNondominated:
    """The O(n log n) mask agrees with the O(n^2) definition."""

    @settings(max_examples=300, deadline=None)
    @given(points)
    def test_equals_brute_force(self, pts: list[tuple[int, int]]) -> None:
        """On small integer grids (many ties) the mask is the brute-force one."""
        a = [float(p[0]) for p in pts]
        b = [float(p[1]) for p in pts]
        assert nondominated(a, b).tolist() == _brute(a, b)

    def test_identical_points_all_kept(self) -> None:
        """Points with identical objectives do not dominate each other."""
        assert nondominated([1, 1, 2], [1, 1, 0]).tolist() == [True, True, True]


def _model(n: int, intercept: float, terms: list[tuple[tuple[int, ...], float]]) -> PolynomialModel:
    options = tuple(f"o{i}" for i in range(n))
    return PolynomialModel(options, intercept, tuple(Term(tuple(sorted(set(t))), c) for t, c in terms))


term = st.tuples(st.lists(st.integers(0, 4), min_size=1, max_size=2), st.integers(-3, 6).map(float))


class TestParetoFront:
    """The front of two models over a small space equals brute force over every configuration."""

    @settings(max_examples=100, deadline=None)
    @given(
        st.lists(term, max_size=6),
        st.lists(
            st.tuples(st.lists(st.integers(0, 4), min_size=1, max_size=2), st.sampled_from([-0.2, 0.1, 0.3])),
            max_size=4,
        ),
    )
    def test_equals_brute_force_on_5_options(
        self, power_terms: list[tuple[list[int], float]], speed_terms: list[tuple[list[int], float]]
    ) -> None:
        """Every configuration on the brute-force front (P/v, 1/v) is on the computed front, and no other.

        Both sides evaluate the models the same way (summing the same floats), so ties are ties on both.
        """
        power = _model(5, 10.0, [(tuple(t), c) for t, c in power_terms])
        speed = _model(5, 1.0, [(tuple(t), c) for t, c in speed_terms])
        ids = np.arange(32)
        p, v = space_values(power), space_values(speed)
        moving = v > 0
        a, b = (p / v)[moving].tolist(), (1 / v)[moving].tolist()
        expected = {int(c) for c, keep in zip(ids[moving], _brute(a, b), strict=True) if keep}
        assert set(pareto_front(power, speed).configs.tolist()) == expected

    def test_sorted_by_energy_and_cp1_form(self) -> None:
        """Records run from lowest energy per metre up, with CP1's fields plus config and options."""
        power = _model(2, 1.0, [((0,), 1.0), ((1,), 3.0)])
        speed = _model(2, 0.2, [((0,), 0.3), ((1,), 0.5)])
        front = pareto_front(power, speed)
        records = front_records(front)
        assert [r["config_id"] for r in records] == list(range(len(records)))
        energies = [float(str(r["power_load_w"])) / float(str(r["speed"])) for r in records]
        assert energies == sorted(energies)
        first = records[0]
        assert set(first) == {"config_id", "config", "options", "power_load_w", "power_load", "speed"}
        assert first["power_load"] == pytest.approx(float(str(first["power_load_w"])) * 1000 / 3600)
        assert first["options"] == {"o0": int(first["config"]) & 1, "o1": int(first["config"]) >> 1 & 1}  # type: ignore[call-overload]

    def test_power_speed_objectives(self) -> None:
        """On (power, speed) the front trades watts for metres per second."""
        power = _model(2, 1.0, [((0,), 1.0), ((1,), 3.0)])
        speed = _model(2, 0.2, [((0,), 0.3), ((1,), 0.1)])
        front = pareto_front(power, speed, "power-speed")
        assert sorted(front.configs.tolist()) == [0, 1, 3]  # config 2 is slower and dearer than 1

    def test_stopped_configurations_left_out(self) -> None:
        """A configuration predicted not to move is never on the front."""
        power = _model(1, 1.0, [((0,), -1.0)])
        speed = _model(1, 0.5, [((0,), -0.5)])
        assert pareto_front(power, speed).configs.tolist() == [0]

    def test_unknown_objectives(self) -> None:
        """Objectives other than the two named are an input error."""
        m = _model(1, 1.0, [])
        with pytest.raises(InputError, match="energy-time"):
            pareto_front(m, m, "cost")


class TestEnumeration:
    """Past 2^24 only the options the models use are enumerated."""

    def test_small_space_is_enumerated_whole(self) -> None:
        """Up to 24 options every configuration is enumerated and none is held off."""
        ids, off = enumeration(3)
        assert ids.tolist() == list(range(8))
        assert off == ()

    def test_large_space_enumerates_used_options(self) -> None:
        """With 30 options and two used, four configurations are enumerated and the other 28 are off."""
        ids, off = enumeration(30, (2, 29))
        assert sorted(ids.tolist()) == [0, 4, 2**29, 2**29 + 4]
        assert len(off) == 28

    def test_large_front_names_fixed_options(self) -> None:
        """A front over 30 options states which options it held off."""
        power = _model(30, 1.0, [((3,), 2.0)])
        speed = _model(30, 0.3, [((3,), 0.5)])
        front = pareto_front(power, speed)
        assert sorted(front.configs.tolist()) == [0, 8]
        assert "o0" in front.fixed_off
        assert "o3" not in front.fixed_off


def test_subset_prefilter_keeps_the_exact_front(monkeypatch: pytest.MonkeyPatch) -> None:
    """Thinning 2^17 configurations by a subset's front leaves the same front, ties included."""
    from arcus.runtime.learning import pareto

    options = tuple(f"o{i}" for i in range(17))
    power = PolynomialModel(options, 1.0, (*tuple(Term((i,), float(i % 4)) for i in range(17)), Term((0, 5), 2.0)))
    speed = PolynomialModel(options, 0.2, (Term((3,), 0.3), Term((5,), 0.25), Term((7, 9), 0.1)))
    thinned = pareto_front(power, speed)
    monkeypatch.setattr(pareto, "PREFILTER_FROM", 2**40)
    full = pareto_front(power, speed)
    assert thinned.enumerated == full.enumerated == 2**17
    assert np.array_equal(thinned.configs, full.configs)
    assert thinned.configs.size > 1
