"""`python -m robot_containment.study FILE [--workers N | --scheduler ADDRESS] [--out DIR]`."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
