"""One robot: its OS process (``python -m swarm.robot``), the agent loop, what it knows, and its strategies.

* ``process``: the Zenoh shell, one per robot; it sees only its observations and the messages netem delivers.
* ``agent``: one tick of a robot (sense, merge received messages, decide), shared with the in-process simulator.
* ``knowledge``: the robot's own map (``KnownMap``).
* ``strategy``: the interface every exploration strategy implements; ``strategies``: the built-ins and the
  registry that finds plug-ins.

Nothing here imports the world package: a robot never sees the true maze.
"""
