"""The rule that makes an evaluation set of mazes disjoint from the mazes it must not overlap: pure functions.

A maze's walls are compared as a *wall picture*: a (2H+1) x (2W+1) boolean grid whose odd/even positions are
the wall segments (``picture[2y+1, 2x+2]`` is the wall east of cell (x, y), ``picture[2y+2, 2x+1]`` the one
south of it; the rest is posts, cells and the closed border, equal in every maze of one size). The 8
symmetries of the square (4 rotations, each with or without a mirror) act on the picture as numpy's rot90 and
fliplr, so two layouts are *the same up to symmetry* when one of the 8 pictures of one equals the other's, and
their *wall distance* is the fewest differing segments over the 8.

:func:`select` applies the evaluation set's rule to candidates in a fixed order (docs/experiments.md,
world/mazes/eval/README.md):

1. the maze is ``size`` x ``size`` and all four corners and the goal (the centre 2 x 2 cells for an even
   size) are reachable from the start corner;
2. it is more than ``min_walls`` wall segments (under every symmetry) from every excluded maze (the paper's
   and the training mazes): an identical copy is at distance 0, and contests reuse mazes with a few walls
   changed;
3. it is more than ``min_walls`` segments from every candidate kept before it (so the set holds distinct
   layouts, not one contest maze and its re-issues).

Nothing here reads a file; experiments/eval_mazes.py applies the rule to the classic contest folder.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from world.maze import E, Maze, S, reachable

#: Candidates nearer than this (in wall segments, under every symmetry) to an excluded or kept maze are dropped.
MIN_WALLS = 10


def wall_picture(maze: Maze) -> np.ndarray:
    """The maze's walls as a (2H+1, 2W+1) bool grid (see the module docstring)."""
    h, w = maze.height, maze.width
    pic = np.zeros((2 * h + 1, 2 * w + 1), dtype=bool)
    pic[0, :] = pic[-1, :] = pic[:, 0] = pic[:, -1] = True  # the border is always closed (world.maze)
    walls = maze.walls
    pic[1::2, 2::2] = (walls & E) != 0
    pic[2::2, 1::2] = (walls & S) != 0
    return pic


def symmetries(pic: np.ndarray) -> list[np.ndarray]:
    """The 8 images of a square wall picture under the rotations and reflections of the square."""
    if pic.shape[0] != pic.shape[1]:
        raise ValueError(f"the symmetries of the square need a square maze, got picture {pic.shape}")
    out = []
    for k in range(4):
        r = np.rot90(pic, k)
        out += [r, np.fliplr(r)]
    return out


def canonical(maze: Maze) -> bytes:
    """A key equal for two mazes iff their layouts are the same up to the 8 symmetries."""
    return min(np.packbits(p).tobytes() for p in symmetries(wall_picture(maze)))


def wall_distance(a: Maze, b: Maze) -> int:
    """Fewest wall segments in which ``a`` differs from an image of ``b`` under the 8 symmetries."""
    pa = wall_picture(a)
    return min(int(np.count_nonzero(pa != p)) for p in symmetries(wall_picture(b)))


def distances(a: Sequence[Maze], b: Sequence[Maze]) -> np.ndarray:
    """``d[i, j]`` = :func:`wall_distance` (a[i], b[j]), for mazes of one square size (vectorised)."""
    if not a or not b:
        return np.zeros((len(a), len(b)), dtype=np.int64)
    fa = np.stack([wall_picture(m).ravel() for m in a]).astype(np.int64)
    best = None
    sa = fa.sum(axis=1)[:, None]
    for k in range(8):
        fb = np.stack([symmetries(wall_picture(m))[k].ravel() for m in b]).astype(np.int64)
        # |x xor y| = |x| + |y| - 2 x.y for 0/1 vectors
        d = sa + fb.sum(axis=1)[None, :] - 2 * fa @ fb.T
        best = d if best is None else np.minimum(best, d)
    return best


def goal_cells(maze: Maze) -> list[tuple[int, int]]:
    """The micromouse goal: the centre 2 x 2 cells (the centre cell of an odd-sized maze)."""
    w, h = maze.width, maze.height
    xs = [w // 2 - 1, w // 2] if w % 2 == 0 else [w // 2]
    ys = [h // 2 - 1, h // 2] if h % 2 == 0 else [h // 2]
    return [(x, y) for y in ys for x in xs]


def connected(maze: Maze) -> bool:
    """All four corners and every goal cell reachable from the start corner (south-west)."""
    seen = reachable(maze, [(0, maze.height - 1)])
    w, h = maze.width, maze.height
    corners = [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)]
    return all(seen[y, x] for x, y in corners + goal_cells(maze))


@dataclass(frozen=True)
class Selection:
    """What :func:`select` kept (names, in candidate order) and why it dropped each other candidate."""

    kept: tuple[str, ...]
    dropped: tuple[tuple[str, str], ...]


def select(candidates: Sequence[tuple[str, Maze]], excluded: Sequence[tuple[str, Maze]], *, size: int = 16,
           min_walls: int = MIN_WALLS) -> Selection:
    """Apply the evaluation set's rule (module docstring) to ``(name, maze)`` candidates.

    The result depends on the candidates' names and walls only: they are taken in name order (ties, i.e. one
    name twice, are an error), so the input's order does not matter.
    """
    names = [n for n, _ in candidates]
    if len(set(names)) != len(names):
        raise ValueError("candidate names must be unique")
    ordered = sorted(candidates, key=lambda c: c[0])
    dropped: list[tuple[str, str]] = []
    fit = []
    for name, m in ordered:
        if (m.width, m.height) != (size, size):
            dropped.append((name, f"{m.width}x{m.height}, not {size}x{size}"))
        elif not connected(m):
            dropped.append((name, "a corner or the goal is not reachable from the start"))
        else:
            fit.append((name, m))
    ex = [m for _, m in excluded if (m.width, m.height) == (size, size)]
    ex_names = [n for n, m in excluded if (m.width, m.height) == (size, size)]
    near_ex = distances([m for _, m in fit], ex)
    within = distances([m for _, m in fit], [m for _, m in fit])
    kept: list[int] = []
    for i, (name, _) in enumerate(fit):
        if ex and (j := int(np.argmin(near_ex[i]))) is not None and near_ex[i, j] <= min_walls:
            dropped.append((name, f"{int(near_ex[i, j])} walls from excluded maze {ex_names[j]}"))
            continue
        if kept and (j := min(kept, key=lambda k: (within[i, k], k))) is not None and within[i, j] <= min_walls:
            dropped.append((name, f"{int(within[i, j])} walls from {fit[j][0]}, kept before it"))
            continue
        kept.append(i)
    return Selection(tuple(fit[i][0] for i in kept), tuple(sorted(dropped)))
