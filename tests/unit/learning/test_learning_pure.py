"""The learning core imports nothing of the spine's adapters."""

from __future__ import annotations

import subprocess
import sys


def test_no_zenoh_pybullet_mcap() -> None:
    """Importing runtime.learning and its CLI in a fresh interpreter loads neither zenoh, pybullet nor mcap."""
    code = (
        "import sys, runtime.learning, runtime.learning.cli, runtime.learning.learners;"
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
        "from runtime.domain.cp1 import power_model\n"
        "from runtime.learning import DEFAULT_LEARNER, ModelOracle, learn\n"
        "from runtime.learning.generate import shipped_speed_model\n"
        "learn(ModelOracle(power_model(5), shipped_speed_model(5), 40, seed=5), DEFAULT_LEARNER, seed=5)\n"
        "print(','.join(m for m in ('sklearn', 'statsmodels') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
