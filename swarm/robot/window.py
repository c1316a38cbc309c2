"""The ``window`` observation: what a learned policy (marl-v1, ``swarm.env``'s ``obs="window"``) sees.

Defined once, as a pure function of one robot's knowledge (a :class:`~swarm.robot.policy.PolicyStrategy`: its
:class:`~swarm.robot.knowledge.KnownMap`, its teammates' last known cells, its trail and last moves), so the
env a policy is trained in and the strategy that deploys it compute the very same numbers from the very same
knowledge. Nothing here reads the true maze.

``window_observation(strategy)`` is ``{"observation": float32 (OBS_SIZE,), "action_mask": int8 (5,)}``, the
observation a concatenation of three blocks:

1. **Move features** (5 x 8): :meth:`PolicyStrategy.observation`'s rows (stay, unexplored, trail, own,
   teammate, back, refused, dice), one row per move STAY, NORTH, EAST, SOUTH, WEST.
2. **Frontier features** (5 x 5), per move, over the robot's known map (frontier: a cell no robot it heard has
   explored, reachable from its cell over known-open edges; the first move of a shortest path to each from
   ``KnownMap.bfs``):

   - ``nearest``: the move starts a shortest path to a nearest frontier cell;
   - ``near``: 1 / (1 + distance) of the nearest frontier cell whose path starts with the move (0: none);
   - ``mass``: the share of all frontier cells whose path starts with the move;
   - ``mine``: the share of the frontier cells whose path starts with the move and that are nearer to this
     robot (in moves) than to every teammate's last known cell (Manhattan distance: it does not know their
     maps);
   - ``mine_near``: 1 / (1 + distance) of the nearest of those (0: none).
3. **Local window** (10 channels x (2 RADIUS + 1)^2 cells, centred on the robot, row-major, channel-major):
   inside the map, sensed, explored (by anyone it heard), explored by itself, a known wall N / E / S / W,
   a teammate's last known cell, a teammate heard there this tick or the last.

Rows of moves into a wall are zero in blocks 1 and 2 (their action mask is 0). :data:`LAYOUT` names this
layout; a policy file records it, and a policy made for another layout or size is refused.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from swarm.robot.policy import PolicyStrategy

#: Cells the local window reaches from the robot in each direction.
RADIUS = 3
SIDE = 2 * RADIUS + 1
MOVE_FEATURES = 8  # swarm.robot.policy.FEATURES
FRONTIER_FEATURES: tuple[str, ...] = ("nearest", "near", "mass", "mine", "mine_near")
CHANNELS: tuple[str, ...] = ("inside", "sensed", "explored", "own", "wall_n", "wall_e", "wall_s", "wall_w",
                             "teammate", "teammate_recent")
N_MOVES = 5
#: Length of the flat observation.
OBS_SIZE = N_MOVES * MOVE_FEATURES + N_MOVES * len(FRONTIER_FEATURES) + len(CHANNELS) * SIDE * SIDE
#: The name a policy file records for this observation.
LAYOUT = f"window-r{RADIUS}-v1"


def window_observation(s: PolicyStrategy, base: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The window observation of robot ``s`` now (after its observe and the tick's receives); ``base`` is
    ``s.observation()`` when the caller has it already."""
    if base is None:
        base = s.observation()
    m = s.map
    w, h = m.width, m.height
    c = s.cell if s.cell is not None else 0
    x, y = c % w, c // w
    frontier = _frontier_features(s, x, y)
    frontier[base["action_mask"] == 0] = 0.0
    window = _window(s, x, y, w, h)
    obs = np.concatenate([base["observation"].reshape(-1), frontier.reshape(-1), window.reshape(-1)])
    return {"observation": obs.astype(np.float32, copy=False), "action_mask": base["action_mask"]}


def _frontier_features(s: PolicyStrategy, x: int, y: int) -> np.ndarray:
    m = s.map
    out = np.zeros((N_MOVES, len(FRONTIER_FEATURES)), dtype=np.float32)
    dist, first = m.bfs(x, y)
    cells = np.flatnonzero(((dist > 0) & ~m.visited).reshape(-1))
    if cells.size == 0:
        return out
    d = dist.reshape(-1)[cells]
    f = first.reshape(-1)[cells]
    fy, fx = np.divmod(cells, m.width)
    mates = [(tx, ty) for k, (tx, ty, _) in s.teammates.items() if k != s.robot_id]
    if mates:
        tx = np.array([p[0] for p in mates])[:, None]
        ty = np.array([p[1] for p in mates])[:, None]
        mine = d < (np.abs(fx[None, :] - tx) + np.abs(fy[None, :] - ty)).min(axis=0)
    else:
        mine = np.ones(cells.size, dtype=bool)
    # Plain Python over the frontier (tens of cells): numpy's per-call overhead dominates at this size.
    total = float(cells.size)
    inf = float("inf")
    near, count = [inf] * N_MOVES, [0] * N_MOVES
    near_mine, count_mine = [inf] * N_MOVES, [0] * N_MOVES
    for dv, fv, mv in zip(d.tolist(), f.tolist(), mine.tolist()):
        count[fv] += 1
        if dv < near[fv]:
            near[fv] = dv
        if mv:
            count_mine[fv] += 1
            if dv < near_mine[fv]:
                near_mine[fv] = dv
    dmin = min(near)
    for move in range(1, N_MOVES):
        if count[move]:
            out[move, 0] = near[move] == dmin
            out[move, 1] = 1.0 / (1.0 + near[move])
            out[move, 2] = count[move] / total
        if count_mine[move]:
            out[move, 3] = count_mine[move] / total
            out[move, 4] = 1.0 / (1.0 + near_mine[move])
    return out


def _window(s: PolicyStrategy, x: int, y: int, w: int, h: int) -> np.ndarray:
    m = s.map
    full = np.zeros((len(CHANNELS), h, w), dtype=np.float32)
    full[0] = 1.0
    full[1] = m.sensed
    full[2] = m.visited
    full[3] = m.own
    for i, bit in enumerate((1, 2, 4, 8)):
        full[4 + i] = (m.walls & bit) != 0
    recent = s.t - 1
    for k, (tx, ty, heard) in s.teammates.items():
        if k != s.robot_id and 0 <= tx < w and 0 <= ty < h:
            full[8, ty, tx] = 1.0
            if heard >= recent:
                full[9, ty, tx] = 1.0
    r = RADIUS
    padded = np.zeros((len(CHANNELS), h + 2 * r, w + 2 * r), dtype=np.float32)
    padded[:, r:r + h, r:r + w] = full
    return padded[:, y:y + SIDE, x:x + SIDE]


__all__ = ["CHANNELS", "FRONTIER_FEATURES", "LAYOUT", "OBS_SIZE", "RADIUS", "window_observation"]
