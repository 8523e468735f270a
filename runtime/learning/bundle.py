"""The learned-model bundle file that ``arcus learn`` writes, and one reader for every model file.

A bundle is ``{"kind": "arcus-learned", "learner": ..., "models": {"power": M, "speed": M}}`` (``meta`` fields such
as the learner beside ``models``), each ``M`` a model's JSON form (:mod:`arcus.runtime.learning.predictor`).
:func:`load_predictor` reads one model from a bundle, a model JSON file or a CP1 text model.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from arcus.runtime.domain.jsonfile import read_json
from arcus.runtime.domain.power import load_model
from arcus.runtime.errors import InputError
from arcus.runtime.learning.predictor import Model, Predictor, predictor_from_json, predictor_to_json

__all__ = ["BUNDLE_KIND", "load_bundle", "load_predictor", "write_bundle"]

BUNDLE_KIND = "arcus-learned"


def load_bundle(path: str | Path) -> dict[str, Model]:
    """Load every model of a learned bundle, by target name (``power``, ``speed`` or ``perf``).

    Raises:
        InputError: when the file is not a bundle or a model in it does not parse.
    """
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or data.get("kind") != BUNDLE_KIND:
        raise InputError(str(path), "kind", f"expected a learned-model bundle ({BUNDLE_KIND!r})")
    models = data.get("models")
    if not isinstance(models, dict) or not models:
        raise InputError(str(path), "models", "expected an object of target name to model")
    return {str(k): predictor_from_json(v, f"{path}: models.{k}") for k, v in models.items()}


def load_predictor(path: str | Path, target: str | None = None) -> Model:
    """Load one model from a bundle (choosing ``target``), a model JSON file, or a CP1 text model.

    Raises:
        InputError: when the file does not parse or the bundle lacks ``target``.
    """
    path = Path(path)
    try:
        head = path.read_text().lstrip()[:1]
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read: {exc.strerror}") from exc
    if head != "{":
        return load_model(path)
    data = read_json(path)
    if isinstance(data, dict) and data.get("kind") == BUNDLE_KIND:
        models = load_bundle(path)
        if target is None:
            if len(models) != 1:
                raise InputError(str(path), "models", f"holds {sorted(models)}; choose one with --target")
            return next(iter(models.values()))
        if target not in models:
            raise InputError(str(path), "models", f"has no {target!r} model (it has {sorted(models)})")
        return models[target]
    return predictor_from_json(data, str(path))


def write_bundle(path: str | Path, models: Mapping[str, Predictor], meta: Mapping[str, object] | None = None) -> None:
    """Write a learned bundle: ``meta`` fields, then every model in its JSON form."""
    body: dict[str, object] = {"kind": BUNDLE_KIND, **(meta or {})}
    body["models"] = {name: predictor_to_json(m) for name, m in models.items()}
    Path(path).write_text(json.dumps(body, indent=1) + "\n")
