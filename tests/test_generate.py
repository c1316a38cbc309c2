"""world.generate: seeded, connected, perfect when asked, and readable back as the same maze."""

from __future__ import annotations

import numpy as np
import pytest

from world.generate import generate_maze, generate_walls
from world.maze import parse_maze, reachable, render_ascii


def _open_edges(walls: np.ndarray) -> int:
    h, w = walls.shape
    east = sum(1 for y in range(h) for x in range(w - 1) if not walls[y, x] & 2)
    south = sum(1 for y in range(h - 1) for x in range(w) if not walls[y, x] & 4)
    return east + south


@pytest.mark.parametrize("w,h,seed", [(1, 1, 0), (8, 8, 1), (16, 16, 2), (5, 11, 3), (64, 64, 4)])
def test_a_perfect_maze_is_a_spanning_tree(w, h, seed):
    m = generate_maze(w, h, seed=seed)
    assert reachable(m, [(0, 0)]).all()
    assert _open_edges(m.walls) == w * h - 1  # connected with W H - 1 edges: a tree


@pytest.mark.parametrize("seed", range(5))
def test_loops_add_edges_and_keep_everything_reachable(seed):
    m = generate_maze(16, 16, seed=seed, loops=0.2)
    assert reachable(m, [(0, 0)]).all()
    assert _open_edges(m.walls) > 16 * 16 - 1


def test_the_same_seed_gives_the_same_maze_and_another_seed_another():
    assert np.array_equal(generate_walls(16, 16, seed=7), generate_walls(16, 16, seed=7))
    assert not np.array_equal(generate_walls(16, 16, seed=7), generate_walls(16, 16, seed=8))


def test_walls_are_consistent_and_the_text_round_trips_to_the_same_id():
    m = generate_maze(12, 9, seed=5, loops=0.1)
    back = parse_maze(render_ascii(m), name=m.name)
    assert np.array_equal(back.walls, m.walls)
    assert back.sha256 == m.sha256


@pytest.mark.parametrize("bad", [dict(width=0, height=4), dict(width=4, height=4, loops=1.5)])
def test_bad_arguments_are_refused(bad):
    with pytest.raises(ValueError):
        generate_walls(bad.pop("width"), bad.pop("height"), seed=1, **bad)
