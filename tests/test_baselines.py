"""The literature baselines (nearest-v1, utility-v1, minpos-v1, auction-v1) and dfs-v3: their rules on small
hand-made maps, their message sizes, and one episode each through the real runtime, byte for byte the
simulator's. (Conformance on four mazes at two losses, and with a mixed team, comes from tests/test_strategies.py
and tests/test_team_sim.py, which run every built-in; finishing on generated mazes from tests/test_finishes.py.)
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgpack
import numpy as np
import pytest

from swarm.conformance import check_strategy
from swarm.grid import BROADCAST, EAST, WEST
from swarm.robot.strategies import aliases, load
from swarm.sim import simulate
from tests.conftest import REPO
from world.maze import E, N, S, W

BASELINES = ("nearest", "utility", "minpos", "auction")
#: msgpack bytes of one broadcast on a 16x16 maze (path costs below 128): docs/strategies.md's table.
BYTES = {"nearest": 4, "utility": 7, "minpos": 4, "auction": 7, "dfs": 4}


def sense_corridor(s, n: int, upto: int) -> None:
    """Sense cells 0..upto of a 1 x n corridor (walls N and S, the ends closed) and mark them explored."""
    for x in range(upto + 1):
        walls = N | S | (W if x == 0 else 0) | (E if x == n - 1 else 0)
        s.map.sense(x, 0, walls)
        s.map.mark(x, 0)


def test_short_names_give_the_versioned_ids():
    got = {name: aliases()[name] for name in (*BASELINES, "dfs")}
    assert got == {"nearest": "nearest-v1", "utility": "utility-v1", "minpos": "minpos-v1",
                   "auction": "auction-v1", "dfs": "dfs-v3"}
    for name in BASELINES:
        cls = load(name)
        assert cls.PARAMS["share_walls"].default is True
        assert cls.__doc__ and "Deviations" in sys.modules[cls.__module__].__doc__


@pytest.mark.parametrize("name", [*BASELINES, "dfs"])
def test_bytes_per_robot_per_tick_are_the_documented_ones(name):
    rep = check_strategy(name, "2013japan", loss=0.0, seed=1)
    assert rep.ok, str(rep)
    assert rep.bytes_per_robot_tick == BYTES[name]


def test_nearest_goes_to_the_nearest_frontier_and_ignores_teammates():
    cls = load("nearest")
    s = cls(0, 2, 9, 1, np.random.default_rng(0), {})
    sense_corridor(s, 9, 8)
    s.map.visited[0, :] = False
    s.map.visited[0, 2:7] = True  # explored 2..6; frontiers at 1 (1 move west of 3) and 7 (4 moves east)
    s.observe(0, 3, 0, N | S)
    s.teammates[1] = (2, 0, -5)  # an old sighting: not an obstacle this tick
    move, out = s.decide(0, 3, 0)
    assert move == WEST and s.target == (1, 0)
    assert out == [(BROADCAST, [3, 0, N | S])] and len(msgpack.packb(out[0][1])) == BYTES["nearest"]


def test_minpos_leaves_a_frontier_to_the_teammate_closer_to_it():
    """Frontiers at both ends of a corridor; robot 0 is nearer the west one, but robot 1 is nearer still."""
    cls = load("minpos")
    s = cls(0, 2, 9, 1, np.random.default_rng(0), {})
    sense_corridor(s, 9, 8)
    s.map.visited[0, :] = True
    s.map.visited[0, 0] = s.map.visited[0, 8] = False
    s.observe(3, 3, 0, N | S)
    s.receive(1, [1, 0, N | S])  # heard this tick: robot 1 stands at x=1, next to the west frontier
    move, _ = s.decide(3, 3, 0)
    assert s.target == (8, 0) and move == EAST
    # Without the teammate, the west frontier (3 moves) beats the east one (5 moves).
    alone = cls(0, 2, 9, 1, np.random.default_rng(0), {})
    sense_corridor(alone, 9, 8)
    alone.map.visited[0, :] = True
    alone.map.visited[0, 0] = alone.map.visited[0, 8] = False
    alone.observe(3, 3, 0, N | S)
    assert alone.decide(3, 3, 0)[0] == WEST


def test_auction_a_lower_bid_heard_takes_the_frontier_and_the_outbid_robot_bids_elsewhere():
    cls = load("auction")
    s = cls(1, 2, 9, 1, np.random.default_rng(0), {})
    sense_corridor(s, 9, 8)
    s.map.visited[0, :] = True
    s.map.visited[0, 0] = s.map.visited[0, 8] = False
    s.observe(5, 3, 0, N | S)
    assert s.decide(5, 3, 0)[0] == WEST and s.target == (0, 0)  # bid 3 for the west end
    s.observe(6, 2, 0, N | S)
    s.receive(0, [1, 0, N | S, 0, 0, 1])  # robot 0 bids 1 tick for the same frontier
    move, out = s.decide(6, 2, 0)
    assert s.target == (8, 0) and move == EAST
    assert out[0][1] == [2, 0, N | S, 8, 0, 6]  # its new bid: 6 moves east
    # A bid that lapsed (not heard again for bid_ticks) no longer claims anything.
    s.observe(12, 2, 0, N | S)
    s.target = None
    assert s.decide(12, 2, 0)[0] == WEST


def test_utility_discounts_the_frontiers_near_a_teammates_announced_target():
    cls = load("utility")
    s = cls(0, 2, 9, 1, np.random.default_rng(0), {})
    sense_corridor(s, 9, 8)
    s.map.visited[0, :] = True
    s.map.visited[0, 0] = s.map.visited[0, 8] = False
    s.observe(4, 3, 0, N | S)
    s.receive(1, [5, 0, N | S, 0, 0, 5])  # robot 1 (far east) announces the west end as its target
    s.decide(4, 3, 0)
    assert s.target == (8, 0)  # U(west) = 0 - 0.3 < U(east) = 1 - 0.5


def test_auction_coordination_needs_the_radio():
    """With every packet lost no bid is ever heard: the auction has nothing to resolve."""
    res = simulate("2013japan", "auction", loss=1.0, seed=3, max_ticks=60, stop_on_coverage=False)
    assert all(not a.strategy.targets for a in res.agents)
    heard = simulate("2013japan", "auction", loss=0.0, seed=3, max_ticks=60, stop_on_coverage=False)
    assert all(a.strategy.targets for a in heard.agents)


# -- through the real runtime -------------------------------------------------------------------------------

def run_cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.e2e
@pytest.mark.parametrize("name", [*BASELINES, "dfs"])
def test_the_runtime_gives_the_simulators_files_and_finishes(name, tmp_path: Path):
    flags = ["--maze", "2011minos", "--loss", "0.1", "--seed", "5", "--strategy", name]
    files = {}
    for engine in ("swarm.run", "swarm.sim"):
        out = tmp_path / engine
        extra = ["--no-record"] if engine == "swarm.run" else []
        p = run_cli(engine, *flags, "--out", str(out), *extra)
        assert p.returncode == 0, p.stderr[-2000:]
        files[engine] = (out / "metrics.csv").read_bytes(), (out / "trajectories.csv").read_bytes()
        summary = json.loads((out / "summary.json").read_text())
        assert summary["strategy"] == aliases()[name] and summary["ticks_to_99"] is not None
    assert files["swarm.run"] == files["swarm.sim"]
