"""The pursuits' linear programs through highspy: scipy's linprog's answers, warm re-solves, infeasibility."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from arcus.runtime.learning.lp import EqualityProgram


def _linprog(cost: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    bounds = [(0.0, None)] * (a.shape[1] - 1) + [(None, None)]
    result = linprog(cost, A_eq=a, b_eq=b, bounds=bounds, method="highs")
    return None if result.status != 0 else np.asarray(result.x)


def _program(seed: int, rows: int = 12, cols: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """A pursuit-like program: 0/1 columns, a free intercept column of ones, a right side some x >= 0 meets."""
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 2, size=(rows, cols - 1)).astype(float)
    a = np.column_stack([x, np.ones(rows)])
    truth = np.where(rng.random(cols - 1) < 0.2, rng.random(cols - 1), 0.0)
    return a, x @ truth + 0.3


@pytest.mark.parametrize("seed", range(8))
def test_first_solve_is_linprogs(seed: int) -> None:
    """The first solve gives the optimum scipy's linprog(method="highs") gives for the same program."""
    a, b = _program(seed)
    cost = np.concatenate([np.random.default_rng(100 + seed).random(a.shape[1] - 1) + 0.5, [0.0]])
    ours, theirs = EqualityProgram(a, b).solve(cost), _linprog(cost, a, b)
    assert ours is not None
    assert theirs is not None
    assert np.allclose(a @ ours, b, atol=1e-9)
    assert cost @ ours == pytest.approx(cost @ theirs, rel=1e-9)
    assert np.allclose(ours, theirs, atol=1e-9)


def test_resolving_with_new_costs_matches_a_fresh_program() -> None:
    """Solving again from the last basis (the reweighting rounds) reaches the optimum a fresh program reaches."""
    a, b = _program(3, rows=20, cols=80)
    program = EqualityProgram(a, b)
    rng = np.random.default_rng(7)
    for _ in range(4):
        cost = np.concatenate([rng.random(a.shape[1] - 1) + 0.1, [0.0]])
        warm, cold = program.solve(cost), EqualityProgram(a, b).solve(cost)
        assert warm is not None
        assert cold is not None
        assert cost @ warm == pytest.approx(cost @ cold, rel=1e-9)
        assert np.allclose(a @ warm, b, atol=1e-9)


def test_infeasible_program_has_no_solution() -> None:
    """No non-negative x meets x0 = -1 with the free variable pinned by a second row: None, not an exception."""
    a = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    b = np.array([-1.0, 0.0, 1.0])
    assert EqualityProgram(a, b).solve(np.array([1.0, 0.0])) is None


def test_free_last_variable_may_go_negative() -> None:
    """Every variable is non-negative except the last (the intercept)."""
    a = np.array([[1.0, 1.0]])
    x = EqualityProgram(a, np.array([-2.0])).solve(np.array([1.0, 0.0]))
    assert x is not None
    assert x.tolist() == pytest.approx([0.0, -2.0])
