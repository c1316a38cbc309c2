"""The launcher: start, supervise and stop the processes of a run (world, netem, one per robot).

``python -m swarm.run`` is its command line (``swarm.launch.cli``); :func:`run` plays one run with fresh
processes, :class:`Swarm` many episodes through the same processes (a persistent swarm).
"""

from swarm.launch.supervisor import RunFailed, RunSpec, repair_recording, run, spec_of, stop_children
from swarm.launch.swarm import Swarm

__all__ = ["RunFailed", "RunSpec", "Swarm", "repair_recording", "run", "spec_of", "stop_children"]
