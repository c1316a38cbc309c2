"""The planners' early-stopping and backward searches against the full searches they replace: exact equality
(ties included) on random known-maps, and whole episodes played with the new code and with the old rule
patched back in (every robot-tick's move and message, digested as tests.test_hot_paths.play does)."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.robot import knowledge
from swarm.robot.knowledge import KnownMap
from swarm.robot.search import FifoSearch, bfs, bfs_flat_reference, closer_count, nearest_unvisited
from swarm.robot.strategies import dfs_v3, frontier_walker
from swarm.robot.strategies.frontier import Frontier
from swarm.robot.strategies.frontier_walker import FrontierWalker
from swarm.robot.strategies.minpos import MinPos
from swarm.robot.strategies.nearest import Nearest
from swarm.robot.strategies.utility import Utility
from tests import test_search_fast
from tests.test_golden_large import MIXED
from tests.test_hot_paths import play
from tests.test_search_fast import _random_map, _random_walk_case
from world.maze import load_maze


def nearest_reference(walls, sensed, visited, width, height, src, blocked=(), keep=None):
    """dfs-v3's rule on one full search: the kept goal if unvisited and reached, else the nearest reached
    unvisited cell (distance above 0, ties to the lowest flat index)."""
    dist, first = bfs_flat_reference(walls, sensed, width, height, src, blocked)
    goal = keep
    if goal is None or visited[goal] or dist[goal] <= 0:
        reached = [c for c, d in enumerate(dist) if d > 0 and not visited[c]]
        goal = min(reached, key=lambda c: (dist[c], c), default=None)
    return (None, -1, 0) if goal is None else (goal, dist[goal], first[goal])


@pytest.mark.parametrize("maze_like", [False, True])
def test_the_early_stopping_search_finds_what_the_full_search_finds(maze_like):
    rng = np.random.default_rng(5 + maze_like)
    for _ in range(300 if not maze_like else 60):
        W, H, walls, sensed, visited, src, blocked = _random_walk_case(rng, maze_like)
        n = W * H
        # a kept goal that is valid, visited, blocked, the source itself, or none
        keeps = [None, src, int(rng.integers(n))] + blocked[:1]
        unvisited = [c for c in range(n) if not visited[c]]
        if unvisited:
            keeps.append(int(rng.choice(unvisited)))
        for keep in keeps:
            for blk in (blocked, ()):
                want = nearest_reference(walls, sensed, visited, W, H, src, blk, keep)
                assert nearest_unvisited(walls, sensed, visited, W, H, src, blk, keep) == want


def test_the_early_stopping_search_on_a_fully_explored_map_finds_nothing():
    W, H, walls, sensed = _random_map(np.random.default_rng(2), True)
    n = W * H
    assert nearest_unvisited(walls.tolist(), [True] * n, [True] * n, W, H, 0) == (None, -1, 0)


def _closer_reference(walls, sensed, W, H, target, depth, before, at):
    total = 0
    for p in range(W * H):
        if before[p] or at[p]:
            d = bfs_flat_reference(walls, sensed, W, H, p)[0][target]
            if 0 <= d < depth:
                total += before[p]
            elif d == depth:
                total += at[p]
    return total


@pytest.mark.parametrize("maze_like", [False, True])
def test_the_backward_count_equals_a_search_from_every_teammate(maze_like):
    rng = np.random.default_rng(9 + maze_like)
    for _ in range(200 if not maze_like else 40):
        W, H, walls, sensed = _random_map(rng, maze_like)
        n = W * H
        walls, sensed = walls.tolist(), sensed.tolist()
        before, at = [0] * n, [0] * n
        for cell in rng.integers(0, n, int(rng.integers(0, 12))).tolist():
            before[cell] += 1
            at[cell] += int(rng.random() < 0.5)
        target = int(rng.integers(n))
        depth = int(rng.integers(0, W + H + 2))
        want = _closer_reference(walls, sensed, W, H, target, depth, before, at)
        seen = [0] * n
        assert closer_count(walls, sensed, W, H, target, depth, before, at, 10**6, seen, 1) == want
        for limit in range(0, want + 2):  # a capped count is at least the cap, an uncapped one exact
            got = closer_count(walls, sensed, W, H, target, depth, before, at, limit, seen, limit + 2)
            assert got >= limit if want >= limit else got == want


def _old_minpos_choose(self, dist, frontier, current):
    """minpos-v1's rule as first written: one search from every teammate."""
    mine = dist[frontier]
    rank = np.zeros(frontier.size, dtype=np.int64)
    for j, cell in self.recent_teammates(self.params["recent_ticks"]).items():
        d = self.distances_from(cell)[frontier]
        closer = (d >= 0) & ((d < mine) | ((d == mine) & (j < self.robot_id)))
        rank += closer
    order = np.lexsort((frontier, mine, rank))
    return int(frontier[order[0]])


class _FullSearch(FifoSearch):
    """A FifoSearch that always searches the whole map (the code before searches stopped early)."""

    def reach(self, cell):
        dist, _ = self.complete()
        return max(dist[cell], -1)


def _old_frontier_search(self, walls, sensed, src, avoid):
    dist, first = bfs(walls, sensed, self.map.width, self.map.height, src, avoid)
    return self._choose(dist), dist, first


def _full_searches(monkeypatch, sid):
    """Patch the full searches back in for ``sid``."""
    if sid == "minpos-v1":
        monkeypatch.setattr(MinPos, "choose", _old_minpos_choose)
    elif sid == "dfs-v3":
        monkeypatch.setattr(dfs_v3, "nearest_unvisited", nearest_reference)
    elif sid == "frontier-v1":
        monkeypatch.setattr(Frontier, "_search", _old_frontier_search)
    else:
        monkeypatch.setattr(FrontierWalker, "keeps_current", False)
        monkeypatch.setattr(Nearest, "keeps_current", False)
        monkeypatch.setattr(Utility, "keeps_current", False)
        monkeypatch.setattr(frontier_walker, "FifoSearch", _FullSearch)


#: (maze, robots, loss, seed, ticks, params): crowded 32x32 runs where ranks are high, a 16x16 one, the
#: communication family's variants (fewer, older positions; repeated marks), with and without walls, and a
#: mixed team (speed periods: the ticks a robot only holds).
EPISODES = [
    ("japan2016hef", 24, 0.05, 2, 60, {}),
    ("japan2016hef", 16, 0.1, 5, 80, {"comm": "event"}),
    ("japan2016hef", 16, 0.05, 3, 80, {"comm": "voi", "repeat": "2"}),
    ("2013japan", 8, 0.1, 4, 120, {"repeat": "3", "share_walls": "false"}),
    ("2013japan", 4, 0.0, 1, 150, {}),
    ("2013japan", 4, 0.05, 4, 150, "team"),
]


def _episode_id(e):
    extra = e[5] if isinstance(e[5], str) else ",".join(f"{k}={v}" for k, v in e[5].items())
    return "-".join(str(v) for v in e[:4]) + ("-" + extra if extra else "")


@pytest.mark.parametrize("episode", EPISODES, ids=_episode_id)
@pytest.mark.parametrize("sid", ["minpos-v1", "dfs-v3", "frontier-v1", "nearest-v1", "utility-v1"])
def test_an_episode_plays_the_same_as_with_the_full_searches(sid, episode, monkeypatch):
    maze, robots, loss, seed, ticks, params = episode
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed)
    if params == "team":
        settings["team"] = MIXED
    else:
        settings["params"] = params
    fast = play(settings, ticks)
    _full_searches(monkeypatch, sid)
    assert play(settings, ticks) == fast


@pytest.mark.parametrize("maze_like", [False, True])
def test_a_search_stopped_at_a_cell_agrees_with_the_full_search(maze_like):
    rng = np.random.default_rng(21 + maze_like)
    for _ in range(200 if not maze_like else 40):
        W, H, walls, sensed = _random_map(rng, maze_like)
        n = W * H
        walls, sensed = walls.tolist(), sensed.tolist()
        src = int(rng.integers(n))
        blocked = rng.choice(n, int(rng.integers(0, 9)), replace=True).tolist()
        dist, first = bfs_flat_reference(walls, sensed, W, H, src, blocked)
        fifo = FifoSearch(walls, sensed, W, H, src, blocked)
        for cell in rng.integers(0, n, 4).tolist():  # several stops, then the rest
            d = fifo.reach(cell)
            assert d == dist[cell]
            if d > 0:
                assert fifo.first[cell] == first[cell]
            reached = [c for c in range(n) if fifo.dist[c] >= 0]  # partial: the same where reached
            assert all(fifo.dist[c] == dist[c] and fifo.first[c] == first[c] for c in reached)
        assert fifo.complete() == (dist, first)


@pytest.mark.parametrize("few", [0, 10**9], ids=["numpy", "python"])
@pytest.mark.parametrize("kind", ["dfs", "frontier", "commrl"])
def test_both_merges_are_the_one_by_one_merge(kind, few, monkeypatch):
    monkeypatch.setattr(knowledge, "FEW_NEW", few)
    test_search_fast.test_the_vectorised_merge_is_the_one_by_one_merge(kind)


def test_the_python_merge_equals_the_numpy_one_on_real_mazes():
    rng = np.random.default_rng(31)
    taken = 0
    for trial in range(300):
        walls2d = load_maze(str(rng.choice(["2013japan", "japan2016hef"]))).walls
        H, W = walls2d.shape
        n = W * H
        maps = [KnownMap(W, H) for _ in range(2)]
        for c in rng.choice(n, int(rng.integers(0, n // 2)), replace=False).tolist():
            for m in maps:
                m.sense(c % W, c // W, int(walls2d[c // W, c % W]))
        cells = rng.integers(0, n, int(rng.integers(1, 40)))
        walls = walls2d.ravel()[cells].astype(np.int64)
        noise = rng.random(cells.size)
        walls[noise < 0.1] = -1  # marks without walls
        if rng.random() < 0.3:  # a contradiction somewhere
            k = int(rng.integers(cells.size))
            walls[k] = int(rng.integers(0, 16))
        results = []
        for m, few in zip(maps, (0, 10**9)):
            knowledge.FEW_NEW = few
            try:
                results.append(m.merge_marks(cells, walls))
            finally:
                knowledge.FEW_NEW = 16
        assert results[0] == results[1]
        taken += results[0]
        a, b = maps
        assert (a.walls == b.walls).all() and (a.sensed == b.sensed).all() and (a.visited == b.visited).all()
    assert taken > 100
