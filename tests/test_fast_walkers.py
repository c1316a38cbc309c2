"""The frontier planners' layer-by-layer searches (swarm.robot.frontier_ball) and the intent merge that skips
known marks, against what they replace: exact equality with the full FIFO search on random maps, and whole
episodes (every robot-tick's move and message, digested as tests.test_hot_paths.play does) played with the
early-stopping rules and with each strategy's own rule on the complete search patched back in."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from swarm.robot.frontier_ball import FrontierBall
from swarm.robot.search import bfs_flat_reference
from swarm.robot.strategies.auction import Auction
from swarm.robot.strategies.frontier import Frontier
from swarm.robot.strategies.frontier_walker import FrontierWalker
from swarm.robot.strategies.minpos import MinPos
from swarm.robot.strategies.nearest import Nearest
from swarm.robot.strategies.utility import Utility
from tests.test_golden_large import MIXED
from tests.test_hot_paths import play
from tests.test_search_fast import _packed_equals_one_by_one, _random_walk_case


@pytest.mark.parametrize("maze_like", [False, True])
def test_the_ball_is_the_full_search_wherever_it_has_reached(maze_like):
    rng = np.random.default_rng(40 + maze_like)
    for _ in range(200 if not maze_like else 40):
        W, H, walls, sensed, visited, src, blocked = _random_walk_case(rng, maze_like)
        n = W * H
        dist, first = bfs_flat_reference(walls, sensed, W, H, src, blocked)
        frontier = sorted((c for c in range(n) if dist[c] > 0 and not visited[c]), key=lambda c: dist[c])
        ball = FrontierBall(walls, sensed, visited, W, H, src, blocked)
        for cell in rng.integers(0, n, 2).tolist():  # stops in the middle of a layer first
            assert ball.reach(cell) == max(dist[cell], -1)
        seen = []
        for d, cells in ball.layers():
            # the layer is complete: every cell up to d reached, with the full search's values
            assert all(ball.dist[c] == dist[c] for c in range(n) if 0 <= dist[c] <= d)
            assert all(ball.first[c] == first[c] for c in range(n) if 0 < dist[c] <= d)
            assert sorted(cells) == sorted(c for c in frontier if dist[c] == d)
            seen += cells
        assert sorted(seen) == sorted(frontier) and ball.frontier == seen
        assert sorted(ball.frontier, key=lambda c: dist[c]) == ball.frontier  # reached by distance
        assert ball.complete() == (dist, first)


def test_a_ball_from_an_unsensed_cell_has_no_layers_beyond_the_first():
    ball = FrontierBall([0] * 4, [False] * 4, [False] * 4, 2, 2, 0)
    assert list(ball.layers()) == [(1, [])]
    assert ball.complete() == ([0, -1, -1, -1], [0] * 4)


def _walker_on_the_full_search(self, ball, current):
    return FrontierWalker.choose_in(self, ball, current)


def _frontier_on_the_full_search(self, ball):
    dist, _ = ball.complete()
    return self._choose(np.asarray(dist, dtype=np.int64))


def _full_rules(monkeypatch):
    """Each strategy's own rule (``choose``, frontier-v1's ``_choose``; utility's loop over every free
    teammate's costs) on the complete search, every tick."""
    for cls in (Nearest, Auction, Utility, MinPos):
        monkeypatch.setattr(cls, "choose_in", _walker_on_the_full_search)
        monkeypatch.setattr(cls, "keeps_current", False)
    monkeypatch.setattr(Frontier, "_choose_in", _frontier_on_the_full_search)
    monkeypatch.setattr(Utility, "choose", Utility._choose_all)  # every free teammate's costs, every round


#: (maze, robots, loss, seed, ticks, params): crowded 32x32 runs (many bids, claims and teammates' targets),
#: the paper's size with and without walls or intent, the communication family, and a mixed team.
EPISODES = [
    ("japan2016hef", 32, 0.05, 2, 70, {}),
    ("japan2016hef", 16, 0.1, 5, 80, {"share_intent": "true"}),
    ("japan2016hef", 16, 0.05, 3, 80, {"comm": "event", "share_walls": "false"}),
    ("2013japan", 8, 0.1, 4, 150, {"share_intent": "false"}),
    ("2013japan", 4, 0.05, 4, 150, "team"),
]


def _episode_id(e):
    extra = e[5] if isinstance(e[5], str) else ",".join(f"{k}={v}" for k, v in e[5].items())
    return "-".join(str(v) for v in e[:4]) + ("-" + extra if extra else "")


@pytest.mark.parametrize("episode", EPISODES, ids=_episode_id)
@pytest.mark.parametrize("sid", ["frontier-v1", "frontier-tuned-v1", "nearest-v1", "nearest-tuned-v1",
                                 "auction-v1", "auction-tuned-v1", "utility-v1", "minpos-v1",
                                 "minpos-tuned-v1"])
def test_an_episode_plays_as_with_the_rule_on_the_full_search(sid, episode, monkeypatch):
    maze, robots, loss, seed, ticks, params = episode
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed)
    if params == "team":
        settings["team"] = MIXED
    else:
        if "share_intent" in params and sid.startswith(("frontier", "utility", "auction")) and \
                params["share_intent"] == "true":
            params = {}  # their default
        settings["params"] = params
    fast = play(settings, ticks)
    _full_rules(monkeypatch)
    assert play(settings, ticks) == fast


def _intent_msg(rng, x, y, walls, cost_hi, w, h):
    tx, ty = int(rng.integers(w)), int(rng.integers(h))
    if rng.random() < 0.2:
        tx = ty = -1
    body = [x, y, walls, tx, ty, -1 if tx == -1 else int(rng.integers(0, cost_hi))]
    return body


@pytest.mark.parametrize("share_walls", [True, False])
@pytest.mark.parametrize("seed", [0, 1])
def test_intent_messages_merge_as_one_by_one(seed, share_walls):
    """Teammates that stand still or come back (their marks repeat, their targets and costs change), with
    costs of more than one byte, a few lies about walls and a few malformed targets."""
    from tests.test_fast_merge import _consistent_walls

    rng = np.random.default_rng(seed)
    w, h, n = 8, 6, 16
    truth = _consistent_walls(rng, w, h)
    params = {"share_walls": share_walls}
    fast, slow = (Utility(0, n, w, h, np.random.default_rng(0), dict(params)) for _ in range(2))
    assert fast.share_intent
    pos = [(int(rng.integers(w)), int(rng.integers(h))) for _ in range(n)]
    taken = 0
    for t in range(300):
        fast.t = slow.t = t
        msgs = []
        for src in rng.permutation(np.arange(1, n))[: int(rng.integers(0, n))].tolist():
            if rng.random() < 0.2:
                x, y = pos[src]
                pos[src] = (min(w - 1, max(0, x + int(rng.integers(-1, 2)))), y)
            x, y = pos[src]
            walls = int(truth[y, x]) if rng.random() > 0.002 else int(rng.integers(16))
            body = _intent_msg(rng, x, y, walls, 300 if rng.random() < 0.1 else 100, w, h)
            if rng.random() < 0.003:
                body[3] = w + 3  # a target off the map
            if not share_walls:
                del body[2]
            msgs.append((src, msgpack.packb(body)))
        taken += _packed_equals_one_by_one(fast, slow, msgs)
    assert taken > 100  # the packed path is the common one


def test_the_discount_of_many_targets_at_once_is_the_discount_one_after_another():
    rng = np.random.default_rng(8)
    u = Utility(0, 8, 32, 32, np.random.default_rng(0), {})
    for _ in range(300):
        f = np.sort(rng.choice(1024, int(rng.integers(1, 200)), replace=False))
        fx, fy = f % 32, f // 32
        targets = rng.integers(0, 32, (int(rng.integers(1, 80)), 2))
        one = np.ones(f.size) - rng.random(f.size) * 3
        each = one.copy()
        for tx, ty in targets.tolist():
            u._discount(each, fx, fy, tx, ty)
        assert u._discount_all(one, fx, fy, targets).tobytes() == each.tobytes()
