"""The terminal's verbosity (``-v`` and ``-q``), apart from :mod:`runtime.logs` so that setting it imports nothing.

``arcus`` sets it before a command runs; :func:`runtime.logs.configure_logging` reads it when a command configures
its logs. Commands that never log (``arcus learn``, ``pareto``, ``predict``) so never import structlog and rich.
"""

from __future__ import annotations

__all__ = ["set_verbosity", "verbosity"]

_level = [0]


def set_verbosity(level: int) -> None:
    """Move the terminal's level from each command's default: +1 per ``-v`` (info, then debug), -1 per ``-q``."""
    _level[0] = level


def verbosity() -> int:
    """The verbosity last set (0 when none was)."""
    return _level[0]
