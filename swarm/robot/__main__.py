"""``python -m swarm.robot --id K``: one robot, its own OS process (swarm.robot.process)."""

import sys

from swarm.robot.process import main

if __name__ == "__main__":
    sys.exit(main())
