"""Arcus: a Rainbow-style MAPE-K self-adaptation runtime for simulated robots.

The one import package of the distribution. Its subpackages are the repository's top-level folders, mapped here by
``[tool.setuptools] package-dir`` in ``pyproject.toml`` (the symbolic links beside this file show the same tree to
static tools: mypy, editors): ``arcus.probes``, ``arcus.gauges``, ``arcus.analyzers`` and ``arcus.tactics`` (the
MAPE-K parts), ``arcus.runtime`` (the loop, its bus, knowledge, planning, learning, the command line),
``arcus.robot_sim`` (the robot process) and ``arcus.recordings`` (MCAP recordings, replay, regress).
``python -m arcus`` is the ``arcus`` command. docs/architecture.md draws the layers.
"""

__version__ = "0.1.0"
