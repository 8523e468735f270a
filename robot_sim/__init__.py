"""The robot process: PyBullet world, instruction-graph engine, battery.

May import: :mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain`, :mod:`arcus.runtime.planning.instructions`
(the CP1 graph text), the bus's subscription helpers and security, and the shared modules; ``__main__.py`` (the
process's entry) also the command line. Nothing of the loop imports it.
"""

from arcus.runtime.messages import (
    Cancel,
    Message,
    PlaceObstacle,
    RemoveObstacle,
    Reset,
    RunGraph,
    SetBattery,
    SetConfig,
)

#: The robot process's component name: its liveliness token is ``alive/robot_sim``.
COMPONENT = "robot_sim"

#: The daemon's liveliness token the robot watches (``alive/daemon``; ``arcus.runtime.loop.dataflow.DAEMON``): when it
#: goes, the robot cancels its graph rather than drive on unsupervised.
DAEMON = "daemon"

#: The source of the robot's perturbation reports (``perturb/report``): numbered apart from its telemetry, whose one
#: count across ``sim/*`` the daemon orders by.
REPORTER = "robot_sim.perturb"

#: (layer, name, request type) of every queryable the robot serves (``arcus.robot_sim.process``; the fuzzer covers
#: each).
QUERYABLES: tuple[tuple[str, str, type[Message]], ...] = (
    ("effect", "reset", Reset),
    ("effect", "run_graph", RunGraph),
    ("effect", "set_config", SetConfig),
    ("effect", "cancel", Cancel),
    ("perturb", "place_obstacle", PlaceObstacle),
    ("perturb", "remove_obstacle", RemoveObstacle),
    ("perturb", "set_battery", SetBattery),
)
