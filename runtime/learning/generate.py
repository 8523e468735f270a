"""Seeded synthetic ground truths: speed models (CP1 had none worth the name) and CP1-like power models.

CP1 gave each configuration a random speed unrelated to its options. Arcus's speed models are polynomials over
the same options: a few options that let the robot drive faster (better perception: three in four of them) or
slow it (heavy processing), and a few pairwise interactions, rescaled so the slowest configuration runs at
0.16-0.3 m/s and the fastest at 0.9-1.19 m/s (inside a realistic 0.15-1.2 m/s). Power models imitate CP1's: a
non-negative coefficient with two decimals on every option plus pairwise interactions, scaled so all-on draws
about 100 W; their class is the interaction count (easy 1-20 pairs, medium 21-60, hard 61-100).

Model ``k`` of a run depends only on the seed and ``k`` (``numpy.random.SeedSequence(seed).spawn``), so a
longer run extends a shorter one. ``runtime/data/speed_models/`` holds ``arcus models generate --kind speed
--count 100 --seed 1``; speed model ``N`` is paired with CP1 power model ``N``.
"""

from __future__ import annotations

import json
from importlib import resources
from itertools import combinations
from pathlib import Path

import numpy as np

from arcus.runtime.domain.options import CP1_OPTIONS
from arcus.runtime.domain.power import PolynomialModel, Term, load_model
from arcus.runtime.errors import InputError

__all__ = [
    "CLASSES",
    "N_SPEED_MODELS",
    "power_class",
    "shipped_speed_model",
    "speed_models_dir",
    "synthetic_power_model",
    "synthetic_speed_model",
    "write_models",
]

N_SPEED_MODELS = 100
CLASSES = {"easy": (1, 20), "medium": (21, 60), "hard": (61, 100)}
SPEED_RANGE = (0.15, 1.2)


def _rng(seed: int, k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(k + 1)[k])


def _range(model: PolynomialModel) -> tuple[float, float]:
    values = model.predict(np.arange(2 ** len(model.options), dtype=np.int64))
    return float(values.min()), float(values.max())


def synthetic_speed_model(seed: int, k: int, options: tuple[str, ...] = CP1_OPTIONS) -> PolynomialModel:
    """Return speed model ``k`` of ``seed``: 3-6 influential options, 1-4 pairs, speeds in 0.15-1.2 m/s."""
    rng = _rng(seed, k)
    n = len(options)
    if n > 24:
        raise InputError("generate", "options", "speed models are generated over at most 24 options")
    mains = rng.choice(n, size=int(rng.integers(3, 7)), replace=False)
    terms: dict[tuple[int, ...], float] = {}
    for i in mains.tolist():
        sign = 1.0 if rng.random() < 0.75 else -1.0
        terms[(i,)] = sign * float(rng.uniform(0.05, 0.3))
    pairs = list(combinations(sorted(mains.tolist()), 2))
    for _ in range(int(rng.integers(1, 5))):
        if rng.random() < 0.6 and pairs:
            pair = pairs[int(rng.integers(len(pairs)))]
        else:
            pair = tuple(sorted(rng.choice(n, size=2, replace=False).tolist()))
        terms[pair] = terms.get(pair, 0.0) + float(rng.uniform(-0.15, 0.15))
    raw = PolynomialModel(options, 1.0, tuple(Term(t, c) for t, c in sorted(terms.items())))
    lo_now, hi_now = _range(raw)
    lo, hi = float(rng.uniform(0.16, 0.3)), float(rng.uniform(0.9, 1.19))
    scale = (hi - lo) / (hi_now - lo_now)
    intercept = round(lo + (raw.intercept - lo_now) * scale, 4)
    scaled = tuple(Term(t.indices, round(t.coef * scale, 4)) for t in raw.terms)
    return PolynomialModel(options, intercept, tuple(t for t in scaled if t.coef != 0.0))


def synthetic_power_model(
    seed: int, k: int, difficulty: str, options: tuple[str, ...] = CP1_OPTIONS
) -> PolynomialModel:
    """Return a CP1-like power model: every option, a class-sized number of pairs, all-on at about 100 W."""
    if difficulty not in CLASSES:
        raise InputError("generate", "difficulty", f"expected one of {sorted(CLASSES)}, got {difficulty!r}")
    rng = _rng(seed, k)
    n = len(options)
    lo, hi = CLASSES[difficulty]
    levels = np.arange(0.0, 5.01, 0.5)
    terms: dict[tuple[int, ...], float] = {(i,): float(rng.choice(levels)) for i in range(n)}
    for _ in range(int(rng.integers(lo, hi + 1))):
        pair = tuple(sorted(rng.choice(n, size=2, replace=False).tolist()))
        terms[pair] = terms.get(pair, 0.0) + float(rng.choice(levels[1:]))
    total = sum(terms.values())
    scale = 100.0 / total if total > 0 else 1.0
    return PolynomialModel(options, 0.0, tuple(Term(t, round(c * scale, 2)) for t, c in sorted(terms.items())))


def power_class(model: PolynomialModel) -> str:
    """Return the synthetic class of a power model by its number of distinct interaction terms."""
    pairs = len({t.indices for t in model.terms if len(t.indices) > 1})
    for name, (_, hi) in CLASSES.items():
        if pairs <= hi:
            return name
    return "hard"


def speed_models_dir() -> Path:
    """Return the folder of shipped speed models."""
    return Path(str(resources.files("arcus.runtime") / "data" / "speed_models"))


def shipped_speed_model(number: int) -> PolynomialModel:
    """Return shipped speed model ``number`` (0-99), the partner of CP1 power model ``number``.

    Raises:
        InputError: when the number is out of range.
    """
    if not 0 <= number < N_SPEED_MODELS:
        raise InputError("learn", "speed-model", f"Arcus ships speed models 0-{N_SPEED_MODELS - 1}, not {number}")
    return load_model(speed_models_dir() / f"speed_model{number}.json")


def write_models(out: Path, count: int, seed: int, kind: str = "both") -> dict[str, list[int]]:
    """Write ``count`` synthetic models of ``kind`` (power, speed or both) and an ``index.json`` into ``out``.

    Power model ``k`` is easy, medium or hard in turn (``k % 3``). Returns the index: class to model numbers.

    Raises:
        InputError: on a bad count or kind.
    """
    if count < 1:
        raise InputError("generate", "count", f"expected at least 1, got {count}")
    if kind not in {"power", "speed", "both"}:
        raise InputError("generate", "kind", f"expected power, speed or both, got {kind!r}")
    out.mkdir(parents=True, exist_ok=True)
    index: dict[str, list[int]] = {name: [] for name in CLASSES}
    names = list(CLASSES)
    for k in range(count):
        if kind in {"power", "both"}:
            difficulty = names[k % 3]
            model = synthetic_power_model(seed, k, difficulty)
            index[difficulty].append(k)
            (out / f"power_model{k}.json").write_text(json.dumps(model.to_json(), indent=1) + "\n")
        if kind in {"speed", "both"}:
            speed = synthetic_speed_model(seed + 1_000_003, k)
            (out / f"speed_model{k}.json").write_text(json.dumps(speed.to_json(), indent=1) + "\n")
    body: dict[str, object] = {"seed": seed, "count": count, "kind": kind}
    if kind != "speed":
        body.update(index)
    (out / "index.json").write_text(json.dumps(body, indent=1) + "\n")
    return index
