"""Reading CSV inputs: the configurations to predict (a ``config`` id column or one 0/1 column per option), and
the rows of any CSV file with the one-line error every reader gives (:func:`read_rows`)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from arcus.runtime.errors import InputError

__all__ = ["read_configs", "read_rows"]


def read_rows(path: Path) -> list[list[str]]:
    """Return the rows of the CSV file at ``path``, each a list of its cells.

    Raises:
        InputError: naming the file when it cannot be read.
    """
    try:
        with path.open(newline="") as f:
            return list(csv.reader(f))
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc


def read_configs(path: str | Path, options: Sequence[str]) -> npt.NDArray[np.int64]:
    """Return the configuration ids of a CSV's rows.

    The header names either a ``config`` column (integer ids) or every option of ``options`` (0/1 cells, other
    columns such as ``PERF`` ignored).

    Raises:
        InputError: naming the line and column of the first bad cell, or the missing options.
    """
    path = Path(path)
    rows = read_rows(path)
    if not rows:
        raise InputError(str(path), "", "empty file; expected a header row")
    header = [h.strip() for h in rows[0]]
    space = 2 ** len(options)
    ids: list[int] = []
    if "config" in header:
        col = header.index("config")
        for r, row in enumerate(rows[1:], start=2):
            try:
                value = int(row[col])
            except (ValueError, IndexError):
                raise InputError(str(path), f"line {r} column {col + 1}", "expected an integer id") from None
            if not 0 <= value < space:
                raise InputError(str(path), f"line {r} column {col + 1}", f"id {value} outside 0..{space - 1}")
            ids.append(value)
        return np.asarray(ids, dtype=np.int64)
    missing = [o for o in options if o not in header]
    if missing:
        raise InputError(
            str(path), "line 1", f"expected a config column or a column per option; missing {', '.join(missing[:3])}"
        )
    cols = [header.index(o) for o in options]
    for r, row in enumerate(rows[1:], start=2):
        config = 0
        for i, c in enumerate(cols):
            cell = row[c].strip() if c < len(row) else ""
            if cell not in {"0", "1"}:
                raise InputError(str(path), f"line {r} column {c + 1}", f"expected 0 or 1, got {cell!r}")
            config |= int(cell) << i
        ids.append(config)
    return np.asarray(ids, dtype=np.int64)
