"""``--levels`` as ``arcus harness run`` and ``arcus harness generate`` take it: a comma-separated list of levels.

Each command names the levels it knows (a campaign runs a-d and o, the generator writes files for a-d); the list
keeps the order given, without repeats. Light on purpose: the generator's module imports it at ``arcus --help``.
"""

from __future__ import annotations

from collections.abc import Sequence

from arcus.runtime.errors import InputError

__all__ = ["parse_level_list"]


def parse_level_list(text: str, known: Sequence[str]) -> list[str]:
    """The levels of ``text`` (comma-separated), in the order given, each once.

    Raises:
        InputError: naming the first level that is not in ``known``, or when ``text`` names none.
    """
    levels = [x.strip() for x in text.split(",") if x.strip()]
    for level in levels:
        if level not in known:
            raise InputError("arguments", "--levels", f"unknown level {level!r}; expected some of {', '.join(known)}")
    if not levels:
        raise InputError("arguments", "--levels", "no level given")
    return list(dict.fromkeys(levels))
