"""The learning core imports nothing of the spine's adapters."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def test_no_zenoh_pybullet_mcap() -> None:
    """Importing arcus.runtime.learning and its CLI in a fresh interpreter loads neither zenoh, pybullet nor mcap."""
    code = (
        "import sys, arcus.runtime.learning, arcus.runtime.learning.cli, arcus.runtime.learning.learners;"
        "bad = [m for m in ('zenoh', 'pybullet', 'mcap') if m in sys.modules];"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_default_learner_needs_neither_scikit_learn_nor_statsmodels() -> None:
    """Learning a CP1 power and speed model with the default learner loads neither library (each costs a
    large share of ``arcus learn``'s second at import)."""
    code = (
        "import sys\n"
        "from arcus.runtime.domain.cp1 import power_model\n"
        "from arcus.runtime.learning import DEFAULT_LEARNER, ModelOracle, learn\n"
        "from arcus.runtime.learning.generate import shipped_speed_model\n"
        "learn(ModelOracle(power_model(5), shipped_speed_model(5), 40, seed=5), DEFAULT_LEARNER, seed=5)\n"
        "print(','.join(m for m in ('sklearn', 'statsmodels') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def _loaded_after(code: str, watched: tuple[str, ...]) -> list[str]:
    """Run ``code`` in a fresh interpreter and return which of ``watched`` it left in ``sys.modules``."""
    probe = f"{code}\nimport sys\nprint(','.join(m for m in {watched!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return [m for m in out.stdout.strip().split(",") if m]


def test_arcus_learn_of_a_recovered_model_imports_only_what_it_needs(tmp_path: Path) -> None:
    """``arcus learn`` at budget 100 on a model the pursuit recovers (CP1 model 0) never imports scipy.optimize
    (0.6 s), numpy.ma, pydantic, structlog or the other commands' modules: what keeps it near a second."""
    code = (
        "import contextlib, io\n"
        "from arcus.runtime.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main(['learn', '--power-model', '0', '--budget', '100', '-o', '{tmp_path}/m.json']) == 0\n"
    )
    watched = (
        "scipy.optimize",
        "numpy.ma",
        "pydantic",
        "structlog",
        "rich",
        "asyncio",
        "arcus.runtime.evaluation.results",
    )
    assert _loaded_after(code, watched) == []
