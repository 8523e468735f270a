"""Probes: the robot's raw telemetry (``sim/*``) to probe reports, one pure step a module (``base.py``: lifecycle).

May import: :mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain` and the shared modules at the top of
``runtime/``. The loop (:mod:`arcus.runtime.loop`) runs them; docs/architecture.md, "Where to add a part".
"""
