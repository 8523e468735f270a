"""The fields every model's JSON form shares: the option names and finite numbers, each with its one-line error."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from arcus.runtime.errors import InputError

__all__ = ["read_finite", "read_options"]


def read_options(data: Mapping[str, object], source: str) -> tuple[str, ...]:
    """Return the form's ``options``: a non-empty list of option names.

    Raises:
        InputError: when it is missing or not such a list.
    """
    options = data.get("options")
    if not isinstance(options, list) or not options or not all(isinstance(o, str) for o in options):
        raise InputError(source, "options", "expected a non-empty list of option names")
    return tuple(options)


def read_finite(value: object, source: str, field: str) -> float:
    """Return ``value`` as a float.

    Raises:
        InputError: naming ``field`` when it is no finite number (a bool is none).
    """
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise InputError(source, field, f"expected a finite number, got {value!r}")
    return float(value)
