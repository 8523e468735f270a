"""The runtime: the loop and everything around it, by folder.

``messages/`` (the wire contract), ``domain/`` (formats), ``model/`` (the Knowledge), ``learning/`` and ``planning/``
(pure), ``loop/`` (the loop and its drivers), ``bus/`` (the bus's adapters), ``harness/`` (a run's perturbation
driver), ``cli/`` (the ``arcus`` command and the composition root), ``cp1ta/`` (the CP1 adapter), ``evaluation/``
(campaigns). The modules at this level are shared by every folder and import only each other and ``messages``:
``ports`` (the Bus and Clock protocols), ``clock``, ``errors``, ``settings``, ``logs``, ``verbosity``, ``progress``.
docs/architecture.md draws the arrows; tests/unit/spine/test_layers.py enforces them.
"""
