"""``memory-greedy-v1``: the first reconstruction of the memory-greedy baseline, kept so that results naming
``memory-greedy-v1`` can be reproduced; memory_greedy.py (``memory-greedy-v2``) says why a second version was
needed (here the learned values never change a decision) and holds this version's policy (``_path_decide``):

1. among the open moves of its cell not yet tried there that lead to a cell not known to be explored, the
   greedy one on Q (ties: the robot's own seeded stream);
2. else step back along the stored path (a refused step back is retried; after ``escape_after`` refusals in
   a row, one random open move);
3. else a shortest known path to the nearest unexplored cell, else to the nearest unsensed one, keeping out of
   cells teammates were heard in last tick; else stay (or step out of a teammate's way).

Q learns by Eq. 1 on the real transitions only (no replay): reward ``new`` for entering a cell nobody it heard
of had explored, ``revisit`` for an explored one, ``refused`` for a refused move. Message: ``[x, y]``, or
``[x, y, walls]`` with ``share_walls``.

``planner=bfs``: Q is not learned. Step 1's candidates all enter cells not known to be explored, whose BFS
distance to the nearest unexplored cell is 0, so BFS values tie there and the tie-break decides; steps 2 and 3
already use the stored path and BFS. So with bfs this version is its ``learn=false``.
"""

from __future__ import annotations

from swarm.robot.strategies import memory_greedy
from swarm.robot.strategies.commrl import PLANNER
from swarm.robot.strategy import COMM, Param

PARAMS = {
    "share_walls": Param(bool, False, "the broadcast carries the walls of the sender's cell"),
    "learn": Param(bool, True, "apply Eq. 1 (false: Q stays 0)"),
    "alpha": Param(float, 0.5, "learning rate", lo=0.0, hi=1.0),
    "gamma": Param(float, 0.9, "discount", lo=0.0, hi=0.999),
    "new": Param(float, 1.0, "reward for entering an unexplored cell", lo=-100, hi=100),
    "revisit": Param(float, -0.1, "reward for entering an explored cell", lo=-100, hi=100),
    "refused": Param(float, -0.5, "reward of a refused move", lo=-100, hi=100),
    "escape_after": Param(int, 3, "refusals in a row before a random open move", lo=1, hi=1000),
    **COMM,
    "planner": PLANNER,
}


class MemoryGreedy(memory_greedy.MemoryGreedy):
    """Q-learning whose exploration is driven by a memory of tried actions and of the path taken."""

    id = "memory-greedy-v1"
    PARAMS = PARAMS
    POLICY_WEIGHTS = ()
    _PATH = True
