"""``planner=bfs`` on the learners: no learning, moves and sent values from plain BFS distances on the known map.

The default (``planner=learned``) keeps every trajectory byte-identical: tests/test_golden.py pins that.
"""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from swarm.robot.strategies import commrl, load, memory_greedy, strategy_label
from swarm.robot.strategy import StrategyError, check_params
from swarm.sim import simulate
from world.maze import E, N, S, W, load_maze

LEARNERS = ("commrl-v1", "commrl-v2", "memory-greedy-v1", "memory-greedy-v2")


@pytest.mark.parametrize("sid", LEARNERS)
def test_planner_is_declared_learned_by_default_and_checked(sid: str) -> None:
    cls = load(sid)
    assert cls.PARAMS["planner"].default == "learned"
    assert strategy_label(cls, {}) == sid
    assert strategy_label(cls, {"planner": "bfs"}) == f"{sid}[planner=bfs]"
    with pytest.raises(StrategyError, match="planner"):
        check_params(cls, {"planner": "astar"})


@pytest.mark.parametrize("sid", LEARNERS)
def test_bfs_learns_nothing(sid: str) -> None:
    # One robot: nothing received is merged into its table either (commrl merges teammates' values).
    res = simulate(load_maze("2013japan"), sid, robots=1, seed=1, max_ticks=60, params={"planner": "bfs"})
    for a in res.agents:
        st = a.strategy
        legal = st._legal if sid.startswith("commrl") else st.model.legal
        assert not np.any(st.Q[legal]), "a Q entry was learned"


def test_learned_does_learn() -> None:  # the check above can fail: with learning the table moves
    res = simulate(load_maze("2013japan"), "commrl-v2", robots=1, seed=1, max_ticks=60)
    assert any(np.any(a.strategy.Q[a.strategy._legal]) for a in res.agents)


def test_commrl_bfs_steps_along_a_shortest_known_path_and_sends_minus_distances() -> None:
    # Robot 0 at (0, 0) (walls N, W) sensed; (1, 0) sensed with walls N, S: the way on is east along row 0.
    s = commrl.CommRL(0, 4, 16, 16, np.random.default_rng(0), {"planner": "bfs"})
    s.observe(0, 1, 0, N | S)
    s.observe(0, 0, 0, N | W)
    move, out = s.decide(0, 0, 0)
    # From (0, 0): south (0, 1) is unexplored (distance 0), east (1, 0) is explored, one step from (2, 0).
    assert move == commrl.SOUTH
    x, y, mark, q = commrl.decode(out[0][1])
    assert (x, y, mark) == (0, 0, commrl.EXPLORED)
    assert q[0] == float("-inf") and q[3] == float("-inf")  # walls
    assert q[2] == 0.0 and q[1] == -1.0  # minus the BFS distance of the cell each action enters


def test_memory_greedy_bfs_goes_back_by_a_shortest_known_path() -> None:
    # Row 0: (0, 0) open east and south, (1, 0) open west and east, (2, 0) open west and east, (3, 0) open
    # west and south; (0, 1) and (3, 1) unexplored. From (1, 0) no move enters new ground (step 2): west is
    # 1 step from (0, 1), east 2 steps from (3, 1).
    s = memory_greedy.MemoryGreedy(0, 4, 16, 16, np.random.default_rng(0), {"planner": "bfs"})
    for x, walls in ((0, N | W), (2, N | S), (3, N | E), (1, N | S)):
        s.observe(0, x, 0, walls)
    move, _ = s.decide(0, 1, 0)
    assert move == commrl.WEST
    assert list(s._bfs) == [-commrl.BIG, -2.0, -commrl.BIG, -1.0]


@pytest.mark.parametrize("sid", ("commrl-v2", "memory-greedy-v2"))
def test_bfs_plans_instead_of_walking_at_random(sid: str) -> None:
    """Planning without learning still explores: every one of 3 paper mazes reaches 99% within 1000 ticks
    (learn=false, the random walk, reaches it on 5 of 25 memory-greedy episodes)."""
    for m in ("2013japan", "2015apec", "japan2016hef"):
        res = simulate(load_maze(m), sid, seed=2, params={"planner": "bfs"})
        assert res.summary["ticks_to_99"] is not None, m


def test_bfs_intent_reaches_teammates() -> None:
    """The values a commrl robot sends with planner=bfs give the receiver an intent (a unique maximum)."""
    s = commrl.CommRL(1, 4, 16, 16, np.random.default_rng(0), {"planner": "bfs"})
    s.observe(0, 5, 5, N | W | E)
    _, out = s.decide(0, 5, 5)
    payload = msgpack.unpackb(msgpack.packb(out[0][1], use_bin_type=True), raw=False)
    r = commrl.CommRL(0, 4, 16, 16, np.random.default_rng(0), {"planner": "bfs"})
    r.observe(0, 0, 0, N | W | E)
    r.receive(1, payload)
    assert r._intents[1][:2] == (5, 6)
