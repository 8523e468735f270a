"""Gauges: probe reports to model operations (``gauge/ops``), one pure fold per module (``base.py``: the helpers).

May import: :mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain` and the shared modules at the top of
``runtime/``. The loop (:mod:`arcus.runtime.loop`) runs them; docs/architecture.md, "Where to add a part".
"""
