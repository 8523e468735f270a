"""Argument types for the ``arcus`` parser: numbers that must be finite, ports that must be ports.

``float("nan")`` and ``float("inf")`` parse, and a NaN slips past every ``x < 0`` check; given to a child process
as JSON it becomes ``null`` and kills it at start-up (issue 22, finding 6). These refuse them at the parser: a usage
line and exit 2, before anything starts.
"""

from __future__ import annotations

import argparse
import math

__all__ = ["finite_float", "tcp_port"]


def finite_float(text: str) -> float:
    """A finite number (``nan``, ``inf``, ``-inf`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def tcp_port(text: str) -> int:
    """A TCP port, 0 (any free one) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port (0 to 65535)") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a TCP port (0 to 65535)")
    return port
