"""``python -m swarm.run``: one run of the swarm as real processes (the launcher, ``swarm.launch.cli``)."""

import sys

from swarm.launch.cli import main

if __name__ == "__main__":
    sys.exit(main())
