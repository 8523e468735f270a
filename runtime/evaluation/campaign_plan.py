"""Which pairs a campaign runs, and where their results go: the tests of a spec directory, ``--levels``, the results
directory's manifest and the (test, level) pairs left to run.

The client side of ``arcus harness run`` (:mod:`arcus.runtime.evaluation.campaign`) reads the specs and plans here,
before any worker starts; a :class:`Pair` carries its spec's bytes to whichever worker runs it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.level_list import parse_level_list
from arcus.runtime.evaluation.results import LEVELS, MANIFEST, CampaignManifest

__all__ = ["Pair", "Test", "discover", "open_results", "parse_levels", "plan_campaign", "split_spec_name"]

_SPEC_LEVELS = ("a", "b", "c", "d")


@dataclass(frozen=True)
class Test:
    """One test: its spec files by level (RoboTest writes one per level; one file serves every level)."""

    id: str
    files: dict[str, Path]  # spec level ("a".."d", or "" for a file without a level suffix) -> path

    def file_for(self, level: str) -> Path:
        """The spec file to run ``level`` from: the one of that level, else c's for o, else the first."""
        wanted = "c" if level == "o" else level
        if wanted in self.files:
            return self.files[wanted]
        return self.files[sorted(self.files)[0]]

    def digest(self) -> str:
        """sha256 over the test's files (names and bytes): what a campaign's manifest pins."""
        h = hashlib.sha256()
        for key in sorted(self.files):
            h.update(self.files[key].name.encode() + b"\0" + self.files[key].read_bytes() + b"\0")
        return h.hexdigest()


@dataclass(frozen=True)
class Pair:
    """One run to do."""

    test: str
    level: str
    spec_name: str
    spec_bytes: bytes


def split_spec_name(path: Path) -> tuple[str, str]:
    """Split a spec file's stem into the test id and its level (``""`` when it names none).

    The level is a suffix in the generator's names (``B100_..._T2_c``) and a prefix in RoboTest's own
    (``c_M71_B100_1T_EasyP``).
    """
    stem = path.stem
    head, sep, tail = stem.rpartition("_")
    if sep and tail in _SPEC_LEVELS and head:
        return head, tail
    first, sep, rest = stem.partition("_")
    if sep and first in _SPEC_LEVELS and rest:
        return rest, first
    return stem, ""


def discover(specs: Path) -> list[Test]:
    """Return the tests of a directory of spec files (``*.json``), or of one file.

    Raises:
        InputError: when the path does not exist or holds no spec file.
    """
    if specs.is_file():
        files = [specs]
    elif specs.is_dir():
        files = sorted(p for p in specs.iterdir() if p.suffix == ".json" and p.is_file())
    else:
        raise InputError(str(specs), "", "no such file or directory")
    if not files:
        raise InputError(str(specs), "", "no spec files (*.json) in it")
    grouped: dict[str, dict[str, Path]] = {}
    for path in files:
        tid, level = split_spec_name(path)
        grouped.setdefault(tid, {})[level] = path
    return [Test(tid, grouped[tid]) for tid in sorted(grouped)]


def parse_levels(text: str) -> list[str]:
    """Parse ``--levels``.

    Raises:
        InputError: naming a level that is not one of a, b, c, d, o.
    """
    return parse_level_list(text, LEVELS)


def open_results(out: Path, tests: Sequence[Test], seed: int, settings_json: str = "{}") -> CampaignManifest:
    """Create the results directory, or check that it holds this campaign's results.

    Raises:
        InputError: when ``out`` holds another campaign's results (other specs, seed, settings or format).
    """
    from arcus.runtime.cli.main import version
    from arcus.runtime.settings import ArcusSettings

    canonical = ArcusSettings.model_validate_json(settings_json).model_dump_json()  # defaults spelled out
    settings = hashlib.sha256(canonical.encode()).hexdigest()
    manifest = CampaignManifest(
        specs={t.id: t.digest() for t in tests}, seed=seed, settings=settings, arcus_version=version()
    )
    path = out / MANIFEST
    if path.exists():
        try:
            held = CampaignManifest.model_validate_json(path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise InputError(str(path), "", f"not a campaign manifest: {exc}") from None
        if held.format != manifest.format:
            why = f"results of format {held.format}; this Arcus writes {manifest.format}"
            raise InputError(str(out), MANIFEST, why)
        if held.seed != seed:
            raise InputError(str(out), MANIFEST, f"another campaign's results: its seed is {held.seed}, not {seed}")
        if held.settings != settings:
            raise InputError(str(out), MANIFEST, "another campaign's results: its runs used other settings")
        changed = sorted(
            set(held.specs) ^ set(manifest.specs) | {t for t in held.specs if manifest.specs.get(t) != held.specs[t]}
        )
        if changed:
            shown = ", ".join(changed[:3]) + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
            raise InputError(str(out), MANIFEST, f"another campaign's results: its specs differ ({shown})")
        return held
    if out.exists() and any(out.iterdir()):
        raise InputError(str(out), "", "not empty and not a campaign's results directory (no campaign.json)")
    (out / "recordings").mkdir(parents=True, exist_ok=True)
    path.write_text(manifest.model_dump_json(indent=2) + "\n", encoding="utf-8")
    return manifest


def plan_campaign(tests: Sequence[Test], levels: Sequence[str], done: set[tuple[str, str]]) -> list[Pair]:
    """Every (test, level) pair not in ``done``, tests in name order, levels in the order given."""
    pairs = []
    for t in tests:
        for level in levels:
            if (t.id, level) in done:
                continue
            path = t.file_for(level)
            pairs.append(Pair(t.id, level, path.name, path.read_bytes()))
    return pairs
