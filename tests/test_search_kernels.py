"""The grid searches' C kernels (swarm.robot.kernels_search_c) against their pure-Python references: exact
equality, tie orders and early stops included, on random known maps (partial knowledge, blocked cells,
sources on borders, unreachable targets, 1x1 and 64x64 maps), with the kernels on and off; that the kernels,
not a fallback, answer when they are on; and whole episodes digested both ways."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm.robot import kernels, search
from swarm.robot.search import (
    GoalField,
    bfs,
    bfs_flat,
    bfs_flat_reference,
    bfs_to_sources,
    bfs_to_sources_reference,
    bfs_tree,
    closer_count,
    closer_count_reference,
    distances_to_sources,
    first_move,
    nearest_unvisited,
    nearest_unvisited_reference,
)
from tests.conftest import skip_without_kernels
from tests.test_hot_paths import play


@pytest.fixture
def compiled(monkeypatch):
    """The kernels on, and every pure-Python reference and csgraph path made to fail: what answers is C."""
    kernels.set_enabled(True)
    if kernels.load() is None:
        skip_without_kernels()

    def refuse(*args, **kwargs):
        raise AssertionError("a reference ran where the kernel should have answered")

    for name in ("bfs_flat_reference", "bfs_to_sources_reference", "nearest_unvisited_reference",
                 "closer_count_reference", "_traverse"):
        monkeypatch.setattr(search, name, refuse)
    yield
    kernels.set_enabled(True)


#: Map sizes: the smallest, thin ones, the contest's, and a large one.
SIZES = [(1, 1), (1, 7), (9, 1), (2, 2), (5, 4), (16, 16), (32, 32), (64, 64)]


def _case(rng, W, H):
    """A random known map: walls (with the border's walls or not), partial knowledge, visited cells,
    blocked cells (repeats, the source itself, border cells), a source often on a border."""
    n = W * H
    walls = rng.integers(0, 16, n).astype(np.uint8)
    if rng.random() < 0.5:  # sparse walls: long corridors and rooms, many ties
        walls &= rng.integers(0, 16, n).astype(np.uint8) & rng.integers(0, 16, n).astype(np.uint8)
    sensed = rng.random(n) < rng.choice([0.3, 0.8, 1.0])
    visited = sensed & (rng.random(n) < rng.random())
    if rng.random() < 0.5:
        src = int(rng.choice([0, W - 1, n - W, n - 1, int(rng.integers(n))]))
    else:
        src = int(rng.integers(n))
    blocked = rng.choice(n, int(rng.integers(0, min(n, 9) + 1)), replace=True).tolist()
    if rng.random() < 0.2:
        blocked.append(src)
    return walls, sensed, visited, src, blocked


def _cases(seed, per_size=12):
    rng = np.random.default_rng(seed)
    for W, H in SIZES:
        for _ in range(per_size):
            yield (W, H, *_case(rng, W, H))


def test_single_source_searches_equal_the_reference(either):
    for W, H, walls, sensed, _, src, blocked in _cases(1):
        n = W * H
        for blk in (blocked, set(blocked), (), [b for b in blocked if b != src]):
            ref = bfs_flat_reference(walls.tolist(), sensed.tolist(), W, H, src, blk)
            got = bfs_flat(walls.tolist(), sensed.tolist(), W, H, src, blk)
            assert got == ref
            assert all(type(v) is int for v in got[0] + got[1])
            assert bfs_flat(walls.tobytes(), sensed.tobytes(), W, H, src, blk) == ref
            dist, first = bfs(walls, sensed, W, H, src, blk)
            assert dist.dtype == first.dtype == np.int64
            assert (dist.tolist(), first.tolist()) == ref
            d, tree = bfs_tree(walls, sensed, W, H, src, blk)
            assert d.dtype == np.int64 and tree.dtype == np.int32
            assert d.tolist() == ref[0]
            assert [first_move(tree, src, c, W) for c in range(n)] == ref[1]


def test_the_compiled_tree_is_csgraphs_tree():
    kernels.set_enabled(False)
    try:
        want = [bfs_tree(walls, sensed, W, H, src, blk) for W, H, walls, sensed, _, src, blk in _cases(2)]
    finally:
        kernels.set_enabled(True)
    if kernels.load() is None:
        skip_without_kernels()
    got = [bfs_tree(walls, sensed, W, H, src, blocked) for W, H, walls, sensed, _, src, blocked in _cases(2)]
    for (d0, p0), (d1, p1) in zip(want, got):
        assert d0.tolist() == d1.tolist() and p0.dtype == p1.dtype and p0.tolist() == p1.tolist()


def test_the_kernels_answer_without_a_reference(compiled):
    for W, H, walls, sensed, visited, src, blocked in _cases(3, per_size=3):
        n = W * H
        bfs_flat(walls.tolist(), sensed.tolist(), W, H, src, blocked)
        bfs(walls, sensed, W, H, src, blocked)
        bfs_tree(walls, sensed, W, H, src, blocked)
        bfs_to_sources(walls.tolist(), sensed.tolist(), W, H, blocked)
        distances_to_sources(walls, sensed, W, H, np.array(blocked, dtype=np.int64))
        nearest_unvisited(walls.tobytes(), sensed.tobytes(), visited.tolist(), W, H, src, blocked, keep=n - 1)
        closer_count(walls.tolist(), sensed.tolist(), W, H, src, 5, [1] * n, [0] * n, 10**6, [0] * n, 1)


def test_multi_source_distances_equal_the_reference(either):
    for W, H, walls, sensed, _, src, blocked in _cases(4):
        n = W * H
        border = [c for c in (0, W - 1, n - W, n - 1)]
        for sources in (blocked, [src], border, [], set(blocked)):
            ref = bfs_to_sources_reference(walls.tolist(), sensed.tolist(), W, H, sources)
            assert bfs_to_sources(walls.tolist(), sensed.tolist(), W, H, sources) == ref
            arr = np.array(sorted(sources), dtype=np.int64)
            want = bfs_to_sources_reference(walls.tolist(), sensed.tolist(), W, H, arr.tolist())
            got = distances_to_sources(walls, sensed, W, H, arr)
            assert got.dtype == np.int64 and got.tolist() == want
            assert distances_to_sources(walls, sensed, W, H, arr.astype(np.int32)).tolist() == want


def test_the_early_stopping_search_equals_the_reference(either):
    for W, H, walls, sensed, visited, src, blocked in _cases(5, per_size=20):
        n = W * H
        unvisited = np.flatnonzero(~visited).tolist()
        keeps = [None, src, n - 1, 0] + blocked[:1] + unvisited[:1] + unvisited[-1:]
        for keep in keeps:
            for blk in (blocked, ()):
                lists = walls.tolist(), sensed.tolist(), visited.tolist()
                ref = nearest_unvisited_reference(*lists, W, H, src, blk, keep)
                got = nearest_unvisited(walls.tolist(), sensed.tolist(), visited.tolist(), W, H, src, blk,
                                        keep)
                assert got == ref
                assert nearest_unvisited(walls.tobytes(), sensed.tobytes(), visited.tobytes(), W, H, src, blk,
                                         keep) == ref


def test_the_early_stopping_search_finds_nothing_on_an_explored_or_closed_map(either):
    W, H = 6, 5
    n = W * H
    walls = [15] * n  # every cell walled in: nothing reachable
    sensed = [True] * n
    visited = [c % 2 == 0 for c in range(n)]
    for keep in (None, 1, 2):
        assert nearest_unvisited(walls, sensed, visited, W, H, 0, (), keep) == (None, -1, 0)
        assert nearest_unvisited([0] * n, sensed, bytes(n * [1]), W, H, 0, (), keep) == (None, -1, 0)


def test_the_backward_count_equals_the_reference(either):
    rng = np.random.default_rng(6)
    for W, H, walls, sensed, _, src, blocked in _cases(7):
        n = W * H
        before = [0] * n
        at = [0] * n
        for c in rng.choice(n, int(rng.integers(0, 12)), replace=True).tolist():
            before[c] += 1
            if rng.random() < 0.5:
                at[c] += 1
        for target in (src, 0, n - 1):
            for depth in (-1, 0, 1, 2, 7, 3 * n):
                for limit in (0, 1, 2, 5, 10**6):
                    ref = closer_count_reference(walls.tolist(), sensed.tolist(), W, H, target, depth, before,
                                                 at, limit, [0] * n, 1)
                    seen = [0] * n
                    got = closer_count(walls.tolist(), sensed.tolist(), W, H, target, depth, before, at,
                                       limit, seen, 1)
                    assert got == ref


def test_a_list_changed_in_place_is_searched_as_it_is_now(either):
    # The kernels keep a list's bytes between calls; one changed in place must not be answered from them.
    W, H = 4, 1
    walls, sensed = [0] * 4, [True] * 4
    before, at = [0, 0, 0, 1], [0] * 4
    assert closer_count(walls, sensed, W, H, 0, 3, before, at, 10, [0] * 4, 1) == 0
    before[1] = 2
    assert closer_count(walls, sensed, W, H, 0, 3, before, at, 10, [0] * 4, 2) == 2
    walls[0] = 2  # a wall east of cell 0: nothing reaches it from the east
    assert bfs_flat(walls, sensed, W, H, 0)[0] == [0, -1, -1, -1]
    assert closer_count(walls, sensed, W, H, 0, 3, before, at, 10, [0] * 4, 3) == 2
    walls[1] = 8  # ...and cell 1 cannot move west into it
    assert closer_count(walls, sensed, W, H, 0, 3, before, at, 10, [0] * 4, 4) == 0


def test_inputs_a_kernel_declines_get_the_references_answer(either):
    W, H = 3, 3
    n = W * H
    walls, sensed = [0] * n, [True] * n
    # counts above a byte, a negative blocked index (Python's wrap-around), a one-shot iterator of blocked
    # cells, a walls list of numpy ints
    before = [0, 300, 0, 0, 0, 0, 0, 0, 0]
    assert closer_count(walls, sensed, W, H, 0, 2, before, [0] * n, 10**6, [0] * n, 1) == 300
    assert bfs_flat(walls, sensed, W, H, 0, [-1]) == bfs_flat_reference(walls, sensed, W, H, 0, [-1])
    want = bfs_flat_reference(walls, sensed, W, H, 0, iter([4]))
    assert bfs_flat(walls, sensed, W, H, 0, iter([4])) == want
    assert nearest_unvisited(walls, sensed, [True] * (n - 1) + [False], W, H, 0, iter([5])) == \
        nearest_unvisited_reference(walls, sensed, [True] * (n - 1) + [False], W, H, 0, iter([5]))
    assert bfs_flat([np.int64(0)] * n, sensed, W, H, 4) == bfs_flat_reference(walls, sensed, W, H, 4)
    with pytest.raises(IndexError):
        bfs_flat(walls, sensed, W, H, n)


def test_a_goal_field_built_in_c_is_the_pythons(either):
    for W, H, walls, sensed, _, src, _ in _cases(8):
        n = W * H
        for goal in (0, n - 1, src, (src + 1) % n):
            field = GoalField(walls.tobytes(), sensed.tobytes(), W, H, goal, src)
            kernels.set_enabled(False)
            try:
                ref = GoalField(walls.tobytes(), sensed.tobytes(), W, H, goal, src)
            finally:
                kernels.set_enabled(either == "compiled")
            assert (field.dist, field.limit) == (ref.dist, ref.limit)


@pytest.mark.parametrize("sid", ["dfs-v3", "utility-v1", "minpos-v1", "nearest-v1", "frontier-v1"])
@pytest.mark.parametrize("maze,robots,seed,ticks", [("japan2016hef", 16, 3, 60), ("2013japan", 4, 1, 120)])
def test_an_episode_plays_the_same_with_the_kernels_on_and_off(sid, maze, robots, seed, ticks):
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=0.05, seed=seed)
    kernels.set_enabled(True)
    if kernels.load() is None:
        skip_without_kernels()
    on = play(settings, ticks)
    kernels.set_enabled(False)
    try:
        off = play(settings, ticks)
    finally:
        kernels.set_enabled(True)
    assert on == off


_LARGE_MAP_ROBOT = """
import sys
import numpy as np
from swarm.robot.agent import Agent
from swarm.robot import search
agent = Agent(0, 4, 64, 64, "frontier", 1)
walls, sensed = np.zeros(64 * 64, dtype=np.uint8), np.ones(64 * 64, dtype=bool)
search.bfs(walls, sensed, 64, 64, 0)
search.distances_to_sources(walls, sensed, 64, 64, np.array([5, 99]))
search.bfs_flat(walls.tolist(), sensed.tolist(), 64, 64, 0)
print("scipy" in sys.modules)
"""


@pytest.mark.parametrize("on", [True, False], ids=["kernels-on", "kernels-off"])
def test_a_robot_on_a_large_map_imports_scipy_only_without_the_kernels(on):
    # scipy costs each robot process about 24 MB of RSS; with the kernels no search needs it.
    kernels.set_enabled(True)
    if on and kernels.load() is None:
        skip_without_kernels()
    env = {**os.environ, "MAZESWARM_KERNELS": "1" if on else "0"}
    out = subprocess.run([sys.executable, "-c", _LARGE_MAP_ROBOT], env=env, capture_output=True, text=True,
                         timeout=120, cwd=Path(__file__).resolve().parents[1], check=True)
    assert out.stdout.split() == [str(not on)]
