"""The basis pursuits' linear programs, solved by HiGHS through ``highspy``.

``scipy.optimize.linprog(method="highs")`` solves them with the same solver, but importing ``scipy.optimize`` takes
about 0.6 s (it loads scipy.linalg, scipy.fft and scipy.special on the way), more than the programs of ``arcus
learn`` take to solve at budget 100; ``highspy`` imports in about 0.05 s. The first solve of a program is set up
as ``linprog`` sets it up (presolve on, the dual simplex), so it gives ``linprog``'s answer. A pursuit then solves
the same program again with new costs (its reweighting rounds), so :class:`EqualityProgram` keeps the HiGHS
instance and each later solve starts from the last optimal basis with presolve off (presolve would throw the basis
away); a re-solve takes a few milliseconds where a first solve at 100 samples takes 15-30. ``highspy`` is pinned to
one minor version, HiGHS 1.12 (scipy 1.17's), so that the same samples give the same models on every install
(``docs/learning-speed.md``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["FEASIBILITY_TOLERANCE", "EqualityProgram"]

#: A solution breaking a bound or an equality by more than this is no solution (``linprog``'s check:
#: ``sqrt(1e-9) * 10``).
FEASIBILITY_TOLERANCE = float(np.sqrt(1e-9) * 10)


class EqualityProgram:
    """Minimise ``cost @ x`` subject to ``a_eq @ x == b_eq``, every variable non-negative but the last (free).

    :meth:`solve` takes the costs; the constraints are fixed, so solving again for other costs starts from the
    last optimal basis.
    """

    def __init__(self, a_eq: npt.NDArray[np.float64], b_eq: npt.NDArray[np.float64]) -> None:
        import highspy

        self._a = np.asarray(a_eq, dtype=np.float64)
        self._b = np.asarray(b_eq, dtype=np.float64)
        n_row, n_col = self._a.shape
        self._highs = highs = highspy.Highs()
        self._optimal = highspy.HighsModelStatus.kOptimal
        for name, value in (
            ("output_flag", False),
            ("log_to_console", False),
            ("presolve", "on"),
            ("simplex_strategy", 1),  # the dual simplex
            ("highs_debug_level", 0),
        ):
            highs.setOptionValue(name, value)
        lp = highspy.HighsLp()
        lp.num_col_ = n_col
        lp.num_row_ = n_row
        lp.col_cost_ = np.zeros(n_col)
        lower = np.zeros(n_col)
        lower[-1] = -highspy.kHighsInf
        lp.col_lower_ = lower
        lp.col_upper_ = np.full(n_col, highspy.kHighsInf)
        lp.row_lower_ = self._b
        lp.row_upper_ = self._b
        # Column-wise sparse storage of the non-zero entries, rows ascending within a column.
        columns = self._a.T
        nonzero = columns != 0.0
        matrix = lp.a_matrix_
        matrix.format_ = highspy.MatrixFormat.kColwise
        matrix.num_col_ = n_col
        matrix.num_row_ = n_row
        matrix.start_ = np.concatenate([[0], np.cumsum(nonzero.sum(axis=1))]).astype(np.int32)
        matrix.index_ = np.nonzero(nonzero)[1].astype(np.int32)
        matrix.value_ = columns[nonzero]
        highs.passModel(lp)
        self._columns = np.arange(n_col, dtype=np.int32)

    def solve(self, cost: npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | None:
        """The optimal ``x`` for ``cost``, or None when the program is infeasible, unbounded, or HiGHS stops short
        of an optimum (or its solution breaks a constraint by more than :data:`FEASIBILITY_TOLERANCE`)."""
        highs = self._highs
        highs.changeColsCost(self._columns.size, self._columns, np.asarray(cost, dtype=np.float64))
        highs.run()
        # Later solves start from this one's basis, which presolve would throw away.
        highs.setOptionValue("presolve", "off")
        if highs.getModelStatus() != self._optimal:
            return None
        x = np.asarray(highs.getSolution().col_value, dtype=np.float64)
        if x.shape != self._columns.shape or not np.all(np.isfinite(x)):
            return None
        residual = float(np.abs(self._a @ x - self._b).max(initial=0.0))
        if residual > FEASIBILITY_TOLERANCE or float(x[:-1].min(initial=0.0)) < -FEASIBILITY_TOLERANCE:
            return None
        return x
