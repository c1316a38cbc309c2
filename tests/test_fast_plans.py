"""The frontier planners' compiled searches (swarm.robot.kernels_ball_c, through swarm.robot.frontier_ball)
against the pure paths they must equal: the layer-by-layer search at every stop and layer, minpos-v1's
one-search rank-0 test and its rank loop, and whole episodes (every robot-tick's move and message, digested
as tests.test_hot_paths.play does) with the kernels on and off."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.robot import kernels
from swarm.robot.frontier_ball import (CompiledBall, FrontierBall, ball, distances, minpos_pick,
                                      nearest_sources, nearest_unexplored)
from swarm.robot.knowledge import KnownMap
from swarm.robot.search import bfs_flat_reference, closer_count, nearest_unvisited
from tests.test_fast_walkers import _episode_id
from tests.test_golden_large import MIXED
from tests.test_hot_paths import play
from tests.test_search_fast import _random_walk_case


def _known_map(W, H, walls, sensed, visited=None):
    m = KnownMap(W, H)
    m.walls[:] = np.asarray(walls, dtype=np.uint8).reshape(H, W)
    m.sensed[:] = np.asarray(sensed, dtype=bool).reshape(H, W)
    if visited is not None:
        m.visited[:] = np.asarray(visited, dtype=bool).reshape(H, W)
    return m


@pytest.mark.parametrize("maze_like", [False, True])
def test_the_compiled_ball_is_the_python_ball_at_every_stop(compiled, maze_like):
    rng = np.random.default_rng(70 + maze_like)
    for _ in range(300 if not maze_like else 60):
        W, H, walls, sensed, visited, src, blocked = _random_walk_case(rng, maze_like)
        m = _known_map(W, H, walls, sensed, visited)
        ref = FrontierBall(walls, sensed, visited, W, H, src, blocked)
        got = ball(m, src, blocked)
        assert isinstance(got, CompiledBall)

        def same():
            assert got.dist.tolist() == ref.dist and got.first.tolist() == ref.first
            assert got.frontier == ref.frontier and got.done == ref.done

        for cell in rng.integers(0, W * H, 3).tolist():  # stops in the middle of a layer
            assert got.reach(cell) == ref.reach(cell)
            same()
        depth = int(rng.integers(0, 6))
        got.grow(depth)
        ref.grow(depth)
        same()
        assert got.first_layer() == ref.first_layer()
        same()
        for (d1, cells1), (d2, cells2) in zip(ref.layers(), got.layers(), strict=True):
            assert (d1, cells1) == (d2, cells2)
            same()
        dist, first = got.complete()
        assert (dist.tolist(), first.tolist()) == ref.complete()
        assert (dist.tolist(), first.tolist()) == bfs_flat_reference(walls, sensed, W, H, src, blocked)
        fresh = FrontierBall(walls, sensed, visited, W, H, src, blocked)  # the first layer from the start
        layer = next(((d, cells) for d, cells in fresh.layers() if cells), None)
        assert ball(m, src, blocked).first_layer() == layer
        assert FrontierBall(walls, sensed, visited, W, H, src, blocked).first_layer() == layer


@pytest.mark.parametrize("maze_like", [False, True])
def test_the_compiled_nearest_unexplored_cell_and_distances_are_the_searches(compiled, maze_like):
    rng = np.random.default_rng(60 + maze_like)
    for _ in range(300 if not maze_like else 60):
        W, H, walls, sensed, visited, src, blocked = _random_walk_case(rng, maze_like)
        m = _known_map(W, H, walls, sensed, visited)
        assert distances(m, src).tolist() == bfs_flat_reference(walls, sensed, W, H, src)[0]
        # no goal to keep, its own cell, random cells (explored or not, reachable or not), a blocked one
        for keep in [None, src, *rng.integers(0, W * H, 3).tolist(), *blocked[:1]]:
            want = nearest_unvisited(walls, sensed, visited, W, H, src, blocked, keep)
            assert nearest_unexplored(m, src, blocked, keep) == want


def test_with_the_kernels_off_the_ball_is_the_python_one():
    rng = np.random.default_rng(3)
    W, H, walls, sensed, visited, src, blocked = _random_walk_case(rng, True)
    m = _known_map(W, H, walls, sensed, visited)
    kernels.set_enabled(False)
    try:
        b = ball(m, src, blocked)
        assert type(b) is FrontierBall
        assert nearest_sources(m, [src], [0]) is None
        assert minpos_pick(m, np.array([src]), np.array([1]), [src], [0], 1, 0) is None
        assert distances(m, src) is None and nearest_unexplored(m, src) is None
        assert b.complete() == bfs_flat_reference(walls, sensed, W, H, src, blocked)
    finally:
        kernels.set_enabled(True)


@pytest.mark.parametrize("maze_like", [False, True])
def test_nearest_sources_is_the_least_of_every_teammates_search(compiled, maze_like):
    rng = np.random.default_rng(80 + maze_like)
    for _ in range(200 if not maze_like else 40):
        W, H, walls, sensed, _, _, _ = _random_walk_case(rng, maze_like)
        m = _known_map(W, H, walls, sensed)
        k = int(rng.integers(1, 10))
        cells = rng.integers(0, W * H, k).tolist()  # two teammates may stand on one cell
        ids = rng.permutation(40)[:k].tolist()
        near, low = nearest_sources(m, cells, ids)
        every = np.array([bfs_flat_reference(walls, sensed, W, H, c)[0] for c in cells])
        for c in range(W * H):
            d = every[:, c]
            if (d < 0).all():
                assert near[c] == -1
                continue
            least = d[d >= 0].min()
            assert near[c] == least
            assert low[c] == min(i for i, dj in zip(ids, d.tolist()) if dj == least)


def _python_pick(walls, sensed, W, H, fs, ds, cells, ids, me, least):
    """MinPos.choose's loop with search.closer_count, as written in Python."""
    n = W * H
    before, at = [0] * n, [0] * n
    for j, c in zip(ids, cells):
        before[c] += 1
        if j < me:
            at[c] += 1
    seen = [0] * n
    best_rank, best = len(cells) + 1, -1
    for stamp, (f, d) in enumerate(zip(fs, ds), start=1):
        rank = closer_count(walls, sensed, W, H, f, d, before, at, best_rank, seen, stamp)
        if rank < best_rank:
            best_rank, best = rank, f
            if rank <= least:
                break
    return best


@pytest.mark.parametrize("maze_like", [False, True])
def test_the_compiled_rank_loop_picks_as_the_python_one(compiled, maze_like):
    rng = np.random.default_rng(90 + maze_like)
    for _ in range(200 if not maze_like else 40):
        W, H, walls, sensed, visited, src, _ = _random_walk_case(rng, maze_like)
        m = _known_map(W, H, walls, sensed)
        dist = bfs_flat_reference(walls, sensed, W, H, src)[0]
        fs = [c for c in range(W * H) if dist[c] > 0 and not visited[c]]
        if not fs:
            continue
        fs.sort(key=lambda c: (dist[c], c))
        ds = [dist[c] for c in fs]
        k = int(rng.integers(1, 14))
        cells = rng.integers(0, W * H, k).tolist()
        ids = rng.permutation(40)[:k].tolist()
        me = int(rng.integers(0, 40))
        for least in (0, 1):
            want = _python_pick(walls, sensed, W, H, fs, ds, cells, ids, me, least)
            assert minpos_pick(m, np.array(fs), np.array(ds), cells, ids, me, least) == want


#: (maze, robots, loss, seed, ticks, params): a crowded 32x32 run, the paper's size with intent switched,
#: the communication family without walls, and a mixed team.
EPISODES = [
    ("japan2016hef", 32, 0.05, 2, 50, {}),
    ("2013japan", 8, 0.1, 4, 120, {"share_intent": "false"}),
    ("japan2016hef", 12, 0.05, 3, 60, {"comm": "event", "share_walls": "false"}),
    ("2013japan", 4, 0.05, 4, 120, "team"),
]


@pytest.mark.parametrize("episode", EPISODES, ids=_episode_id)
@pytest.mark.parametrize("sid", ["frontier-v1", "frontier-tuned-v1", "nearest-v1", "nearest-tuned-v1",
                                 "auction-v1", "auction-tuned-v1", "utility-v1", "minpos-v1",
                                 "minpos-tuned-v1", "dfs-v3"])
def test_an_episode_plays_the_same_with_the_kernels_on_and_off(compiled, sid, episode):
    maze, robots, loss, seed, ticks, params = episode
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed)
    if params == "team":
        settings["team"] = MIXED
    else:
        settings["params"] = params
    fast = play(settings, ticks)
    kernels.set_enabled(False)
    try:
        assert play(settings, ticks) == fast
    finally:
        kernels.set_enabled(True)
