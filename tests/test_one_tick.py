"""One tick, defined once (swarm.lockstep), and a strategy's errors surfaced the same way by every engine.

* The env plays every run option the simulator plays (teams, starts, the fixed horizon, radio settings):
  driven by PolicyStrategy's own policy it is the simulator's episode, row for row.
* A strategy's bug (``receive`` or ``decide`` raising, a move that is not one, a message msgpack cannot
  encode, SystemExit, an ``__init__`` that raises, a step that never ends) fails the run on both engines with
  one line naming the strategy, the robot and the error; only malformed messages are dropped and counted.
* The env refuses actions outside its action space and seeds that are not run seeds.
* The same configuration gives the same files on both engines, an episode complete at tick 0 included.

The faulty plug-ins are ``tests/faulty_strategies.py``, loaded by spec as a researcher's file would be.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgpack
import numpy as np
import pytest

from swarm.config import ConfigError, resolve_run
from swarm.conformance import check_strategy
from swarm.lockstep import Lockstep
from swarm.robot.agent import Agent, StrategyFailure
from swarm.sim import run_config
from tests.conftest import REPO
from world.maze import parse_maze

FAULTY = Path(__file__).resolve().parent / "faulty_strategies.py"
POLICY = "swarm.robot.policy:PolicyStrategy"
MIXED = str(REPO / "examples" / "teams" / "mixed.toml")


def faulty(name: str) -> str:
    return f"{FAULTY}:{name}"


# -- the env plays what the simulator plays ------------------------------------------------------------------

def _env_episode(env, seed: int):
    from swarm.robot.policy import PolicyStrategy, linear_choice

    weights = np.asarray(PolicyStrategy.WEIGHTS)
    obs, _ = env.reset(seed=seed)
    while env.agents:
        obs, *_ = env.step({a: linear_choice(o, weights) for a, o in obs.items()})
    return env


@pytest.mark.parametrize("settings", [
    {"maze": "2013japan", "loss": 0.05, "team": MIXED},  # speed periods, corridor sensing, per-robot ranges
    {"maze": "2011minos", "loss": 0.1, "starts": [(7, 7), (8, 7), (7, 8), (8, 8)]},
    {"maze": "2015apec", "loss": 0.2, "loss_model": "gilbert", "burst_len": 3.0, "max_ticks": 150,
     "stop_on_coverage": False},
], ids=["team", "starts", "fixed-horizon-gilbert"])
def test_the_env_plays_every_run_option_as_the_simulator(settings):
    pytest.importorskip("pettingzoo")
    from swarm.env import parallel_env

    seed = 4
    env = _env_episode(parallel_env(strategy=POLICY, record=True, **settings), seed)
    sim = run_config(resolve_run(strategy=POLICY, seed=seed, **settings))
    assert env.config == resolve_run(strategy=POLICY, seed=seed, **settings)
    assert len(env.rows) > 2
    assert env.rows == sim.rows and env.trajectories == sim.trajectories
    assert (env.config.team is not None) == ("team" in settings)


# -- a strategy's bug fails the run (simulator, conformance, env) --------------------------------------------

def test_receive_that_raises_fails_the_simulated_run_and_the_conformance_check():
    cfg = resolve_run("2013japan", faulty("ReceiveRaises"), seed=1, max_ticks=50)
    with pytest.raises(StrategyFailure, match=r"faulty-receive-v1 of robot \d failed at tick 1: in receive: "
                                              r"RuntimeError: receive is broken"):
        run_config(cfg)
    rep = check_strategy(faulty("ReceiveRaises"), "2013japan", loss=0.0, seed=1, max_ticks=50)
    assert not rep.ok and any("in receive" in p for p in rep.problems), rep


def test_only_malformed_messages_are_rejected():
    """Garbage bytes and a message the strategy rejects as malformed are dropped and counted; a bug in receive
    is not a rejected message."""
    from swarm.protocol import Observation

    obs = Observation(t=0, robot=0, x=0, y=0, walls=9, width=16, height=16, n_robots=4)
    good = Agent(0, 4, 16, 16, "dfs", seed=1)
    good.sense(obs, [(1, b"\xc1"), (1, msgpack.packb("hello")), (1, msgpack.packb([1, 2, 3]))])
    assert good.rejected == 2 and good.received == 1
    bad = Agent(0, 4, 16, 16, faulty("ReceiveRaises"), seed=1)
    bad.sense(obs, [(1, b"\xc1")])  # garbage is still only a rejected message
    assert bad.rejected == 1
    with pytest.raises(StrategyFailure, match="in receive"):
        bad.sense(obs, [(1, msgpack.packb([1, 2, 3]))])


ONE_LINE = {
    "DecideRaises": "in decide: ZeroDivisionError: decide divided by zero",
    "Move99": "decide returned move 99, not one of 0..4",
    "MoveMinus1": "decide returned move -1, not one of 0..4",
    "MoveN": "decide returned move 'N', not one of 0..4",
    "MoveFloat": "decide returned move 2.5, not one of 0..4",
    "Unserialisable": "sent a message msgpack cannot encode",
    "DecideExits": "in decide: SystemExit: 0",
    "InitRaises": "failed while starting: RuntimeError: cannot start",
    "ReceiveRaises": "in receive: RuntimeError: receive is broken",
}


@pytest.mark.parametrize("name", sorted(ONE_LINE))
def test_swarm_sim_says_which_strategy_failed_and_how_in_one_line_exit_1(name, tmp_path):
    p = subprocess.run([sys.executable, "-m", "swarm.sim", "--maze", "2013japan", "--strategy", faulty(name),
                        "--max-ticks", "20", "--out", str(tmp_path / "o")], cwd=REPO, capture_output=True,
                       text=True, timeout=120, check=False)
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0].startswith("python -m swarm.sim: run failed: strategy faulty-"), lines
    assert ONE_LINE[name] in lines[0], lines
    assert not (tmp_path / "o" / "summary.json").exists()  # no results of a failed run


# -- the env: its action space and run seeds -----------------------------------------------------------------

@pytest.mark.parametrize("action", [2.7, np.float32(1.9), None, "1", [2], True, 5, -1, np.int64(9)],
                         ids=repr)
def test_an_action_outside_the_action_space_is_a_value_error_naming_the_agent(action):
    pytest.importorskip("pettingzoo")
    from swarm.env import parallel_env

    env = parallel_env("2013japan", max_ticks=5)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="robot_2: action .* is not in the action space"):
        env.step({"robot_0": 0, "robot_2": action})
    assert env.world.t == 0  # nothing was played
    env.step({"robot_0": np.int64(2), "robot_1": 0})  # numpy integers in range are actions
    assert env.world.t == 1


@pytest.mark.parametrize("seed", [1.5, -1, 2**63, True, "3", np.float64(2.0)], ids=repr)
def test_reset_takes_only_run_seeds(seed):
    pytest.importorskip("pettingzoo")
    from swarm.env import parallel_env

    env = parallel_env("2013japan", max_ticks=5)
    with pytest.raises(ValueError, match="seed must be an integer"):
        env.reset(seed=seed)
    env.reset(seed=np.int64(3))
    assert env.config.seed == 3


@pytest.mark.parametrize("settings", [{"max_ticks": 0}, {"seed": -1}, {"seed": 2**63}], ids=repr)
def test_the_env_refuses_what_a_run_refuses_up_front(settings):
    pytest.importorskip("pettingzoo")
    from swarm.env import parallel_env

    with pytest.raises(ConfigError):
        parallel_env("2013japan", **settings)


# -- both engines alike (real processes) ---------------------------------------------------------------------

#: A 2 x 2 maze: four corner starts cover it before the first tick.
TINY = "+-+-+\n|   |\n+ + +\n|   |\n+-+-+\n"
DETERMINISTIC = ("ticks", "reachable", "covered", "coverage", "overlap", "ticks_to_33", "ticks_to_66",
                 "ticks_to_99", "coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400",
                 "failed", "end", "comm", "links", "strategy", "strategy_id", "maze_id", "robots", "seed")


def _sim_files(cfg, out: Path) -> dict:
    from swarm.sim import run_summary, write_artifacts

    res = run_config(cfg)
    write_artifacts(out, cfg, res, run_summary(cfg, res, "sim", 1.0))
    links = json.loads(json.dumps(res.radio.link_table()))  # as netem's table reaches summary.json
    return json.loads((out / "summary.json").read_text()) | {"links": links}


@pytest.mark.e2e
@pytest.mark.parametrize("maze", ["tiny", "2013japan"])
def test_the_same_configuration_gives_the_same_files_on_both_engines(maze, tmp_path):
    from swarm.launch import run, spec_of

    if maze == "tiny":
        path = tmp_path / "tiny.txt"
        path.write_text(TINY)
        maze = str(path)
        assert Lockstep(resolve_run(maze), parse_maze(TINY)).world.complete  # complete at tick 0
    settings = {"maze": maze, "strategy": "dfs", "loss": 0.05, "seed": 3, "max_ticks": 60}
    runtime = run(spec_of(tmp_path / "runtime", record=False, timeout=180, **settings))
    sim = _sim_files(resolve_run(**{("range_px" if k == "range" else k): v for k, v in settings.items()}),
                     tmp_path / "sim")
    for name in ("metrics.csv", "trajectories.csv"):
        assert (tmp_path / "runtime" / name).read_bytes() == (tmp_path / "sim" / name).read_bytes(), name
    diff = {k: (runtime.get(k), sim.get(k)) for k in DETERMINISTIC if runtime.get(k) != sim.get(k)}
    assert diff == {}


@pytest.mark.e2e
@pytest.mark.parametrize("name,cause", [
    ("InitRaises", "failed while starting: RuntimeError: cannot start"),
    ("DecideExits", "in decide: SystemExit: 0"),
    ("ReceiveRaises", "in receive: RuntimeError: receive is broken"),
    ("DecideSleeps", "is stuck: still computing tick 3"),
])
def test_a_failing_plugin_fails_the_runtime_run_naming_the_robot_and_the_cause(name, cause, tmp_path):
    from swarm.launch import RunFailed, run, spec_of

    spec = spec_of(tmp_path, maze="2013japan", strategy=faulty(name), record=False, tick_timeout=6.0,
                   timeout=150)
    with pytest.raises(RunFailed) as err:
        run(spec)
    line = str(err.value)
    assert "\n" not in line and cause in line, line
    robot = line.split(" (pid")[0]
    assert robot.startswith("robot ") and "exited with status 1" in line, line
    log = (tmp_path / "logs" / f"{robot.replace(' ', '-')}.log").read_text()
    assert cause in log and "callback error" not in log.lower(), log[-2000:]
    # and the simulator fails on the same configuration (a step that never ends aside: the simulator waits)
    if name != "DecideSleeps":
        with pytest.raises(StrategyFailure, match=cause.replace("(", r"\(")):
            run_config(spec.config)
