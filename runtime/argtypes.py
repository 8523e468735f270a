"""Argument types for the ``arcus`` parser: numbers that must be finite, ports that must be ports.

``float("nan")`` and ``float("inf")`` parse, and a NaN slips past every ``x < 0`` check; given to a child process
as JSON it becomes ``null`` and kills it at start-up (issue 22, finding 6). These refuse them at the parser: a usage
line and exit 2, before anything starts.
"""

from __future__ import annotations

import argparse
import math

__all__ = ["finite_float", "port_number"]


def finite_float(text: str) -> float:
    """A finite number (``nan``, ``inf``, ``-inf`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def port_number(text: str) -> int:
    """A TCP port, 1 to 65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is not a port number (1 to 65535)")
    return value
