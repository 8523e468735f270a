"""Online planning: views, aggregator, native planner, PRISM emitter, Storm backend, instruction graphs.

``component.py`` is the planner as a loop component (a :mod:`arcus.runtime.loop.flow` generator); the rest is pure,
and ``storm_backend.py`` is the only stormpy import.

May import: :mod:`arcus.runtime.model`, :mod:`arcus.runtime.learning` (the predictor), :mod:`arcus.runtime.domain`,
:mod:`arcus.runtime.messages`, :mod:`arcus.runtime.loop.flow` and the shared modules; ``cli.py`` (``arcus plan``)
also the command line's. Never the robot, the bus's adapters or the composition root.
"""
