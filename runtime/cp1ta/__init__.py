"""CP1's REST contracts: Arcus as the test adapter a CP1 test harness drives (``arcus serve-cp1``).

An outer layer, like the command line: it runs a whole mission through the composition root
(:mod:`arcus.runtime.cli.app`) with its gates as the harness. May import: the composition root and the command line,
:mod:`arcus.runtime.harness` (the gates are run followers), :mod:`arcus.runtime.model`, :mod:`arcus.runtime.domain`,
:mod:`arcus.runtime.messages`, the bus's helpers and the shared modules; FastAPI and HTTPX only in ``server.py`` and
``client.py``.
"""
