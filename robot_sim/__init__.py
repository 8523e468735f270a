"""The robot process: PyBullet world, instruction-graph engine, battery."""

#: The robot process's component name: its liveliness token is ``alive/robot_sim``.
COMPONENT = "robot_sim"

#: The daemon's liveliness token the robot watches (``alive/daemon``; ``runtime.loop.DAEMON``): when it goes, the
#: robot cancels its graph rather than drive on unsupervised.
DAEMON = "daemon"

#: The source of the robot's perturbation reports (``perturb/report``): numbered apart from its telemetry, whose one
#: count across ``sim/*`` the daemon orders by.
REPORTER = "robot_sim.perturb"
