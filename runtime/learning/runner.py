"""One learning run: choose configurations within the budget, measure them through the oracle, fit each target."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from arcus.runtime.learning.learners import DEFAULT_LEARNER, Learner, learner
from arcus.runtime.learning.oracle import ModelOracle, TableOracle
from arcus.runtime.learning.pareto import pareto_front
from arcus.runtime.learning.predictor import Predictor
from arcus.runtime.learning.sampling import sample
from arcus.runtime.learning.threads import single_threaded

__all__ = ["FRONT_MIN_BUDGET", "IOPTIMAL_FROM", "LearnResult", "design_sampler", "front_schedule", "learn"]

#: Budgets from this size up keep a share of the queries for the learned front (learners with ``front_share``).
FRONT_MIN_BUDGET = 8
#: Below :data:`ONE_ROUND_FROM`, the share of the budget spent on the learned front, in rounds of :data:`FRONT_ROUND`.
SMALL_FRONT_SHARE = 0.3
#: Front configurations measured per round below :data:`ONE_ROUND_FROM`.
FRONT_ROUND = 2
#: Budgets from this size up spend the learner's own ``front_share`` in one round (one refit: ``arcus learn``'s
#: second at budget 100).
ONE_ROUND_FROM = 100
#: From this budget up to :data:`ONE_ROUND_FROM`, the default learner (``shrunk``) measures its design by
#: ``ioptimal`` (the third pass on issue 16: better power ranks at 50; below, the pairwise rows
#: recover sparse speed models from fewer samples).
IOPTIMAL_FROM = 50


@dataclass(frozen=True, slots=True)
class LearnResult:
    """The models learned per target (``power`` and ``speed``, or ``perf`` for a table) and what was measured."""

    learner: str
    sampler: str
    seed: int
    configs: npt.NDArray[np.int64]
    measured: dict[str, npt.NDArray[np.float64]]
    models: dict[str, Predictor]


def learn(
    oracle: ModelOracle | TableOracle, learner_name: str, sampler: str | None = None, seed: int = 0
) -> LearnResult:
    """Spend the oracle's whole budget on one sample and fit every target it measures.

    Args:
        oracle: the hidden truth behind a budget.
        learner_name: a name from :data:`~arcus.runtime.learning.learners.LEARNERS`.
        sampler: ``uniform``, ``random``, ``pairwise``, ``designed`` or ``ioptimal``; None for the default
            (:func:`design_sampler`).
        seed: seeds the sample and the learner; the same seed gives the same models.

    Raises:
        InputError: on an unknown learner or sampler.
    """
    recipe = learner(learner_name)
    sampler = sampler or design_sampler(recipe, oracle)
    if isinstance(oracle, TableOracle):
        options = oracle.table.options
        configs = sample(sampler, len(options), oracle.remaining, seed, oracle.table.configs)
    else:
        options = oracle.options
        reserve, per_round = front_schedule(oracle.remaining, recipe.front_share)
        if reserve:
            return _learn_front_first(oracle, recipe, sampler, seed, reserve=reserve, per_round=per_round)
        configs = sample(sampler, oracle.n_options, oracle.remaining, seed)
    measured = oracle.measure(configs)
    with single_threaded():
        models = {target: recipe.fit(configs, y, options, seed) for target, y in measured.items()}
    return LearnResult(recipe.name, sampler, seed, configs, measured, models)


def design_sampler(recipe: Learner, oracle: ModelOracle | TableOracle) -> str:
    """The sampler a learner's design uses on ``oracle`` when none is asked for: its own, but ``ioptimal`` for the
    default learner (``shrunk``, the one it was measured with) on a model oracle with a budget from
    :data:`IOPTIMAL_FROM` to below :data:`ONE_ROUND_FROM`."""
    if (
        isinstance(oracle, ModelOracle)
        and recipe.name == DEFAULT_LEARNER
        and IOPTIMAL_FROM <= oracle.remaining < ONE_ROUND_FROM
    ):
        return "ioptimal"
    return recipe.sampler


def front_schedule(budget: int, share: float) -> tuple[int, int]:
    """How many of ``budget`` queries go to the learned front, and how many of those per round.

    A learner without a front ``share`` keeps none. Below :data:`FRONT_MIN_BUDGET`, none either: the design alone.
    Up to :data:`ONE_ROUND_FROM`, :data:`SMALL_FRONT_SHARE` of the budget in rounds of :data:`FRONT_ROUND` (each
    round refits and measures the new front's unmeasured configurations); from there on, ``share`` in one round.
    """
    if share <= 0.0 or budget < FRONT_MIN_BUDGET:
        return 0, 0
    if budget < ONE_ROUND_FROM:
        reserve = max(1, round(SMALL_FRONT_SHARE * budget))
        return reserve, min(FRONT_ROUND, reserve)
    reserve = max(1, round(share * budget))
    return reserve, reserve


def _spread(front: npt.NDArray[np.int64], taken: set[int], k: int) -> npt.NDArray[np.int64]:
    """Up to ``k`` front configurations not yet measured, evenly spread along the front (cheapest end first)."""
    fresh = np.asarray([c for c in front.tolist() if c not in taken], dtype=np.int64)
    if fresh.size > k:
        fresh = fresh[sorted(set(np.linspace(0, fresh.size - 1, k).round().astype(np.int64).tolist()))]
    return fresh


def _learn_front_first(
    oracle: ModelOracle, recipe: Learner, sampler: str, seed: int, *, reserve: int, per_round: int
) -> LearnResult:
    """Measure all but ``reserve`` by the design, then in rounds: fit, measure the learned front, refit.

    Each round measures up to ``per_round`` front configurations not yet measured, spread evenly along the front
    (lowest energy per metre first), and refits every model that does not already predict them to rounding
    error. Once the learned front holds no unmeasured configuration, what is left goes on with the design.
    """
    budget = oracle.remaining
    design = sample(sampler, oracle.n_options, min(budget + reserve, 2**oracle.n_options), seed)
    first = design[: budget - reserve]
    measured = oracle.measure(first)
    configs = first
    taken = set(first.tolist())
    tail = [int(c) for c in design[budget - reserve :].tolist()]
    with single_threaded():
        models = {target: recipe.fit(first, y, oracle.options, seed) for target, y in measured.items()}
        left = reserve
        while left > 0:
            front = pareto_front(models["power"], models["speed"]).configs
            more = _spread(front, taken, min(per_round, left))
            if more.size == 0:
                # The learned front is all measured: the rest of the budget goes on with the design.
                more = np.asarray([c for c in tail if c not in taken][:left], dtype=np.int64)
            if more.size == 0:
                break
            taken.update(more.tolist())
            left -= int(more.size)
            new = oracle.measure(more)
            configs = np.concatenate([configs, more])
            for target, y in new.items():
                measured[target] = np.concatenate([measured[target], y])
                scale = max(float(np.abs(measured[target]).max(initial=0.0)), 1.0)
                if not np.allclose(models[target].predict(more), y, rtol=0.0, atol=1e-9 * scale):
                    models[target] = recipe.fit(configs, measured[target], oracle.options, seed)
    return LearnResult(recipe.name, sampler, seed, configs, measured, models)
