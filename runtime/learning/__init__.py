"""Offline phase: learn power and speed models under a query budget, and prune to the Pareto front.

Pure: no Zenoh, PyBullet or MCAP. Values in, values out; the only randomness is seeded. The names below load
their modules on first use, so importing the package (as ``arcus --help`` does for the CLI) stays cheap.

May import: :mod:`arcus.runtime.domain` and the shared modules at the top of ``runtime/``; ``cli.py`` (``arcus
learn``, ``pareto``, ``predict``, ``models``) also the command line's.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from arcus.runtime.learning.bundle import load_bundle, load_predictor, write_bundle
    from arcus.runtime.learning.dense import KernelModel, NetworkModel
    from arcus.runtime.learning.learners import (
        DEFAULT_LEARNER,
        DEFAULT_TABLE_LEARNER,
        LEARNERS,
        default_learner,
        learner,
    )
    from arcus.runtime.learning.metrics import Accuracy, FrontQuality, front_quality, hypervolume, mape, mre, spearman
    from arcus.runtime.learning.oracle import BudgetExhausted, ModelOracle, PerfTable, TableOracle, load_table
    from arcus.runtime.learning.pareto import Front, front_records, nondominated, pareto_front
    from arcus.runtime.learning.predictor import CartModel, ExpModel, Predictor, SumModel
    from arcus.runtime.learning.runner import LearnResult, learn
    from arcus.runtime.learning.sampling import SAMPLERS, sample
    from arcus.runtime.learning.space import space_values
    from arcus.runtime.learning.stepwise import fit_stepwise, stepwise_select

_HOME = {
    "runner": ("LearnResult", "learn"),
    "learners": ("DEFAULT_LEARNER", "DEFAULT_TABLE_LEARNER", "LEARNERS", "default_learner", "learner"),
    "metrics": ("Accuracy", "FrontQuality", "front_quality", "hypervolume", "mape", "mre", "spearman"),
    "oracle": ("BudgetExhausted", "ModelOracle", "PerfTable", "TableOracle", "load_table"),
    "pareto": ("Front", "front_records", "nondominated", "pareto_front"),
    "bundle": ("load_bundle", "load_predictor", "write_bundle"),
    "dense": ("KernelModel", "NetworkModel"),
    "predictor": ("CartModel", "ExpModel", "Predictor", "SumModel"),
    "sampling": ("SAMPLERS", "sample"),
    "space": ("space_values",),
    "stepwise": ("fit_stepwise", "stepwise_select"),
}
_WHERE = {name: module for module, names in _HOME.items() for name in names}

__all__ = [
    "DEFAULT_LEARNER",
    "DEFAULT_TABLE_LEARNER",
    "LEARNERS",
    "SAMPLERS",
    "Accuracy",
    "BudgetExhausted",
    "CartModel",
    "ExpModel",
    "Front",
    "FrontQuality",
    "KernelModel",
    "LearnResult",
    "ModelOracle",
    "NetworkModel",
    "PerfTable",
    "Predictor",
    "SumModel",
    "TableOracle",
    "default_learner",
    "fit_stepwise",
    "front_quality",
    "front_records",
    "hypervolume",
    "learn",
    "learner",
    "load_bundle",
    "load_predictor",
    "load_table",
    "mape",
    "mre",
    "nondominated",
    "pareto_front",
    "sample",
    "space_values",
    "spearman",
    "stepwise_select",
    "write_bundle",
]


def __getattr__(name: str) -> object:
    if name not in _WHERE:
        raise AttributeError(f"module 'arcus.runtime.learning' has no attribute {name!r}")
    return getattr(importlib.import_module(f"arcus.runtime.learning.{_WHERE[name]}"), name)
