"""One BLAS thread while learning: the matrices are small, and threads only add contention and jitter."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

__all__ = ["single_threaded"]


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Limit numpy's BLAS (and OpenMP) to one thread inside the block.

    Only libraries already loaded are limited: one a lazy import loads inside the block (scipy and scikit-learn
    ship their own OpenBLAS and OpenMP) keeps its default threads. Import what the block uses before entering it.
    """
    import threadpoolctl  # type: ignore[import-untyped]  # ships no type information

    limiter: Any = threadpoolctl.threadpool_limits(limits=1)
    try:
        yield
    finally:
        limiter.restore_original_limits()
