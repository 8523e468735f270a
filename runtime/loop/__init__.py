"""The loop and its drivers: the MAPE-K components as one deterministic dataflow, and what runs a step.

``dataflow.py`` is :class:`Loop` (pure) and :func:`build_loop` (the daemon and regress build it the same way);
``live.py`` is :func:`run_loop`, the live driver over a Bus; ``apart.py`` runs a component in a process of its own
(the planner) and the daemon's wait for it; ``order.py`` puts the robot's telemetry back in order; ``flow.py`` is
the generator protocol a component asks the robot through (and :func:`run_flow`, the one trampoline every driver
uses); ``stage.py`` runs a probe's or gauge's pure step (count, heartbeat, rejected input logged).

May import: the MAPE-K parts (``probes``, ``gauges``, ``analyzers``, ``tactics``), :mod:`arcus.runtime.model`,
:mod:`arcus.runtime.planning`, :mod:`arcus.runtime.domain`, :mod:`arcus.runtime.messages`, the subscription helpers of
:mod:`arcus.runtime.bus` (``receive``, ``ratelimit``: never an adapter) and the shared modules at the top of
``runtime/``. Never :mod:`arcus.robot_sim` (the robot is on the other side of the bus) nor the composition root.
"""
