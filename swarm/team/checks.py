"""A team against a maze: the starts that make a run (the package docstring's rules). Pure."""

from __future__ import annotations

import numpy as np

from swarm import grid
from swarm.team.model import RobotSpec, Team, TeamError


def components(walls: np.ndarray) -> np.ndarray:
    """Connected components of a maze's open cells: int (H, W) labels, one label per region.

    Labels are 0, 1, ... in row-major order of each region's first cell. Moves follow the wall bits and stay
    on the grid (``world.maze.Maze.is_open``). The components are scipy's (``scipy.sparse.csgraph``), on the
    graph of open east and south sides (a maze's walls are symmetric, so these are all its edges).
    """
    from scipy.sparse import coo_matrix  # lazily: only a team with given starts needs it
    from scipy.sparse.csgraph import connected_components

    walls = np.asarray(walls)
    H, W = walls.shape
    idx = np.arange(H * W).reshape(H, W)
    east = (walls[:, :-1] & grid.E) == 0
    south = (walls[:-1, :] & grid.S) == 0
    src = np.concatenate([idx[:, :-1][east], idx[:-1, :][south]])
    dst = np.concatenate([idx[:, 1:][east], idx[1:, :][south]])
    graph = coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(H * W, H * W))
    _, raw = connected_components(graph, directed=False)
    # Relabel by each region's first cell in row-major order, whatever order scipy numbered them in.
    _, first = np.unique(raw, return_index=True)
    order = np.empty(len(first), dtype=np.int64)
    order[np.argsort(first)] = np.arange(len(first))
    return order[raw].reshape(H, W).astype(np.int64)


def validate_team(team: Team, maze_walls: np.ndarray, n_robots: int | None = None,
                  source: str = "team") -> Team:
    """Check a team against a maze and the run's team size; fill in the default starts.

    Args:
        team: The team (a file's, or :meth:`Team.from_starts`).
        maze_walls: The maze's uint8 (H, W) wall bitmask (``Maze.walls``).
        n_robots: The run's team size, or None to take the team's.
        source: Named in errors (the file, or ``--starts``).

    Returns:
        The team with every start filled in: robot i without one gets ``swarm.grid.start_cells(W, H, n)[i]``.

    Raises:
        TeamError: A wrong count, a start outside the maze, two robots on one cell, a start the file gives
            that is walled in or not connected to another robot's start (module docstring).
    """
    walls = np.asarray(maze_walls)
    H, W = walls.shape
    n = len(team)
    if n_robots is not None and n != n_robots:
        noun = "robot" if n == 1 else "robots"
        raise TeamError(source, "robot", f"{n} {noun} in the file, the run has {n_robots}")
    if n > W * H:
        raise TeamError(source, "robot", f"{n} robots do not fit in a {W}x{H} maze")
    given = [s is not None for s in team.starts]
    for i, s in enumerate(team.starts):
        if s is not None and not (s[0] < W and s[1] < H):
            raise TeamError(source, f"robot[{i}].start", f"cell {s} is outside the {W}x{H} maze")
    defaults = grid.start_cells(W, H, n) if not all(given) else []
    starts = [s if s is not None else defaults[i] for i, s in enumerate(team.starts)]
    first: dict[tuple[int, int], int] = {}
    for i, s in enumerate(starts):
        j = first.setdefault(s, i)
        if j != i:
            blame = i if given[i] else j  # two defaults never collide: start_cells gives distinct cells
            other = i if blame == j else j
            whose = "" if given[i] and given[j] else f"; robot {other}'s start is its default"
            raise TeamError(source, f"robot[{blame}].start", f"two robots on {s} (robots {j} and {i}{whose})")
    if any(given):
        label = components(walls)
        size = np.bincount(label.ravel())
        comp = [int(label[y, x]) for x, y in starts]
        walled = [size[c] == 1 for c in comp]
        for i in range(n):
            if given[i] and walled[i]:
                raise TeamError(source, f"robot[{i}].start",
                                f"cell {starts[i]} is walled in (no move leads out of it)")
        # The team region: the region holding the most starts, a tie going to the lowest robot id's. A
        # walled-in default start (2011minos' corner) is the default rule and no part of the test.
        counts: dict[int, int] = {}
        for i in range(n):
            if not walled[i]:
                counts[comp[i]] = counts.get(comp[i], 0) + 1
        if counts:
            ref = max((i for i in range(n) if not walled[i]), key=lambda i: (counts[comp[i]], -i))
            for i in range(n):
                if given[i] and comp[i] != comp[ref]:
                    raise TeamError(source, f"robot[{i}].start",
                                    f"cell {starts[i]} is unreachable from robot {ref}'s start {starts[ref]}")
    robots = tuple(RobotSpec(start=s, speed=r.speed, sensing=r.sensing, depth=r.depth, range_px=r.range_px)
                   for s, r in zip(starts, team.robots))
    return Team(robots, known=team.known)
