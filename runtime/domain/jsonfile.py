"""Reading a JSON input file, with the one-line error every loader gives."""

from __future__ import annotations

import json
from pathlib import Path

from arcus.runtime.errors import InputError

__all__ = ["read_json"]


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
