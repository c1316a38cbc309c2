"""Seeded maze generator: perfect mazes (a spanning tree of the grid) and mazes with loops, any size.

The contest collections stop at 32x32 and hold few perfect mazes; tests and benchmarks need more of both
(property tests over hundreds of mazes, a 64x64 maze for large swarms). Pure: numpy only, no I/O.

``generate_maze(w, h, seed=s, loops=p)`` carves a spanning tree with an iterative randomised depth-first
search (the "recursive backtracker": long corridors, many dead ends, like micromouse mazes), then removes each
remaining interior wall with probability ``p`` (``p = 0``: a perfect maze, exactly one path between any two
cells; ``p > 0``: loops). Every cell is reachable from every other. The same arguments give the same maze on
every machine (numpy's PCG64 stream).
"""

from __future__ import annotations

import hashlib

import numpy as np

from swarm.grid import DIRS, OPPOSITE_BIT
from world.maze import Maze, render_ascii

_ALL = 1 | 2 | 4 | 8


def generate_walls(width: int, height: int, *, seed: int, loops: float = 0.0) -> np.ndarray:
    """The wall bitmask (H, W) of a generated maze (see the module docstring).

    Raises:
        ValueError: A size below 1 or a ``loops`` probability outside [0, 1].
    """
    if not (isinstance(width, int) and isinstance(height, int)) or width < 1 or height < 1:
        raise ValueError(f"maze size must be positive integers, got {width!r} x {height!r}")
    if not 0.0 <= loops <= 1.0:
        raise ValueError(f"loops must be a probability in [0, 1], got {loops!r}")
    rng = np.random.default_rng(seed)
    walls = np.full((height, width), _ALL, dtype=np.uint8)
    seen = np.zeros((height, width), dtype=bool)
    moves = list(DIRS.values())
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:  # each cell is pushed once and popped once: 2 W H iterations at most
        x, y = stack[-1]
        options = [(x + dx, y + dy, bit) for dx, dy, bit in moves
                   if 0 <= x + dx < width and 0 <= y + dy < height and not seen[y + dy, x + dx]]
        if not options:
            stack.pop()
            continue
        nx, ny, bit = options[int(rng.integers(len(options)))]
        walls[y, x] &= _ALL ^ bit
        walls[ny, nx] &= _ALL ^ OPPOSITE_BIT[bit]
        seen[ny, nx] = True
        stack.append((nx, ny))
    if loops > 0.0:
        # Interior walls east and south of each cell, in row-major order, one draw each.
        for y in range(height):
            for x in range(width):
                for dx, dy, bit in ((1, 0, 2), (0, 1, 4)):
                    nx, ny = x + dx, y + dy
                    if nx < width and ny < height and walls[y, x] & bit and rng.random() < loops:
                        walls[y, x] &= _ALL ^ bit
                        walls[ny, nx] &= _ALL ^ OPPOSITE_BIT[bit]
    return walls


def generate_maze(width: int, height: int | None = None, *, seed: int, loops: float = 0.0,
                  name: str | None = None) -> Maze:
    """A generated maze as a :class:`world.maze.Maze`; its sha256 is that of its tcp4me text
    (``render_ascii``), so writing it to a file and reading it back gives the same maze id.

    Args:
        width: Columns W.
        height: Rows H (default: W).
        seed: The generator's seed.
        loops: Probability of removing each interior wall the spanning tree left (0: a perfect maze).
        name: The maze's name (default ``gen-WxH-s{seed}`` plus ``-l{loops}`` with loops).
    """
    height = width if height is None else height
    walls = generate_walls(width, height, seed=seed, loops=loops)
    if name is None:
        name = f"gen-{width}x{height}-s{seed}" + (f"-l{loops:g}" if loops else "")
    blank = Maze(name=name, walls=walls, source=f"generated:{name}", sha256="0" * 64)
    text = render_ascii(blank)
    return Maze(name=name, walls=walls, source=f"generated:{name}",
                sha256=hashlib.sha256(text.encode()).hexdigest())
