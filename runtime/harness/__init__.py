"""A run's harness: the perturbation driver that applies a spec's perturbations in lockstep, and the levels a-d.

``driver.py`` (:class:`PerturbationDriver`) and ``follower.py`` (:class:`RunFollower`, shared with the CP1 adapter's
gates) follow the daemon's model and hold lockstep markers; both ask the robot for perturbations through
``effects.py``; ``perturbations.py`` states perturbations as RoboTest does; ``levels.py`` what each level a-d learns
and adapts; ``cli.py`` is ``arcus perturb``. Campaigns of many runs are :mod:`arcus.runtime.evaluation`.

May import: :mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain`, :mod:`arcus.runtime.model` (the replica),
:mod:`arcus.runtime.planning`, :mod:`arcus.runtime.learning` (level c and d learn), :mod:`arcus.runtime.bus` and the
shared modules; ``cli.py`` also the command line's. Never the loop, the robot or the composition root.
"""
