"""Reading a JSON input file, with the one-line error every loader gives, and parsing it as the file it names."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from arcus.runtime.errors import InputError

__all__ = ["load_json", "read_json"]

_T = TypeVar("_T")


def read_json(path: str | Path) -> object:
    """Return the parsed contents of ``path``.

    Raises:
        InputError: naming the file, and the line and column where it does not parse.
    """
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"line {exc.lineno} column {exc.colno}", exc.msg) from exc


def load_json(path: str | Path, parse: Callable[[object, str], _T]) -> _T:
    """Return ``parse(data, source)`` of the JSON file at ``path``, with the file's name as the source.

    Raises:
        InputError: when the file cannot be read or parsed (see :func:`read_json`), or whatever ``parse`` raises.
    """
    path = Path(path)
    return parse(read_json(path), str(path))
