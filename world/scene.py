"""What a mazeswarm recording shows, independent of Rerun: entity paths, colours, draw order, and the pure
helpers that turn the world's state into pictures (robot colours, the coverage classes of each cell, merged
wall segments). Numpy only; :mod:`world.recording` logs these with Rerun.

Coordinates are in cell units: cell ``(x, y)`` (``x`` = column west to east, ``y`` = row north to south)
occupies ``[x, x + 1] x [y, y + 1]``.
"""

from __future__ import annotations

import colorsys
from collections.abc import Mapping
from typing import Final

import numpy as np

from swarm.grid import E as WALL_E
from swarm.grid import N as WALL_N
from swarm.grid import S as WALL_S
from swarm.grid import W as WALL_W

# Entity paths.
ENT_MAZE: Final = "maze"
ENT_WALLS: Final = "maze/walls"
ENT_COVERAGE: Final = "maze/coverage"
ENT_ROBOTS: Final = "maze/robots"
ENT_TRAILS: Final = "maze/trails"
ENT_LINKS: Final = "maze/links"
ENT_COVERAGE_SERIES: Final = "metrics/coverage"
ENT_OVERLAP_SERIES: Final = "metrics/overlap"
COMM_PREFIX: Final = "comm"
TIMELINE: Final = "tick"

# A fixed palette of well-separated colours (Kelly / Tableau inspired), readable on Rerun's dark
# background. Robots beyond its length get golden-angle hues.
_BASE_PALETTE: Final[tuple[tuple[int, int, int], ...]] = (
    (31, 119, 255),  # blue
    (255, 127, 14),  # orange
    (44, 200, 44),  # green
    (235, 40, 40),  # red
    (170, 110, 230),  # purple
    (0, 210, 210),  # cyan
    (255, 215, 0),  # yellow
    (240, 100, 200),  # pink
    (140, 86, 75),  # brown
    (188, 220, 34),  # lime
    (0, 128, 128),  # teal
    (255, 170, 120),  # peach
    (100, 100, 255),  # indigo
    (128, 0, 64),  # maroon
    (150, 255, 180),  # mint
    (200, 150, 0),  # ochre
)
OVERLAP_COLOR: Final[tuple[int, int, int, int]] = (245, 245, 245, 255)
UNVISITED_COLOR: Final[tuple[int, int, int, int]] = (0, 0, 0, 0)
DEAD_COLOR: Final[tuple[int, int, int, int]] = (120, 120, 120, 255)
WALL_COLOR: Final[tuple[int, int, int, int]] = (200, 205, 215, 255)
LINK_OK_COLOR: Final[tuple[int, int, int, int]] = (60, 230, 90, 220)
LINK_DROP_COLOR: Final[tuple[int, int, int, int]] = (240, 50, 50, 220)
COVERAGE_SERIES_COLOR: Final[tuple[int, int, int]] = (60, 200, 90)
OVERLAP_SERIES_COLOR: Final[tuple[int, int, int]] = (255, 140, 30)
COMM_COLORS: Final[Mapping[str, tuple[int, int, int]]] = {
    "sent": (90, 160, 255),
    "delivered": (60, 210, 90),
    "dropped_range": (255, 170, 40),
    "dropped_loss": (235, 60, 60),
}

# 2D draw order: higher is drawn on top.
DRAW_COVERAGE: Final = 0.0
DRAW_WALLS: Final = 10.0
DRAW_TRAILS: Final = 20.0
DRAW_LINKS: Final = 25.0
DRAW_ROBOTS: Final = 30.0

COVERAGE_OPACITY: Final = 0.55
WALL_RADIUS: Final = 0.05
TRAIL_RADIUS: Final = 0.06
LINK_RADIUS: Final = 0.035
ROBOT_RADIUS: Final = 0.3


def robot_color(k: int) -> tuple[int, int, int]:
    """Returns the fixed display colour of robot ``k``.

    Args:
        k: Robot index, ``k >= 0``.

    Returns:
        An ``(r, g, b)`` triple of 0..255 ints; the first 16 robots get hand-picked distinct
        colours, later ones golden-angle hues.
    """
    if k < 0:
        raise ValueError(f"robot index must be >= 0, got {k}")
    if k < len(_BASE_PALETTE):
        return _BASE_PALETTE[k]
    j = k - len(_BASE_PALETTE)
    hue = (0.137 + j * 0.618033988749895) % 1.0
    sat = (0.55, 0.8, 0.95)[j % 3]
    val = (0.95, 0.75, 0.88)[(j // 3) % 3]
    r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
    return (round(r * 255), round(g * 255), round(b * 255))


def robot_palette(n: int) -> np.ndarray:
    """Returns the colours of robots ``0..n-1``.

    Args:
        n: Number of robots.

    Returns:
        ``uint8`` array of shape ``(n, 4)`` (RGBA, opaque).
    """
    out = np.full((n, 4), 255, dtype=np.uint8)
    for k in range(n):
        out[k, :3] = robot_color(k)
    return out


def coverage_classes(visited: np.ndarray) -> np.ndarray:
    """Maps per-robot visit masks to coverage class ids.

    Args:
        visited: Boolean array of shape ``(N, H, W)``; ``visited[k, y, x]`` is true when robot
            ``k`` has visited cell ``(x, y)``.

    Returns:
        Array of shape ``(H, W)`` (``uint8``, or ``uint16`` when ``N + 1 > 255``) with ``0`` for
        unvisited cells, ``1 + k`` for cells visited by robot ``k`` only and ``N + 1`` for cells
        visited by two or more robots.

    Raises:
        ValueError: If ``visited`` is not three-dimensional.
    """
    v = np.asarray(visited)
    if v.ndim != 3:
        raise ValueError(f"visited must have shape (N, H, W), got {v.shape}")
    n, h, w = v.shape
    dtype = np.uint8 if n + 1 <= np.iinfo(np.uint8).max else np.uint16
    if n == 0:
        return np.zeros((h, w), dtype=dtype)
    # One float32 matrix product gives, per cell, the visit count and the sum of 1 + k over
    # visitors (= the owner's class id when the count is 1); exact for n < 2**24 and much faster
    # than argmax over the robot axis for many robots.
    flat = v.reshape(n, h * w).astype(bool, copy=False).astype(np.float32)
    weights = np.ones((2, n), dtype=np.float32)
    weights[1] = np.arange(1, n + 1, dtype=np.float32)
    count, owner = weights @ flat
    out = np.where(count >= 2, np.float32(n + 1), owner)
    return out.reshape(h, w).astype(dtype)


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Finds runs of ``True`` along the last axis of a 2D mask.

    Args:
        mask: Boolean array of shape ``(R, L)``.

    Returns:
        ``(row, start, stop)`` arrays: row ``row[i]`` is true on ``[start[i], stop[i])``.
    """
    r, length = mask.shape
    padded = np.zeros((r, length + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    d = np.diff(padded, axis=1)
    rows_s, starts = np.nonzero(d == 1)
    rows_e, stops = np.nonzero(d == -1)
    # np.nonzero is row-major, so starts and stops pair up in order.
    assert np.array_equal(rows_s, rows_e)
    return rows_s, starts, stops


def merged_wall_segments(walls: np.ndarray) -> np.ndarray:
    """Turns a wall bitmask grid into merged straight wall segments in cell units.

    A wall between two cells counts when either side reports it. Collinear adjacent wall pieces
    are merged into one segment.

    Args:
        walls: ``uint8`` array of shape ``(H, W)``; bits N=1, E=2, S=4, W=8 per cell.

    Returns:
        ``float32`` array of shape ``(M, 2, 2)``: segment ``i`` runs from ``out[i, 0]`` to
        ``out[i, 1]``, points as ``(x, y)``.

    Raises:
        ValueError: If ``walls`` is not two-dimensional.
    """
    w = np.asarray(walls)
    if w.ndim != 2:
        raise ValueError(f"walls must have shape (H, W), got {w.shape}")
    h, wd = w.shape
    w = w.astype(np.uint8, copy=False)
    # Horizontal grid lines y = 0..H, pieces [x, x+1].
    horiz = np.zeros((h + 1, wd), dtype=bool)
    horiz[:h] |= (w & WALL_N) != 0
    horiz[1:] |= (w & WALL_S) != 0
    # Vertical grid lines x = 0..W, pieces [y, y+1]; transpose so runs go along the last axis.
    vert = np.zeros((h, wd + 1), dtype=bool)
    vert[:, :wd] |= (w & WALL_W) != 0
    vert[:, 1:] |= (w & WALL_E) != 0
    hy, hx0, hx1 = _runs(horiz)
    vx, vy0, vy1 = _runs(vert.T)
    segs = np.empty((hy.size + vx.size, 2, 2), dtype=np.float32)
    nh = hy.size
    segs[:nh, 0, 0] = hx0
    segs[:nh, 0, 1] = hy
    segs[:nh, 1, 0] = hx1
    segs[:nh, 1, 1] = hy
    segs[nh:, 0, 0] = vx
    segs[nh:, 0, 1] = vy0
    segs[nh:, 1, 0] = vx
    segs[nh:, 1, 1] = vy1
    return segs
