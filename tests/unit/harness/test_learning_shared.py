"""A campaign learns each content key once: which runs share a key, and that the shared result is what they would
have learned themselves (issue 28's "learning done once")."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from arcus.runtime.evaluation.campaign import Pair, learn_for, learning_key_of
from arcus.runtime.harness.levels import level_inputs


def _pair(level: str, *, model: int = 3, budget: int = 10, start: str = "l1") -> Pair:
    spec = {
        "test_configuration": {
            "level": "c",
            "start-loc": start,
            "target-locs": ["l2", "l4"],
            "power-model": model,
            "discharge-budget": budget,
        },
        "perturbation": {"perturbSeqs": {"Target1": [{"type": "bp_easy", "ratio": 0.1}]}},
    }
    return Pair("T", level, "T_c.json", json.dumps(spec).encode())


class TestLearningKey:
    """What a run learns is a function of the true models, the budget, the seed and the learner: so is its key."""

    def test_c_and_d_of_a_test_share_one_key_o_has_its_own(self) -> None:
        """Levels c and d learn the same thing (d also keeps the measurements); o is given the true front."""
        c, d, o = (learning_key_of(_pair(level), 0) for level in "cdo")
        assert len(c) == len(o) == 64
        assert c == d
        assert o != c

    def test_levels_a_and_b_learn_nothing(self) -> None:
        """The reactive levels have no key: nothing is learned, nothing is shared."""
        assert learning_key_of(_pair("a"), 0) == learning_key_of(_pair("b"), 0) == ""

    def test_tests_of_the_same_model_budget_and_seed_share_a_key(self) -> None:
        """The mission (start, targets, perturbations) is not part of what is learned."""
        assert learning_key_of(_pair("c", start="l6"), 0) == learning_key_of(_pair("c"), 0)

    def test_another_model_budget_or_seed_is_another_key(self) -> None:
        """Each of the inputs of the learning changes the key."""
        base = learning_key_of(_pair("c"), 0)
        assert learning_key_of(_pair("c", model=4), 0) != base
        assert learning_key_of(_pair("c", budget=25), 0) != base
        assert learning_key_of(_pair("c"), 1) != base
        assert learning_key_of(_pair("o", model=4), 0) != learning_key_of(_pair("o"), 0)

    def test_a_bad_spec_has_no_key(self) -> None:
        """A spec that does not parse learns nothing shared: its own run reports why, as an error row."""
        assert learning_key_of(Pair("T", "c", "T_c.json", b"{not json"), 0) == ""


class TestSharedLearning:
    """The shared result carries the same models a run would have learned alone."""

    @pytest.mark.parametrize("level", ["c", "d"])
    def test_the_shared_front_is_the_one_each_level_learns(self, level: str, tmp_path: Path) -> None:
        """c's front and d's front and measurements, from one learning, equal level_inputs' own for that level."""
        from arcus.runtime.domain.spec import parse_spec

        pair = _pair(level)
        shared = learn_for(_pair("c"), 0, learning_key_of(pair, 0), hung=str(tmp_path))
        assert shared is not None
        spec = parse_spec(json.loads(pair.spec_bytes), "T_c.json")
        own = level_inputs(dataclasses.replace(spec, level=level), 0)
        assert shared.inputs.front == own.front
        if level == "d":
            assert shared.inputs.learning == own.learning

    def test_o_shares_the_true_front(self, tmp_path: Path) -> None:
        """Level o's shared result is the true front and no measurements."""
        from arcus.runtime.domain.spec import parse_spec

        pair = _pair("o")
        shared = learn_for(pair, 0, learning_key_of(pair, 0), hung=str(tmp_path))
        assert shared is not None
        spec = parse_spec(json.loads(pair.spec_bytes), "T_c.json")
        assert shared.inputs.front == level_inputs(spec, 0, oracle=True).front
        assert shared.inputs.learning is None

    def test_learning_that_cannot_be_done_is_left_to_the_run(self, tmp_path: Path) -> None:
        """A budget the learner refuses gives no shared result: each run then fails as it would have alone."""
        pair = _pair("c", budget=0)
        assert learn_for(pair, 0, "k", hung=str(tmp_path)) is None

    def test_learning_past_its_bound_twice_is_left_to_the_runs(self, tmp_path: Path) -> None:
        """Two tries of a learning that passed their bound (their stack files here): no third, each run learns itself
        under its own bound."""
        pair = _pair("c")
        key = learning_key_of(pair, 0)
        for pid in (11, 12):
            (tmp_path / f"learning_{key[:16]}.{pid}.txt").write_text("run learning ...\nTimeout (0:00:01)!\n")
        assert learn_for(pair, 0, key, hung=str(tmp_path)) is None
