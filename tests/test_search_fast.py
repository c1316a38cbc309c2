"""The compiled searches and the vectorised merge against their plain references: exact equality, tie orders
included, on random known-maps (random walls, sensed flags, blocked cells and sources) and maze-like ones,
with csgraph's traversal loop called directly and through its public function (the fallback for another
scipy)."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from swarm.robot import search
from swarm.robot.knowledge import KnownMap
from swarm.robot.search import (
    bfs,
    bfs_flat,
    bfs_flat_reference,
    bfs_to_sources,
    bfs_to_sources_reference,
    bfs_tree,
    distances_to_sources,
    first_move,
)
from swarm.robot.strategies.commrl import CommRL, encode
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategies.frontier import Frontier
from world.maze import load_maze


@pytest.fixture(params=["fifo", "public", "python"])
def path(request, monkeypatch):
    """csgraph's loop called directly, its public function, or the pure-Python path small maps take."""
    if request.param == "fifo" and search.load_csgraph()[2] is None:
        pytest.skip("this scipy has no csgraph traversal loop to call directly")
    monkeypatch.setattr(search, "USE_FIFO", request.param == "fifo")
    monkeypatch.setattr(search, "PYTHON_BELOW", 10**9 if request.param == "python" else 0)
    return request.param


def _packed_equals_one_by_one(fast, slow, msgs) -> bool:
    """Feed one batch to ``fast`` packed and to ``slow`` one message at a time; both must end in the same
    state (a batch the packed path refuses goes one by one). Whether the packed path took it."""
    rejected = _one_by_one(slow, msgs)
    if fast.receive_packed(msgs):
        assert rejected == 0, "a batch with a bad message must go one by one"
        taken = True
    else:
        assert _one_by_one(fast, msgs) == rejected
        taken = False
    assert _state(fast) == _state(slow)
    return taken


def _random_walk_case(rng, maze_like=False):
    """A random search case for the walkers' planners, as lists: (W, H, walls, sensed, visited, src,
    blocked). The draws are in a fixed order, so a seed gives the same case to every test that uses it."""
    W, H, walls, sensed = _random_map(rng, maze_like)
    n = W * H
    walls, sensed = walls.tolist(), sensed.tolist()
    visited = (rng.random(n) < rng.random()).tolist()
    src = int(rng.integers(n))
    blocked = rng.choice(n, int(rng.integers(0, 9)), replace=True).tolist()
    return W, H, walls, sensed, visited, src, blocked


def _random_map(rng, maze_like=False):
    if maze_like:
        walls2d = load_maze(str(rng.choice(["2013japan", "japan2016hef"]))).walls
        H, W = walls2d.shape
        walls = walls2d.ravel().astype(np.uint8)
    else:
        W, H = (int(v) for v in rng.integers(1, 20, 2))
        walls = rng.integers(0, 16, W * H).astype(np.uint8)
    sensed = rng.random(W * H) < rng.random()
    return W, H, walls, sensed


@pytest.mark.parametrize("maze_like", [False, True])
def test_single_source_search_equals_the_fifo_reference(path, maze_like):
    rng = np.random.default_rng(11 + maze_like)
    for _ in range(150 if not maze_like else 30):
        W, H, walls, sensed = _random_map(rng, maze_like)
        n = W * H
        src = int(rng.integers(n))
        blocked = rng.choice(n, int(rng.integers(0, 9)), replace=True).tolist()
        ref = bfs_flat_reference(walls.tolist(), sensed.tolist(), W, H, src, blocked)
        assert bfs_flat(walls.tolist(), sensed.tolist(), W, H, src, blocked) == ref
        dist, first = bfs(walls, sensed, W, H, src, blocked)
        assert (dist.tolist(), first.tolist()) == ref
        d, tree = bfs_tree(walls, sensed, W, H, src, blocked)
        assert d.tolist() == ref[0]
        assert [first_move(tree, src, c, W) for c in range(n)] == ref[1]


@pytest.mark.parametrize("maze_like", [False, True])
def test_multi_source_distances_equal_the_reference(path, maze_like):
    rng = np.random.default_rng(23 + maze_like)
    for _ in range(150 if not maze_like else 30):
        W, H, walls, sensed = _random_map(rng, maze_like)
        n = W * H
        sources = rng.choice(n, int(rng.integers(0, 12)), replace=True).tolist()
        ref = bfs_to_sources_reference(walls.tolist(), sensed.tolist(), W, H, sources)
        assert bfs_to_sources(walls.tolist(), sensed.tolist(), W, H, sources) == ref
        assert distances_to_sources(walls, sensed, W, H, np.array(sources, dtype=np.int64)).tolist() == ref


def test_ties_go_to_north_east_south_west_in_that_order(path):
    # An open 3x3 room: the far corner (2, 2) from (0, 0) is reached first via EAST (E before S), the cell
    # south-west of the centre via... every tie is the FIFO's.
    walls = np.zeros(9, dtype=np.uint8)
    sensed = np.ones(9, dtype=bool)
    dist, first = bfs(walls, sensed, 3, 3, 0)
    assert dist.tolist() == [0, 1, 2, 1, 2, 3, 2, 3, 4]
    assert first[8] == 2 and first[4] == 2  # EAST
    dist, first = bfs(walls, sensed, 3, 3, 8)
    assert first[0] == 1  # NORTH before WEST


def _dfs(n=8, W=6, H=5, seed=0):
    return DFS(0, n, W, H, np.random.default_rng(seed), {})


def _one_by_one(strategy, msgs):
    rejected = 0
    for src, payload in msgs:
        try:
            strategy.receive(src, msgpack.unpackb(payload, raw=False))
        except (ValueError, TypeError, KeyError, IndexError, OverflowError):
            rejected += 1
    return rejected


def _state(s):
    m = s.map
    return (m.walls.tobytes(), m.sensed.tobytes(), m.visited.tobytes(), list(s.teammates.items()),
            list(getattr(s, "targets", {}).items()), list(getattr(s, "_intents", {}).items()),
            s.Q.tobytes() if hasattr(s, "Q") else b"")


def _batches(rng, W, H, kind):
    """Random message batches: mostly true, some contradictory, duplicated, malformed or garbage."""
    maze = rng.integers(0, 16, (H, W))
    for _ in range(200):
        msgs = []
        for _ in range(int(rng.integers(0, 8))):
            src = int(rng.integers(1, 8))
            x = int(rng.integers(-1, W + 1)) if rng.random() < 0.05 else int(rng.integers(W))
            y = int(rng.integers(H))
            w = int(maze[y % H, x % W]) if rng.random() < 0.8 else int(rng.integers(-2, 18))
            if kind == "dfs":
                body = [x, y, w] if rng.random() < 0.9 else [x, y]
                if rng.random() < 0.03:
                    body = [x, True, w]
                payload = msgpack.packb(body)
            elif kind == "frontier":
                tx, ty = (int(rng.integers(W)), int(rng.integers(H))) if rng.random() < 0.7 else (-1, -1)
                payload = msgpack.packb([x, y, w, tx, ty, int(rng.integers(-1, 300))])
            else:
                q = rng.normal(size=4).round(2)
                legal = np.array([not w & b for b in (1, 2, 4, 8)]) if 0 <= w <= 15 else np.ones(4, bool)
                payload = msgpack.packb(encode(x % W, y, q, legal), use_bin_type=True)
            if rng.random() < 0.02:
                payload = payload[:-1]
            msgs.append((src, payload))
        yield msgs


@pytest.mark.parametrize("kind", ["dfs", "frontier", "commrl"])
def test_the_vectorised_merge_is_the_one_by_one_merge(kind):
    rng = np.random.default_rng({"dfs": 1, "frontier": 2, "commrl": 3}[kind])
    W, H = 6, 5
    make = {"dfs": DFS, "frontier": Frontier, "commrl": CommRL}[kind]
    fast, slow = (make(0, 8, W, H, np.random.default_rng(0), {}) for _ in range(2))
    taken = 0
    for t, msgs in enumerate(_batches(rng, W, H, kind)):
        fast.t = slow.t = t
        taken += _packed_equals_one_by_one(fast, slow, msgs)
    assert taken > 20  # the vectorised path is the common one


def test_a_mark_that_contradicts_the_map_falls_back_and_changes_nothing():
    s = _dfs()
    s.observe(0, 2, 2, 0b0101)
    before = _state(s)
    assert not s.receive_packed([(1, msgpack.packb([2, 2, 0b0001]))])
    assert _state(s) == before
    assert not s.receive_packed([(1, msgpack.packb([3, 2, 0b0000])), (2, msgpack.packb([3, 2, 0b0010]))])
    assert _state(s) == before


def test_known_map_merge_marks_senses_neighbours_as_sense_does():
    a, b = KnownMap(4, 3), KnownMap(4, 3)
    a.merge_marks(np.array([5, 6]), np.array([0b1010, 0b1000 | 0b0010]))
    for c, w in ((5, 0b1010), (6, 0b1010)):
        b.sense(c % 4, c // 4, w)
        b.mark(c % 4, c // 4)
    assert (a.walls == b.walls).all() and (a.sensed == b.sensed).all() and (a.visited == b.visited).all()
