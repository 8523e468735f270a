"""Performance-influence models: a polynomial over binary options, read from CP1 text or Arcus JSON.

CP1's power models are one line of text, ``7.96 * o0 + ... + 7.08 * o15 * o6``: a sum of terms, each a coefficient
times one or more options ``oI`` (repeated terms add). Arcus's JSON form names the options::

    {"options": ["localization", ...], "intercept": 0.0,
     "terms": [{"options": ["kinect", "laser"], "coef": 3.5}, ...]}

Both read into one :class:`PolynomialModel`, and learned models use the same JSON, so one evaluator serves the
ground truth, the learner's output and the simulator's battery.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from arcus.runtime.domain.options import CP1_OPTIONS
from arcus.runtime.errors import InputError

__all__ = ["PolynomialModel", "Term", "load_model", "parse_cp1_model"]

_OPTION = re.compile(r"o(\d+)\Z")


@dataclass(frozen=True, slots=True)
class Term:
    """One monomial: ``coef`` times the product of the options at ``indices`` (bit positions)."""

    indices: tuple[int, ...]
    coef: float


@dataclass(frozen=True, slots=True)
class PolynomialModel:
    """A polynomial over binary options; evaluates one configuration id or a numpy array of them."""

    options: tuple[str, ...]
    intercept: float
    terms: tuple[Term, ...]

    def predict(self, configs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the model's value for each configuration id (bitmask over ``options``)."""
        ids = np.asarray(configs, dtype=np.int64)
        out = np.full(ids.shape, self.intercept, dtype=np.float64)
        for term in self.terms:
            mask = 0
            for i in term.indices:
                mask |= 1 << i
            out += term.coef * ((ids & mask) == mask)
        return out

    def value(self, config: int) -> float:
        """Return the model's value for one configuration id."""
        total = self.intercept
        for term in self.terms:
            if all(config >> i & 1 for i in term.indices):
                total += term.coef
        return total

    def to_json(self) -> dict[str, object]:
        """Return the model in Arcus's JSON form."""
        return {
            "options": list(self.options),
            "intercept": self.intercept,
            "terms": [{"options": [self.options[i] for i in t.indices], "coef": t.coef} for t in self.terms],
        }

    @classmethod
    def from_json(cls, data: object, source: str = "model") -> PolynomialModel:
        """Read Arcus's JSON form, naming the field that is wrong.

        Raises:
            InputError: on a missing field, an unknown option or a non-finite coefficient.
        """
        if not isinstance(data, dict):
            raise InputError(source, "", "expected a JSON object with options, intercept and terms")
        options = data.get("options")
        if not isinstance(options, list) or not options or not all(isinstance(o, str) for o in options):
            raise InputError(source, "options", "expected a non-empty list of option names")
        if len(set(options)) != len(options):
            raise InputError(source, "options", "option names repeat")
        index = {name: i for i, name in enumerate(options)}
        intercept = _finite(data.get("intercept", 0.0), source, "intercept")
        raw_terms = data.get("terms")
        if not isinstance(raw_terms, list):
            raise InputError(source, "terms", "expected a list of {options, coef}")
        terms = []
        for k, raw in enumerate(raw_terms):
            field = f"terms[{k}]"
            if not isinstance(raw, dict) or set(raw) != {"options", "coef"}:
                raise InputError(source, field, "expected exactly the keys options and coef")
            names = raw["options"]
            if not isinstance(names, list) or not names:
                raise InputError(source, f"{field}.options", "expected a non-empty list of option names")
            for name in names:
                if name not in index:
                    raise InputError(source, f"{field}.options", f"unknown option {name!r}")
            terms.append(Term(tuple(sorted({index[n] for n in names})), _finite(raw["coef"], source, f"{field}.coef")))
        extra = set(data) - {"options", "intercept", "terms"}
        if extra:
            raise InputError(source, sorted(extra)[0], "unknown field")
        return cls(tuple(options), intercept, tuple(terms))


def _finite(value: object, source: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(source, field, f"expected a finite number, got {value!r}")
    return float(value)


def parse_cp1_model(text: str, source: str = "model", options: Sequence[str] = CP1_OPTIONS) -> PolynomialModel:
    """Parse CP1's text form, ``c * oI + c * oI * oJ + ...``.

    Raises:
        InputError: naming the column (1-based) of the first term that does not parse.
    """
    terms: list[Term] = []
    intercept = 0.0
    pos = 0
    for chunk in text.split("+"):
        column = pos + len(chunk) - len(chunk.lstrip()) + 1
        pos += len(chunk) + 1
        factors = [f.strip() for f in chunk.split("*")]
        if not factors[0]:
            raise InputError(source, f"column {column}", "empty term")
        try:
            coef = float(factors[0])
        except ValueError:
            raise InputError(source, f"column {column}", f"expected a coefficient, got {factors[0]!r}") from None
        if not math.isfinite(coef):
            raise InputError(source, f"column {column}", f"coefficient {factors[0]!r} is not finite")
        if len(factors) == 1:
            intercept += coef
            continue
        indices = []
        for factor in factors[1:]:
            match = _OPTION.match(factor)
            if not match or int(match.group(1)) >= len(options):
                raise InputError(source, f"column {column}", f"unknown option {factor!r}")
            indices.append(int(match.group(1)))
        terms.append(Term(tuple(sorted(set(indices))), coef))
    return PolynomialModel(tuple(options), intercept, tuple(terms))


def load_model(path: str | Path) -> PolynomialModel:
    """Load a model from a file: Arcus JSON if it parses as JSON, otherwise CP1 text.

    Raises:
        InputError: when the file is missing or does not parse.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc
    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise InputError(str(path), f"line {exc.lineno} column {exc.colno}", exc.msg) from exc
        return PolynomialModel.from_json(data, str(path))
    return parse_cp1_model(stripped, str(path))
