"""Heterogeneous teams in the pure cores and the simulator: what each robot knows, corridor sensing in its
map, speed periods respected by every built-in strategy, per-sender ranges, commrl's split and frontier's
commitments, and the conformance check's mixed-team case."""

from __future__ import annotations

from pathlib import Path

import msgpack
import numpy as np
import pytest

from swarm.config import resolve_run
from swarm.conformance import check_mixed_team, mixed_team
from swarm.grid import STAY, start_cells
from swarm.protocol import Observation, RobotSetup
from swarm.robot.agent import agent_from_setup
from swarm.robot.strategies import names
from swarm.robot.strategies.commrl import owner_of_starts, sub_maze_owner
from swarm.sim import run_config, simulate
from swarm.team import RobotSpec, Team, validate_team
from world.core import World, corridor_view
from world.maze import load_maze

# idle explores nothing; reference replays a plan file; marl-v1 needs a policy file and PyTorch (tests/test_marl.py)
BUILTINS = [s for s in names() if s not in ("idle-v1", "reference-v1", "marl-v1")]
FOUR_TODAYS = "[[robot]]\n" * 4


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("maze", ["2013japan", "2011minos"])  # 2011minos: robot 0 is walled in
@pytest.mark.parametrize("strategy", BUILTINS)
def test_every_builtin_passes_the_mixed_team_conformance_check(strategy, maze):
    rep = check_mixed_team(strategy, maze, loss=0.05, seed=4)
    assert rep.ok, str(rep)
    assert rep.team is not None and rep.no_speed_violations


def test_the_conformance_team_is_mixed_in_every_capability_and_valid_on_the_32x32_mazes():
    for name in ("2013japan", "japan2019hef"):
        maze = load_maze(name)
        team = mixed_team(maze)
        assert team.periods == (1, 2, 1, 3) and team.known
        assert [r.sensing for r in team.robots] == ["cell", "corridor", "cell", "corridor"]
        assert team.ranges(1500.0) == (1500.0, 600.0, 1500.0, 300.0)
        starts = validate_team(team, maze.walls, 4, "conformance").starts
        assert starts[:3] == tuple(start_cells(maze.width, maze.height, 4))[:3]
        assert starts[3] != start_cells(maze.width, maze.height, 4)[3]


@pytest.mark.parametrize("strategy", BUILTINS)
def test_a_team_file_of_todays_robots_changes_no_result(tmp_path, strategy):
    path = write(tmp_path, "today.toml", FOUR_TODAYS)
    plain = simulate("2011minos", strategy, loss=0.05, seed=6, max_ticks=300)
    teamed = simulate("2011minos", strategy, loss=0.05, seed=6, max_ticks=300, team=str(path))
    assert teamed.rows == plain.rows and teamed.trajectories == plain.trajectories
    assert teamed.summary == plain.summary


@pytest.mark.parametrize("strategy", BUILTINS)
def test_a_slow_robot_moves_only_on_its_ticks_and_no_builtin_asks_to_move_off_them(strategy):
    team = Team((RobotSpec(speed=3), RobotSpec(speed=2), RobotSpec(), RobotSpec(speed=5)))
    res = simulate("2013japan", strategy, loss=0.05, seed=2, max_ticks=2500, team=team)
    cells = {(t, k): (x, y) for t, k, x, y in res.trajectories}
    periods = team.periods
    moves = {k: 0 for k in range(4)}
    for (t, k), c in cells.items():
        if (t + 1, k) in cells and cells[(t + 1, k)] != c:
            assert t % periods[k] == 0, (k, t)
            moves[k] += 1
    assert all(moves.values()), moves  # every robot did move
    assert sum(r["blocked_speed"] for r in res.rows) == 0
    assert res.summary["ticks_to_99"] is not None


def test_a_plugin_without_hold_never_moves_off_its_ticks_either():
    from swarm.robot.strategy import Strategy

    class East(Strategy):
        id = "east-test-v1"

        def decide(self, t, x, y):
            return (2 if self.map.can_move(x, y, 2) else STAY), []

    cfg = resolve_run("2013japan", "idle", team=Team((RobotSpec(speed=2),) * 4), max_ticks=40)
    maze = load_maze("2013japan")
    world = World(maze, list(cfg.starts), periods=cfg.periods)
    agents = [agent_from_setup(k, 4, 16, 16, East, RobotSetup(**s)) for k, s in enumerate(cfg.robot_setups())]
    for t in range(40):
        intents = {}
        for k in range(4):
            x, y, w = world.observation(k)
            intents[k], _ = agents[k].step(Observation(t, k, x, y, w, 16, 16, 4), [])
            if t % 2:
                assert intents[k] == STAY
        assert world.step(intents).blocked_speed == 0


def test_a_robot_knows_itself_and_its_teammates_only_when_the_team_is_known(tmp_path):
    text = "[[robot]]\nspeed = 2\n[[robot]]\nsensing = \"corridor\"\n[[robot]]\nrange = 100\n[[robot]]\n"
    for known in (False, True):
        path = write(tmp_path, f"t{known}.toml", ("known = true\n" if known else "") + text)
        cfg = resolve_run("2013japan", "frontier", team=str(path), max_ticks=2)
        res = run_config(cfg)
        for k, agent in enumerate(res.agents):
            s = agent.strategy
            assert s.me == cfg.team.robots[k] and s.starts == cfg.starts
            assert s.team == (cfg.team.robots if known else cfg.team.visible_to(k))
    plain = simulate("2013japan", "frontier", max_ticks=2)
    assert all(a.strategy.team is None and a.strategy.me == RobotSpec() for a in plain.agents)


def test_corridor_sensing_fills_the_map_without_marking_cells_explored():
    maze = load_maze("2013japan")
    team = Team((RobotSpec(sensing="corridor", depth=64),) + (RobotSpec(),) * 3)
    # Tick 0 (no messages yet): it sensed exactly its corridor view and explored only its start.
    first = simulate(maze, "dfs", team=team, max_ticks=1).agents[0].strategy.map
    start = start_cells(16, 16, 4)[0]
    view = {(x, y) for x, y, _ in corridor_view(maze.walls, *start, 64)}
    assert len(view) > 1
    assert {(int(x), int(y)) for y, x in zip(*np.nonzero(first.sensed))} == view
    assert {(int(x), int(y)) for y, x in zip(*np.nonzero(first.visited))} == {start}
    # Later: explored by itself = where it stood; sensed cells carry the true walls; it saw cells it never
    # stood in (dfs-v1's messages carry no walls, so only its own sensing senses cells).
    res = simulate(maze, "dfs", team=team, max_ticks=60)
    m = res.agents[0].strategy.map
    own = {(x, y) for t, k, x, y in res.trajectories if k == 0}
    assert {(int(x), int(y)) for y, x in zip(*np.nonzero(m.own))} == own
    assert (m.sensed & ~m.own).sum() > 0
    for y, x in zip(*np.nonzero(m.sensed)):
        assert m.walls[y, x] == maze.walls[y, x]


def test_cell_sensing_robots_get_no_sightings_and_corridor_robots_do():
    team = Team((RobotSpec(sensing="corridor", depth=2), RobotSpec(), RobotSpec(), RobotSpec()))
    res = simulate("2013japan", "dfs", team=team, max_ticks=1)
    assert res.agents[0].strategy.map.sensed.sum() > 1
    assert [int(a.strategy.map.sensed.sum()) for a in res.agents[1:]] == [1, 1, 1]


def test_a_sender_with_range_zero_reaches_nobody_and_still_hears_everyone():
    team = Team((RobotSpec(range_px=0.0),) + (RobotSpec(),) * 3)
    res = simulate("2013japan", "dfs", team=team, max_ticks=50, range_px=1500.0)
    links = {(r["src"], r["dst"]): r for r in res.radio.link_table()}
    for d in (1, 2, 3):
        assert links[(0, d)]["delivered"] == 0 and links[(0, d)]["dropped_range"] == links[(0, d)]["sent"] > 0
        assert links[(d, 0)]["delivered"] == links[(d, 0)]["sent"] > 0


def test_commrls_sub_mazes_follow_the_actual_starts_and_known_speeds():
    W = H = 16
    assert (owner_of_starts(W, H, start_cells(W, H, 4)) == sub_maze_owner(W, H, 4)).all()
    starts = ((1, 0), (15, 0), (0, 15), (10, 10))
    cfg = resolve_run("2013japan", "commrl", starts=list(starts), max_ticks=1)
    mine = [a.strategy.mine for a in run_config(cfg).agents]
    assert (np.sum(mine, axis=0) == 1).all()  # every cell in exactly one robot's sub-maze
    owner = owner_of_starts(W, H, starts)
    assert all((m == (owner == k)).all() for k, m in enumerate(mine))
    assert not (owner == sub_maze_owner(W, H, 4)).all()  # not the corners' split
    # Known speeds weight the split: the slow robot's sub-maze shrinks, consistently for everyone.
    slow = Team(tuple(RobotSpec(start=s, speed=3 if k == 3 else 1) for k, s in enumerate(starts)), known=True)
    mine_slow = [a.strategy.mine for a in run_config(resolve_run("2013japan", "commrl", team=slow,
                                                                 max_ticks=1)).agents]
    assert (np.sum(mine_slow, axis=0) == 1).all() and mine_slow[3].sum() < mine[3].sum()
    # Unknown speeds: everyone splits by distance alone (the same split as no speeds).
    unknown = Team(slow.robots, known=False)
    mine_unknown = [a.strategy.mine for a in run_config(resolve_run("2013japan", "commrl", team=unknown,
                                                                    max_ticks=1)).agents]
    assert all((a == b).all() for a, b in zip(mine_unknown, mine))


def test_frontier_announces_its_commitment_in_ticks():
    costs = {}
    for speed in (1, 3):
        team = Team((RobotSpec(speed=speed),) + (RobotSpec(),) * 3)
        cfg = resolve_run("2013japan", "frontier", team=team, max_ticks=1)
        agent = agent_from_setup(0, 4, 16, 16, "frontier", RobotSetup(**cfg.robot_setups()[0]))
        maze = load_maze("2013japan")
        x, y = cfg.starts[0]
        _, out = agent.step(Observation(0, 0, x, y, int(maze.walls[y, x]), 16, 16, 4), [])
        msg = msgpack.unpackb(out[0][1])
        costs[speed] = msg[5]
        assert msg[3:5] != [-1, -1]
    assert costs[3] == 3 * costs[1] > 0
