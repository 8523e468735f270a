"""The terminal's verbosity (``-v`` and ``-q``) and colour (``--color``/``--no-color``, ``NO_COLOR``), apart from
:mod:`arcus.runtime.logs` so that setting them imports nothing.

``arcus`` sets them before a command runs; :func:`arcus.runtime.logs.configure_logging` and every rich console read them
when they are made. Commands that never log (``arcus learn``, ``pareto``, ``predict``) so never import structlog
and rich.
"""

from __future__ import annotations

import os
from typing import Any, TextIO

__all__ = ["console_kwargs", "set_color", "set_verbosity", "use_color", "verbosity"]

_level = [0]
_color: list[bool | None] = [None]


def set_verbosity(level: int) -> None:
    """Move the terminal's level from each command's default: +1 per ``-v`` (info, then debug), -1 per ``-q``."""
    _level[0] = level


def verbosity() -> int:
    """The verbosity last set (0 when none was)."""
    return _level[0]


def set_color(color: bool | None) -> None:
    """``--color`` (True), ``--no-color`` (False) or neither (None: colour on a terminal unless ``NO_COLOR``)."""
    _color[0] = color


def use_color(stream: TextIO) -> bool:
    """Whether to colour what goes to ``stream``: as set by the flags, else off when ``NO_COLOR`` is set and not
    empty (no-color.org), else on a terminal only."""
    if _color[0] is not None:
        return _color[0]
    if os.environ.get("NO_COLOR"):
        return False
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def console_kwargs() -> dict[str, Any]:
    """Arguments for a rich ``Console`` that honour the flags (rich reads ``NO_COLOR`` itself)."""
    if _color[0] is None:
        return {}
    return {"no_color": not _color[0], "force_terminal": True} if _color[0] else {"no_color": True}
