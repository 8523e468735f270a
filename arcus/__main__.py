"""``python -m arcus``: the ``arcus`` command (``arcus.runtime.cli.main``)."""

import sys

from arcus.runtime.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
