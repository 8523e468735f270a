"""Ground truth behind a query budget: the only way a learner sees the hidden power and speed models.

:class:`ModelOracle` answers from models (CP1's power model and a speed model); :class:`TableOracle` answers from
a table of measured configurations (``shared/reference/perf_datasets/*.csv``). Both count queries and refuse, with
:class:`BudgetExhausted`, once the budget is spent. Measurement noise is relative and seeded:
``measured = true * (1 + sigma * N(0, 1))``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from arcus.runtime.errors import InputError
from arcus.runtime.learning.predictor import Predictor, predictor_options
from arcus.runtime.learning.tables import read_rows

__all__ = ["BudgetExhausted", "ModelOracle", "PerfTable", "TableOracle", "check_budget", "load_table"]


class BudgetExhausted(InputError):
    """Raised when a learner asks an oracle for more measurements than its budget allows."""

    def __init__(self, budget: int, used: int, asked: int) -> None:
        super().__init__(
            "oracle", "budget", f"asked for {asked} more measurement(s) after {used} of a budget of {budget}"
        )
        self.budget = budget
        self.used = used
        self.asked = asked


def check_budget(budget: int, space: int, source: str = "budget") -> int:
    """Return ``budget`` if it is an integer from 2 to ``space``.

    Raises:
        InputError: otherwise.
    """
    if isinstance(budget, bool) or not isinstance(budget, int):
        raise InputError(source, "budget", f"expected an integer, got {budget!r}")
    if not 2 <= budget <= space:
        raise InputError(source, "budget", f"must be from 2 to {space:,} (the space), got {budget:,}")
    return budget


class _Budgeted:
    def __init__(self, budget: int, space: int, noise: float, seed: int) -> None:
        if not (math.isfinite(noise) and 0.0 <= noise < 1.0):
            raise InputError("oracle", "noise", f"relative sigma must be in [0, 1), got {noise!r}")
        self.budget = check_budget(budget, space, "oracle")
        self.noise = noise
        self.used = 0
        self._rng = np.random.default_rng(seed)

    @property
    def remaining(self) -> int:
        """Queries left in the budget."""
        return self.budget - self.used

    def _spend(self, n: int) -> None:
        if n > self.remaining:
            raise BudgetExhausted(self.budget, self.used, n)
        self.used += n

    def _noisy(self, values: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if self.noise == 0.0:
            return values
        return values * (1.0 + self.noise * self._rng.standard_normal(values.shape))


class ModelOracle(_Budgeted):
    """Measures configurations of a hidden model pair: power (W) and speed (m/s).

    Args:
        power: the true power model (its options name the space, ``2 ** len(options)`` configurations).
        speed: the true speed model, over the same options.
        budget: the most configurations it will measure, 2 to the size of the space.
        noise: relative standard deviation of the measurement noise (0 for exact answers).
        seed: seeds the noise.
    """

    def __init__(
        self,
        power: Predictor,
        speed: Predictor,
        budget: int,
        noise: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.options = predictor_options(power)
        if predictor_options(speed) != self.options:
            raise InputError("oracle", "speed-model", "the speed model is over different options from the power model")
        self.n_options = len(self.options)
        super().__init__(budget, 2**self.n_options, noise, seed)
        self._power = power
        self._speed = speed

    def measure(self, configs: npt.ArrayLike) -> dict[str, npt.NDArray[np.float64]]:
        """Return the measured ``power`` and ``speed`` of each configuration id; each one costs a query.

        Raises:
            BudgetExhausted: when the configurations do not fit in what is left of the budget.
            InputError: when an id is outside the space.
        """
        ids = np.asarray(configs, dtype=np.int64).reshape(-1)
        if ids.size and (ids.min() < 0 or ids.max() >= 2**self.n_options):
            raise InputError("oracle", "config", f"ids must be 0 to {2**self.n_options - 1}")
        self._spend(int(ids.size))
        return {"power": self._noisy(self._power.predict(ids)), "speed": self._noisy(self._speed.predict(ids))}


@dataclass(frozen=True, slots=True)
class PerfTable:
    """A table of measured configurations: option names, one id per configuration, and the measured value.

    ``configs`` are sorted and distinct (repeats averaged into ``values``); ``rows`` is each line's configuration id
    in the file's order, repeats included, for whoever needs the file as it was written (a published sample of rows).
    """

    source: str
    options: tuple[str, ...]
    configs: npt.NDArray[np.int64]
    values: npt.NDArray[np.float64]
    rows: npt.NDArray[np.int64]


def load_table(path: str | Path) -> PerfTable:
    """Read a CSV of 0/1 option columns and a last column of measurements (``PERF`` in perf_datasets).

    Rows that repeat a configuration are averaged.

    Raises:
        InputError: naming the row and column of the first bad cell.
    """
    path = Path(path)
    rows = read_rows(path)
    if len(rows) < 3:
        raise InputError(str(path), "", "expected a header and at least two rows")
    header = [h.strip() for h in rows[0]]
    options = tuple(header[:-1])
    if not options or len(options) > 62:
        raise InputError(str(path), "line 1", "expected 1 to 62 option columns before the measurement column")
    if len(set(options)) != len(options):
        raise InputError(str(path), "line 1", "option names repeat")
    ids = np.zeros(len(rows) - 1, dtype=np.int64)
    vals = np.zeros(len(rows) - 1, dtype=np.float64)
    for r, row in enumerate(rows[1:]):
        line = r + 2
        if len(row) != len(header):
            raise InputError(str(path), f"line {line}", f"expected {len(header)} cells, got {len(row)}")
        config = 0
        for i, raw in enumerate(row[:-1]):
            cell = raw.strip()
            if cell not in {"0", "1", "0.0", "1.0"}:
                raise InputError(str(path), f"line {line} column {i + 1}", f"expected 0 or 1, got {cell!r}")
            if cell.startswith("1"):
                config |= 1 << i
        try:
            value = float(row[-1])
        except ValueError:
            raise InputError(
                str(path), f"line {line} column {len(header)}", f"expected a number, got {row[-1]!r}"
            ) from None
        if not math.isfinite(value):
            raise InputError(str(path), f"line {line} column {len(header)}", "measurement is not finite")
        ids[r] = config
        vals[r] = value
    unique, inverse = np.unique(ids, return_inverse=True)
    sums = np.bincount(inverse, weights=vals)
    counts = np.bincount(inverse)
    return PerfTable(str(path), options, unique.astype(np.int64), sums / counts, ids)


class TableOracle(_Budgeted):
    """Measures configurations by looking them up in a :class:`PerfTable`; the space is the table's rows.

    Args:
        table: the measured configurations.
        budget: the most rows it will return, 2 to the number of rows.
        noise: relative standard deviation of added noise (0 for the table's values).
        seed: seeds the noise.
    """

    def __init__(self, table: PerfTable, budget: int, noise: float = 0.0, seed: int = 0) -> None:
        super().__init__(budget, len(table.configs), noise, seed)
        self.table = table
        self._row: Mapping[int, int] = {int(c): k for k, c in enumerate(table.configs)}

    def measure(self, configs: npt.ArrayLike) -> dict[str, npt.NDArray[np.float64]]:
        """Return the measured ``perf`` of each configuration id; each one costs a query.

        Raises:
            BudgetExhausted: when the configurations do not fit in what is left of the budget.
            InputError: when a configuration is not in the table.
        """
        ids = np.asarray(configs, dtype=np.int64).reshape(-1)
        rows = []
        for c in ids:
            if int(c) not in self._row:
                raise InputError(self.table.source, "config", f"configuration {int(c)} was not measured")
            rows.append(self._row[int(c)])
        self._spend(int(ids.size))
        return {"perf": self._noisy(self.table.values[np.asarray(rows, dtype=np.int64)])}
