"""Every registered strategy against the conformance check, plus unit tests of the strategies' own rules."""

from __future__ import annotations

import math
import struct

import msgpack
import numpy as np
import pytest

from swarm import conformance
from swarm.grid import BROADCAST
from swarm.protocol import Observation
from swarm.robot.agent import Agent
from swarm.robot.strategies import BUILTIN, commrl, names
from swarm.sim import simulate
from tests.conftest import SHARED  # noqa: E402
from world.maze import EAST, E, Maze, N, S, W, load_maze, read_maze

# reference: a plan file; marl-v1: a policy file and PyTorch (tests/test_marl.py checks it with the shipped one)
STRATEGIES = [s for s in names() if s not in ("idle-v1", "reference-v1", "marl-v1")]
# 2011minos: the north-west start is walled in, so robot 0 can never move.
MAZES = ["2011minos", "2013japan", "2015apec", "2012japan-ef"]
HALFSIZE = SHARED / "mazes" / "mazefiles" / "halfsize" / "japan2015hef.txt"


@pytest.mark.parametrize("loss", [0.0, 0.1])
@pytest.mark.parametrize("maze", MAZES)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_conformance(strategy: str, maze: str, loss: float) -> None:
    rep = conformance.check_strategy(strategy, maze, loss=loss, seed=1, max_ticks=1000)
    assert rep.ok, str(rep)


def test_registry_has_the_four_strategies() -> None:
    assert {"dfs-v2", "memory-greedy-v2", "commrl-v2", "frontier-v1"} <= set(BUILTIN)
    # The first versions stay loadable, so results that name them can be reproduced.
    assert {"dfs-v1", "memory-greedy-v1", "commrl-v1"} <= set(BUILTIN)


def test_minos_robot_zero_is_walled_in() -> None:
    assert int(load_maze("2011minos").walls[0, 0]) == N | E | S | W


# -- Eq. 1 ------------------------------------------------------------------------------------------------

def test_q_update_hand_computed() -> None:
    # (1 - 0.5) * 2 + 0.5 * (1 + 0.9 * 4) = 1 + 2.3
    assert commrl.q_update(2.0, 1.0, 4.0, alpha=0.5, gamma=0.9) == pytest.approx(3.3)
    assert commrl.q_update(0.0, -1.0, 0.0, alpha=1.0, gamma=0.5) == pytest.approx(-1.0)


def test_commrl_applies_eq1_to_its_real_transition() -> None:
    """Two ticks on an open 4x4 grid with the replay sweeps off: Q(s0, E) must be exactly Eq. 1."""
    s = commrl.CommRL(0, 1, 4, 4, np.random.default_rng(0), {"sweeps": 0})
    P = {k: p.default for k, p in commrl.PARAMS.items()}
    s.observe(0, 0, 0, N | W | S)  # only EAST is open from (0, 0)
    move, _ = s.decide(0, 0, 0)
    assert move == EAST
    # The reward of that move, from Eq. 2 with d = moves + 1: from d=2 to the goal cell (d=1):
    # ALPHA_R * (1/1 - 1/2) + BETA_R * (1 - 1/1) = 0.5; no revisit, no teammate.
    r = P["alpha_r"] * 0.5
    s.observe(1, 1, 0, N)  # (1, 0): walls N only
    s.Q[1, 1] = 2.0  # a known value of Q((1, 0), E) to bootstrap from
    s.decide(1, 1, 0)
    expected = (1 - P["alpha"]) * 0.0 + P["alpha"] * (r + P["gamma"] * 2.0)
    assert s.Q[0, 1] == pytest.approx(expected)


# -- commrl messages ----------------------------------------------------------------------------------------

def _open_maze(size: int) -> Maze:
    w = np.zeros((size, size), dtype=np.uint8)
    w[0, :] |= N
    w[-1, :] |= S
    w[:, 0] |= W
    w[:, -1] |= E
    return Maze(name=f"open{size}", walls=w, source="<test>", sha256="0" * 64)


def _bytes_per_robot_tick(maze: Maze) -> set[float]:
    res = simulate(maze, "commrl", robots=4, loss=0.0, seed=1, max_ticks=60)
    rows = res.rows[1:]  # row 0 is the start state, before anyone sent
    assert all(r["msgs_tx"] == r["alive"] for r in res.rows[:-1][1:])
    return {r["bytes_tx"] / 4 for r in rows}


def test_commrl_message_size_does_not_grow_with_the_maze() -> None:
    small = _bytes_per_robot_tick(load_maze("2012japan-ef"))
    big_mazes = [_open_maze(32)] + ([read_maze(HALFSIZE)] if HALFSIZE.exists() else [])
    for big in big_mazes:
        assert (big.width, big.height) == (32, 32)
        assert _bytes_per_robot_tick(big) == small
    assert small == {float(commrl.MESSAGE.size + 2)}  # msgpack bin8: 2 header bytes


def test_commrl_message_content() -> None:
    q = np.array([1.0, -2.5, 1e9, 0.0])
    payload = commrl.encode(3, 4, q, np.array([True, True, True, False]))
    x, y, mark, vals = commrl.decode(payload)
    assert (x, y, mark) == (3, 4, commrl.EXPLORED)
    assert vals[:2] == [1.0, -2.5] and vals[2] == commrl.F16_MAX and vals[3] == -math.inf


# -- malformed messages --------------------------------------------------------------------------------------

COMMON_BAD = ["hello", None, {"x": 1}, [], [1], [None, None], [1000, 1000], [-1, 0]]
COMMRL_BAD = [b"\x00" * 5, [1, 2], struct.pack("<HHB4e", 1, 1, 1, math.nan, 0, 0, 0),
              struct.pack("<HHB4e", 1, 1, 7, 0, 0, 0, 0), struct.pack("<HHB4e", 0, 0, 1, 0, 0, 0, 0),
              struct.pack("<HHB4e", 99, 1, 1, 0, 0, 0, 0),
              struct.pack("<HHB4e", 1, 1, 2, -math.inf, 0, 0, 0)]  # no-walls mark with -inf on the grid
MG_BAD = [[1, 2, 99], [1, 2, 3, 4], [1.5, 2], ["1", "2"]]
EXTRA_BAD = {
    "commrl-v1": COMMRL_BAD, "commrl-v2": COMMRL_BAD,
    "frontier-v1": [[1, 2], [1, 2, 3, 4, 5, "a"], [1, 2, 99, -1, -1, -1], [1, 2, 3, 50, 50, 1],
                    [1, 2, 3, True, 1, 1], [1, 2, 50, 50, 1]],
    "memory-greedy-v1": MG_BAD, "memory-greedy-v2": MG_BAD,
    "dfs-v1": [[1, 2, 99]], "dfs-v2": [[1, 2, 99]],
}


def _obs(t: int, x: int, y: int, walls: int) -> Observation:
    return Observation(t=t, robot=0, x=x, y=y, walls=walls, width=16, height=16, n_robots=4)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_malformed_teammate_message_is_dropped(strategy: str) -> None:
    maze = load_maze("2012japan-ef")
    bad = COMMON_BAD + EXTRA_BAD.get(strategy, [])
    agent = Agent(0, 4, 16, 16, strategy, seed=1)
    x, y = 0, 0
    walls = int(maze.walls[y, x])
    move, _ = agent.step(_obs(0, x, y, walls), [(1, msgpack.packb(m, use_bin_type=True)) for m in bad])
    assert agent.rejected == len(bad)
    assert agent.received == 0
    # A well-formed message from a real teammate is still accepted afterwards, and the robot keeps working.
    mate = Agent(1, 4, 16, 16, strategy, seed=1)
    _, out = mate.step(Observation(t=0, robot=1, x=15, y=0, walls=int(maze.walls[0, 15]), width=16, height=16,
                                   n_robots=4), [])
    assert out and out[0][0] == BROADCAST
    agent.step(_obs(1, x, y, walls), [(1, out[0][1])])
    assert agent.received == 1 and agent.rejected == len(bad)


# -- commrl sub-mazes ----------------------------------------------------------------------------------------

def test_commrl_sub_mazes_are_quadrants_for_four_corner_starts() -> None:
    owner = commrl.sub_maze_owner(16, 16, 4).reshape(16, 16)
    ys, xs = np.mgrid[0:16, 0:16]
    expected = np.where(ys < 8, np.where(xs < 8, 0, 1), np.where(xs < 8, 2, 3))  # NW, NE, SW, SE
    assert (owner == expected).all()


@pytest.mark.parametrize("n", [1, 2, 7, 16])
def test_commrl_sub_mazes_partition_for_any_team(n: int) -> None:
    from types import SimpleNamespace

    from world.maze import start_cells

    owner = commrl.sub_maze_owner(16, 16, n)
    assert set(owner.tolist()) == set(range(n))  # every robot gets a sub-maze, every cell an owner
    for k, (x, y) in enumerate(start_cells(SimpleNamespace(width=16, height=16), n)):
        assert owner[y * 16 + x] == k  # a robot's start cell lies in its own sub-maze
