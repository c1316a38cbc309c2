"""The launcher: start, supervise and stop the processes of a run (world, netem, one per robot).

``python -m swarm.run`` is its command line (``swarm.launch.cli``); :func:`run` is the API the experiments use.
"""

from swarm.launch.supervisor import RunFailed, RunSpec, repair_recording, run, spec_of, stop_children

__all__ = ["RunFailed", "RunSpec", "repair_recording", "run", "spec_of", "stop_children"]
