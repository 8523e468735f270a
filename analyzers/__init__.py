"""Analyzers: pure checks of the model that raise problems for the planner.

May import: :mod:`arcus.runtime.model`, :mod:`arcus.runtime.planning`, :mod:`arcus.runtime.loop.flow`,
:mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain` and the shared modules. Never :mod:`arcus.tactics`
(Analyze does not depend on Execute) nor the robot.
"""
