"""Tactics and the executor that enacts them on the robot.

May import: :mod:`arcus.runtime.model`, :mod:`arcus.runtime.planning`, :mod:`arcus.runtime.loop.flow` (a tactic asks
the robot by yielding a query), :mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain` and the shared modules.
Never the robot's code: the robot is on the other side of the bus.
"""
