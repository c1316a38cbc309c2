"""swarm.team.components (scipy's connected components) equals a plain breadth-first labelling."""

from __future__ import annotations

from collections import deque

import numpy as np

from swarm import grid
from swarm.team import components
from world.generate import generate_walls


def _reference(walls: np.ndarray) -> np.ndarray:
    rows = np.asarray(walls).tolist()
    H, W = len(rows), len(rows[0])
    label = [[-1] * W for _ in range(H)]
    n = 0
    for y0 in range(H):
        for x0 in range(W):
            if label[y0][x0] >= 0:
                continue
            label[y0][x0] = n
            queue = deque([(x0, y0)])
            while queue:
                x, y = queue.popleft()
                for dx, dy, bit in grid.DIRS.values():
                    nx, ny = x + dx, y + dy
                    if not rows[y][x] & bit and 0 <= nx < W and 0 <= ny < H and label[ny][nx] < 0:
                        label[ny][nx] = n
                        queue.append((nx, ny))
            n += 1
    return np.array(label, dtype=np.int64)


def test_components_label_regions_in_row_major_order_like_a_breadth_first_search():
    rng = np.random.default_rng(0)
    for i in range(200):
        walls = generate_walls(int(rng.integers(1, 12)), int(rng.integers(1, 12)), seed=i, loops=0.1)
        H, W = walls.shape
        for _ in range(int(rng.integers(0, 25))):  # cut the maze into pockets, walls kept symmetric
            x, y = int(rng.integers(W)), int(rng.integers(H))
            if x + 1 < W:
                walls[y, x] |= grid.E
                walls[y, x + 1] |= grid.W
            if y + 1 < H:
                walls[y, x] |= grid.S
                walls[y + 1, x] |= grid.N
        assert np.array_equal(components(walls), _reference(walls)), i
