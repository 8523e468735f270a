"""``python -m arcus.robot_sim``: the robot process (``arcus sim`` is the same).

``python -m arcus.robot_sim --args-from-stdin`` is a spare (``runtime/cli/robot_process.py``): it imports what a robot
needs, then waits for one line on its stdin, the JSON list of its arguments, and runs as ``arcus sim`` with them; at the
end of its stdin without a line it exits.
"""

from __future__ import annotations

import json
import sys

from arcus.runtime.cli.main import main


def _spare() -> int:
    # What a robot imports, imported before its run is known: what makes the spare warm.
    import arcus.robot_sim.process
    import arcus.runtime.bus.zenoh_bus
    import arcus.runtime.cli.app
    import arcus.runtime.cli.commands
    import arcus.runtime.logs  # noqa: F401

    line = sys.stdin.readline()
    if not line:
        return 0
    return main(["sim", *json.loads(line)])


if __name__ == "__main__":
    sys.exit(_spare() if sys.argv[1:] == ["--args-from-stdin"] else main(["sim", *sys.argv[1:]]))
