"""The ``arcus`` command and the composition root: the only place that builds adapters and wires them to the loop.

``main.py`` is the parser and ``main()`` (the console script; ``python -m arcus``), each subcommand registered by the
module that owns it; ``commands.py`` the spine's subcommands (``run``, ``daemon``, ``sim``, and through
``recording_commands.py`` the ones that read a recording: ``regress``, ``rerun``, ``replay``); ``options.py`` what
those share (settings, map, network arguments, ``run_main_task``); ``argtypes.py`` the argument types every command
module shares; ``app.py`` the composition root (Zenoh sessions, the robot process, the recorder, the harness, opened
in order), with ``drive.py`` the harness's side of a run and ``summary.py`` what a run came to; ``robot_process.py``
and ``startup.py`` start the robot (a warm spare, a child's start-up watched); ``rerun.py`` is ``arcus rerun``,
beside the root it calls.

May import: anything of Arcus. Imported by: the other folders' command modules (``*/cli.py``: their arguments and
``run_main_task``), the CP1 adapter and the evaluation harness (they run whole missions through ``app``), and the
robot's entry point (``python -m arcus.robot_sim``). Never by the loop, its components or ``recordings``' replay
and regress.
"""
