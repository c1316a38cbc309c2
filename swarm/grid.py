"""The grid vocabulary every layer shares, defined once: cells, wall bits, moves, radio addressing, pixels.

* A cell is ``(x, y)``: ``x`` is the column, 0..W-1 from west to east; ``y`` is the row, 0..H-1 from north to
  south (row 0 is the top line of a maze file).
* Wall bits of one cell: ``N=1, E=2, S=4, W=8`` (``Maze.walls[y, x]`` and every robot's map use them).
* Moves are plain ints: ``STAY=0, NORTH=1, EAST=2, SOUTH=3, WEST=4``; ``NORTH`` means ``y - 1``.
* ``BROADCAST`` (-1) addresses a radio message to every other robot.
* CORE canvas pixels: cell (x, y) sits at (42 + 72 x, 25 + 48 y), as the reference code's CORE controller
  places its nodes (cells are 72 x 48 px, not square).

Pure: numpy only. The maze reader (world.maze), the radio (netem), the robots and the metrics import from here
and never restate a value.
"""

from __future__ import annotations

import numpy as np

# Wall bits of one cell.
N, E, S, W = 1, 2, 4, 8

# Moves, as robots send them in their intents.
STAY, NORTH, EAST, SOUTH, WEST = 0, 1, 2, 3, 4

#: move -> (dx, dy, wall bit that blocks it). STAY is left out on purpose: it has no wall, and code that
#: enumerates neighbours by iterating DIRS must not see the cell itself.
DIRS: dict[int, tuple[int, int, int]] = {
    NORTH: (0, -1, N),
    EAST: (1, 0, E),
    SOUTH: (0, 1, S),
    WEST: (-1, 0, W),
}
#: The wall bit on the far side of a wall: a wall east of (x, y) is the wall west of (x + 1, y).
OPPOSITE_BIT = {N: S, E: W, S: N, W: E}
MOVE_NAMES = {STAY: "stay", NORTH: "N", EAST: "E", SOUTH: "S", WEST: "W"}

#: Destination of a radio message addressed to every other robot.
BROADCAST = -1

#: Largest team: robot ids are 0..MAX_ROBOTS-1. The one bound that flags, team files and message decoders use.
MAX_ROBOTS = 4096

#: CORE canvas geometry of the reference code: origin of cell (0, 0) and the size of one cell, pixels.
CANVAS_ORIGIN_PX = (42.0, 25.0)
CELL_PX = (72.0, 48.0)


def cell_to_px(x: int, y: int) -> tuple[float, float]:
    """CORE canvas position of a maze cell, as the reference code's CORE controller places nodes."""
    return CANVAS_ORIGIN_PX[0] + CELL_PX[0] * x, CANVAS_ORIGIN_PX[1] + CELL_PX[1] * y


def move_target(x: int, y: int, move: int) -> tuple[int, int]:
    """The cell a move from (x, y) leads to (the cell itself for STAY); walls are not consulted."""
    if move == STAY:
        return x, y
    dx, dy, _ = DIRS[move]
    return x + dx, y + dy


def start_cells(width: int, height: int, n: int) -> list[tuple[int, int]]:
    """Deterministic, distinct default start cells for ``n`` robots on a ``width`` x ``height`` grid.

    Robots 0..3 start in the corners in the order of the reference CORE scenario's nodes n1..n4:
    0 = NW (0, 0), 1 = NE (W-1, 0), 2 = SW (0, H-1), 3 = SE (W-1, H-1). Further robots are placed by
    farthest-point sampling over all cells: each next cell maximises the minimum squared Euclidean
    distance to the cells already chosen, ties going to the first cell in row-major order (y, then x).
    Walls are ignored, as the corners ignore them (paper/2011minos' NW corner is walled in).

    Raises:
        ValueError: If n is not an int in 1..W*H.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise ValueError(f"n must be an int, got {n!r}")
    if not 1 <= n <= width * height:
        limit = width * height
        raise ValueError(f"cannot place {n} robots on a {width}x{height} maze: need 1 <= n <= {limit}")
    chosen: list[tuple[int, int]] = []
    for corner in ((0, 0), (width - 1, 0), (0, height - 1), (width - 1, height - 1)):
        # Corners coincide on mazes one cell wide or high; keep the starts distinct.
        if len(chosen) < n and corner not in chosen:
            chosen.append(corner)
    if len(chosen) < n:
        ys, xs = np.mgrid[0:height, 0:width]
        # Integer arithmetic: exact ties, so the row-major tie rule is reproducible everywhere.
        best = np.full((height, width), np.iinfo(np.int64).max, dtype=np.int64)
        for cx, cy in chosen:
            best = np.minimum(best, (xs - cx) ** 2 + (ys - cy) ** 2)
        while len(chosen) < n:
            flat = int(np.argmax(best))  # first maximum in row-major order
            cy, cx = divmod(flat, width)
            chosen.append((cx, cy))
            best = np.minimum(best, (xs - cx) ** 2 + (ys - cy) ** 2)
    return chosen
