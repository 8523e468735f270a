"""What each evaluation level gives the runtime: in c and d, the front learned under the spec's budget.

CP1 semantics: the spec's ``power-model`` is the hidden truth and its ``discharge-budget`` the number of
configurations the learner may measure. The true speed model is Arcus's shipped synthetic model of the same
number (CP1's own speeds were random and unrelated to the options). The learner is the default one.
"""

from __future__ import annotations

from dataclasses import dataclass

from arcus.runtime.domain import cp1
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.errors import InputError
from arcus.runtime.messages import FrontEntry, LearningState
from arcus.runtime.planning.replanner import front_entries

__all__ = [
    "LevelInputs",
    "Truth",
    "learn_offline",
    "learned_front",
    "learning_key",
    "level_inputs",
    "true_front",
    "truth_of",
]

#: The fewest measurements a learner can work with (all-off and all-on).
MIN_BUDGET = 2


@dataclass(frozen=True)
class Truth:
    """The hidden models the robot's world follows."""

    power: PolynomialModel
    speed: PolynomialModel


def truth_of(spec: MissionSpec, source: str = "spec") -> Truth:
    """Return the spec's true power model and the speed model that goes with it."""
    from arcus.runtime.learning.generate import shipped_speed_model

    try:
        power = cp1.power_model(spec.power_model, source)
    except InputError as exc:
        if exc.source == source:  # already names the spec and its field
            raise
        raise InputError(source, "power-model", f"{spec.power_model!r}: {exc}") from None
    number = spec.power_model if isinstance(spec.power_model, int) else 0
    return Truth(power, shipped_speed_model(number % cp1.N_POWER_MODELS))


@dataclass(frozen=True)
class LevelInputs:
    """What a mission at the spec's level is given: the truth the robot follows, the front (c, d), the offline
    measurements to re-learn from (d only)."""

    truth: Truth
    front: list[FrontEntry]
    learning: LearningState | None


def level_inputs(spec: MissionSpec, seed: int, source: str = "spec", *, oracle: bool = False) -> LevelInputs:
    """The truth of ``spec``; in levels c and d the front learned under its budget, and in d the measurements.

    With ``oracle`` (the campaign's level ``o``, run as level c) the front is the true one: what perfect learning
    would give, so a campaign can tell what learning costs a mission.
    """
    truth = truth_of(spec, source)
    if oracle:
        return LevelInputs(truth, true_front(truth), None)
    if spec.level not in ("c", "d"):
        return LevelInputs(truth, [], None)
    front, learning = learn_offline(truth, spec.discharge_budget, seed)
    return LevelInputs(truth, front, learning if spec.level == "d" else None)


def learning_key(spec: MissionSpec, seed: int, source: str = "spec", *, oracle: bool = False) -> str:
    """What :func:`level_inputs` learns for ``spec``, as a content key: runs with the same key are given the same front
    (and level d the same measurements), so a campaign learns each key once. ``""`` when the level learns nothing.

    The key is a sha256 over what the result is a function of: the true power and speed models (their JSON), the
    budget, the seed and the learner, or for level o (``oracle``) the true models alone. Levels c and d of a test, and
    tests that share a model, budget and seed, share one key.

    Raises:
        InputError: as :func:`truth_of` does.
    """
    import hashlib
    import json

    from arcus.runtime.learning import DEFAULT_LEARNER

    if not oracle and spec.level not in ("c", "d"):
        return ""
    truth = truth_of(spec, source)
    content: dict[str, object] = {"power": truth.power.to_json(), "speed": truth.speed.to_json()}
    if oracle:
        content["front"] = "true"
    else:
        content |= {"budget": spec.discharge_budget, "seed": seed, "learner": DEFAULT_LEARNER}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def learned_front(truth: Truth, budget: int, seed: int) -> list[FrontEntry]:
    """Learn power and speed with ``budget`` measurements and return the exact Pareto front of what was learned."""
    return learn_offline(truth, budget, seed)[0]


def true_front(truth: Truth) -> list[FrontEntry]:
    """Return the exact Pareto front of the true power and speed models."""
    from arcus.runtime.learning import pareto_front

    front = pareto_front(truth.power, truth.speed)
    return list(front_entries(front.configs.tolist(), front.power.tolist(), front.speed.tolist()))


def learn_offline(truth: Truth, budget: int, seed: int) -> tuple[list[FrontEntry], LearningState]:
    """Learn as :func:`learned_front` does; also return what level d needs to re-learn online."""
    from arcus.runtime.learning import DEFAULT_LEARNER, ModelOracle, learn, pareto_front
    from arcus.runtime.learning.predictor import predictor_to_json

    oracle = ModelOracle(truth.power, truth.speed, max(MIN_BUDGET, budget), seed=seed)
    result = learn(oracle, DEFAULT_LEARNER, seed=seed)
    front = pareto_front(result.models["power"], result.models["speed"])
    entries = list(front_entries(front.configs.tolist(), front.power.tolist(), front.speed.tolist()))
    state = LearningState(
        learner=result.learner,
        seed=seed,
        options=list(truth.power.options),
        configs=[int(c) for c in result.configs.tolist()],
        power_w=[float(p) for p in result.measured["power"].tolist()],
        speed_model=predictor_to_json(result.models["speed"]),
    )
    return entries, state
