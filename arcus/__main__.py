"""``python -m arcus``: the ``arcus`` command (``arcus.runtime.cli``)."""

import sys

from arcus.runtime.cli import main

if __name__ == "__main__":
    sys.exit(main())
