"""swarm.env: the PettingZoo ParallelEnv over the runtime's cores, its API, seeding, rewards and equality
with the simulator and the real runtime (a trained policy deployed as a strategy)."""

from __future__ import annotations

import json
import pickle
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo", reason="swarm.env needs the rl extra: pip install -e '.[rl]'")

from pettingzoo.test import parallel_api_test  # noqa: E402

from swarm.config import ConfigError, read_config, resolve_run  # noqa: E402
from swarm.env import MazeSwarmEnv, parallel_env  # noqa: E402
from swarm.robot.policy import FEATURES, PolicyStrategy, linear_choice  # noqa: E402
from swarm.sim import run_config  # noqa: E402
from tests.conftest import REPO  # noqa: E402

GREEDY = np.asarray(PolicyStrategy.WEIGHTS)
EXAMPLE = REPO / "examples" / "train_with_pettingzoo.py"


def rollout(env, seed: int, policy=lambda o: linear_choice(o, GREEDY), rng=None):
    """One episode: every step's (observations, rewards, terminations, truncations) and the actions taken."""
    obs, _ = env.reset(seed=seed)
    steps = []
    while env.agents:
        actions = {a: policy(o) if rng is None else int(rng.choice(np.flatnonzero(o["action_mask"])))
                   for a, o in obs.items()}
        obs, rew, term, trunc, _ = env.step(actions)
        steps.append((actions, obs, rew, term, trunc))
    return steps


def same_steps(a, b) -> bool:
    if len(a) != len(b):
        return False
    for (act1, obs1, rew1, te1, tr1), (act2, obs2, rew2, te2, tr2) in zip(a, b):
        if (act1, rew1, te1, tr1) != (act2, rew2, te2, tr2) or obs1.keys() != obs2.keys():
            return False
        for k in obs1:
            if not all(np.array_equal(obs1[k][f], obs2[k][f]) for f in ("observation", "action_mask")):
                return False
    return True


# -- PettingZoo's own checks -------------------------------------------------------------------------------

def test_pettingzoo_parallel_api_test_passes_without_warnings():
    env = parallel_env("2013japan", loss=0.05, max_ticks=300)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=400)
    assert not [str(w.message) for w in caught if issubclass(w.category, UserWarning)]  # API warnings
    assert isinstance(env, MazeSwarmEnv) and isinstance(env, pettingzoo.ParallelEnv)


def test_pettingzoo_parallel_seed_test_passes():
    from pettingzoo.test.seed_test import parallel_seed_test

    parallel_seed_test(lambda: parallel_env("2015apec", loss=0.2, max_ticks=200))


def test_every_observation_is_in_its_space_and_the_mask_is_the_robots_known_walls():
    env = parallel_env("2012japan-ef", loss=0.1, max_ticks=120)
    rng = np.random.default_rng(5)
    obs, _ = env.reset(seed=9)
    while env.agents:
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), a
            k = env.possible_agents.index(a)
            s = env.robots[k].strategy
            x, y = env.world.live_cells()[k]
            assert o["action_mask"].tolist() == [1] + [int(s.map.can_move(x, y, m)) for m in (1, 2, 3, 4)]
            assert o["observation"].shape == (5, len(FEATURES))
            assert not o["observation"][o["action_mask"] == 0].any()  # blocked rows are zero
        obs, *_ = env.step({a: int(rng.integers(5)) for a in env.agents})  # walls included: they are stays


# -- seeding ------------------------------------------------------------------------------------------------

def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    a = rollout(parallel_env("2015apec", loss=0.1), 21)
    b = rollout(parallel_env("2015apec", loss=0.1), 21)
    assert same_steps(a, b) and a[-1][3]["robot_0"]  # the greedy team finished (terminated)
    c = rollout(parallel_env("2015apec", loss=0.1), 22)
    assert not same_steps(a, c)
    # random actions from one generator seed, the env's seed fixed: identical too
    env = parallel_env("2015apec", loss=0.1, max_ticks=150)
    first, again = (rollout(env, 3, rng=np.random.default_rng(1)) for _ in range(2))
    assert same_steps(first, again)


def test_reset_without_a_seed_takes_the_next_seed():
    env = parallel_env("2013japan", loss=0.1, seed=40, max_ticks=50)
    seeds = []
    for _ in range(3):
        env.reset()
        seeds.append(env.config.seed)
    env.reset(seed=7)
    env.reset()
    assert seeds == [40, 41, 42] and env.config.seed == 8


def test_bad_seeds_and_actions_are_errors():
    env = parallel_env("2013japan", max_ticks=5)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="robot_0: action 7"):
        env.step({"robot_0": 7})
    for _ in range(5):
        env.step({})  # missing agents stay
    assert env.agents == [] and env.world.t == 5
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


# -- the same episode as the simulator and the runtime -------------------------------------------------------

@pytest.mark.parametrize("maze,loss,seed", [("2011minos", 0.08, 11), ("2013japan", 0.0, 2),
                                            ("2015apec", 0.3, 5)])
def test_the_env_driven_by_the_strategys_own_policy_is_the_simulators_episode(maze, loss, seed):
    """Actions from PolicyStrategy's default policy, applied outside: the same metrics rows and trajectories
    as swarm.sim running PolicyStrategy itself (which chooses inside each robot)."""
    env = parallel_env(maze, loss=loss, record=True)
    rollout(env, seed)
    sim = run_config(resolve_run(maze, "swarm.robot.policy:PolicyStrategy", loss=loss, seed=seed))
    assert env.rows == sim.rows and env.trajectories == sim.trajectories
    assert env.config == resolve_run(maze, "swarm.robot.policy:PolicyStrategy", loss=loss, seed=seed)


def test_observations_come_from_the_robots_own_knowledge():
    """Cells a teammate explored count as explored only once its message arrived: with every message lost, a
    robot's ``unexplored`` feature stays on for cells only its teammates stood in."""
    def run(loss):
        env = parallel_env("2013japan", loss=loss, max_ticks=60)
        obs, _ = env.reset(seed=1)
        lag = 0
        while env.agents:
            obs, *_ = env.step({a: linear_choice(o, GREEDY) for a, o in obs.items()})
            for k, s in enumerate(r.strategy for r in env.robots):
                truth_others = env.world.visited[[j for j in range(4) if j != k]].any(axis=0)
                lag += int((truth_others & ~s.map.visited).sum())
                assert not (s.map.visited & ~env.world.visited.any(axis=0)).any()  # never knows more
        return lag, env
    lag_lost, env = run(1.0)
    lag_ok, _ = run(0.0)
    assert lag_ok < lag_lost
    for k, r in enumerate(env.robots):  # loss 1: its map is exactly its own visits
        assert np.array_equal(r.strategy.map.visited, env.world.visited[k])


def test_rewards_add_up_to_cells_covered_minus_the_step_cost():
    for team in (False, True):
        env = parallel_env("2015apec", loss=0.05, step_cost=0.25, new_cell_reward=2.0, team_reward=team)
        steps = rollout(env, 4)
        total = sum(sum(r.values()) for _, _, r, _, _ in steps)
        s = env.world.summary()
        per_agent = 2.0 * (s["covered"] - 4) - 0.25 * 4 * s["ticks"]
        assert total == pytest.approx(per_agent * (4 if team else 1))
        if team:
            assert all(len(set(r.values())) == 1 for _, _, r, _, _ in steps)


def test_only_policy_strategies_can_be_driven_and_other_settings_are_checked():
    with pytest.raises(ConfigError, match="PolicyStrategy"):
        parallel_env("2013japan", "dfs")
    with pytest.raises(ConfigError, match="do not fit"):
        parallel_env("2013japan", robots=1000)
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("2013japan", render_mode="human")


def test_a_runs_config_json_makes_the_same_env(tmp_path):
    cfg = resolve_run("2012japan-ef", "swarm.robot.policy:PolicyStrategy", loss=0.2, seed=6, robots=3)
    (tmp_path / "config.json").write_text(json.dumps({**cfg.to_json(), "run_id": "x"}))
    a = parallel_env(config=read_config(str(tmp_path / "config.json")), record=True)
    rollout(a, 6)
    assert a.possible_agents == ["robot_0", "robot_1", "robot_2"]
    assert a.rows == run_config(cfg).rows


def test_render_and_pickle():
    env = parallel_env("2013japan", max_ticks=10, render_mode="ansi")
    env.reset(seed=1)
    text = env.render()
    assert text.count("\n") == 33 and all(str(k) in text for k in range(4))
    clone = pickle.loads(pickle.dumps(env))
    assert same_steps(rollout(env, 2), rollout(clone, 2))


def test_the_core_does_not_need_pettingzoo():
    """Nothing but swarm.env's env class imports PettingZoo; without it, parallel_env says what to install."""
    code = ("import sys; sys.modules['pettingzoo'] = None\n"
            "import swarm.sim, swarm.conformance, swarm.launch, swarm.robot.process\n"
            "import world.process, netem.process\n"
            "import swarm.env\n"
            "assert 'gymnasium' not in sys.modules\n"
            "try:\n    swarm.env.parallel_env('2013japan')\nexcept ImportError as e:\n    print(e)\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "swarm.env needs PettingZoo: pip install -e '.[rl]'"


# -- train, save, run on the real runtime -------------------------------------------------------------------

@pytest.mark.e2e
def test_a_policy_trained_with_the_env_runs_on_the_real_runtime_as_in_the_env(tmp_path):
    """The example, tiny: train a few episodes, save the policy, run it with ``python -m swarm.run --strategy
    examples/train_with_pettingzoo.py:LinearPolicy --param policy=FILE``: the real runtime's metrics.csv and
    trajectories.csv equal the simulator's and the env's episode with the same weights and seed."""
    policy = tmp_path / "policy.json"
    p = subprocess.run([sys.executable, str(EXAMPLE), "--out", str(policy), "--generations", "2",
                        "--population", "3", "--elite", "2", "--episodes", "1", "--max-ticks", "150",
                        "--eval-seeds", "0"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    data = json.loads(policy.read_text())
    assert data["features"] == list(FEATURES) and len(data["weights"]) == len(FEATURES)
    spec = f"{EXAMPLE}:LinearPolicy"
    flags = ["--maze", "2013japan", "--strategy", spec, "--param", f"policy={policy}", "--loss", "0.05",
             "--seed", "3", "--max-ticks", "400"]
    run = subprocess.run([sys.executable, "-m", "swarm.run", *flags, "--no-record", "--out",
                          str(tmp_path / "run")], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    sim = subprocess.run([sys.executable, "-m", "swarm.sim", *flags, "--out", str(tmp_path / "sim")],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr[-3000:]
    for name in ("metrics.csv", "trajectories.csv"):
        assert (tmp_path / "run" / name).read_bytes() == (tmp_path / "sim" / name).read_bytes(), name
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["strategy"] == f"trained-linear-v1[policy={policy}]"
    # The env, the same seed, the weights applied outside the robots: the same episode.
    env = parallel_env("2013japan", spec, params={"policy": str(policy)}, loss=0.05, max_ticks=400,
                       record=True)
    rollout(env, 3, policy=lambda o: linear_choice(o, np.asarray(data["weights"])))
    assert env.trajectories == [(int(t), int(k), int(x), int(y)) for t, k, x, y in
                                (line.split(",") for line in
                                 (tmp_path / "run" / "trajectories.csv").read_text().splitlines()[1:])]
    assert env.world.t == summary["ticks"]


@pytest.mark.e2e
def test_the_trained_policy_strategy_needs_a_readable_policy_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    for param, needle in ((["--param", f"policy={bad}"], "not a mazeswarm-linear-policy/1 file"),
                          ([], "needs --param policy=FILE")):
        p = subprocess.run([sys.executable, "-m", "swarm.conformance", "--strategy",
                            f"{EXAMPLE}:LinearPolicy", *param, "--maze", "2013japan"], cwd=REPO,
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


@pytest.mark.e2e
def test_the_benchmark_prints_the_envs_rate_beside_the_simulators():
    """A tiny run of experiments.bench_env: it measures (the figures themselves are not checked here)."""
    p = subprocess.run([sys.executable, "-m", "experiments.bench_env", "--ticks", "30", "--repeats", "1"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rates = {line.split(" median")[0].strip(): [float(v) for v in re.findall(r"(?:median|best) +(\d+)", line)]
             for line in p.stdout.splitlines() if " median " in line}
    assert len(rates) == 4 and {"env, random actions (team steps/s)", "env, greedy policy-v1 (team steps/s)",
                                "sim policy-v1 (ticks/s)"} < set(rates)
    assert any(re.fullmatch(r"sim dfs-v\d+ \(ticks/s\)", k) for k in rates), rates
    assert all(len(r) == 3 and min(r) > 0 for r in rates.values()), rates  # wall median, best; CPU median
    assert "load average before:" in p.stdout and "target >= 3000 team steps/s" in p.stdout
    bad = subprocess.run([sys.executable, "-m", "experiments.bench_env", "--robots", "0"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--robots" in bad.stderr


def test_the_policy_strategys_fast_merge_is_the_base_classs():
    """PolicyStrategy.receive inlines Strategy.receive for [x, y, walls]: the same errors and the same state
    on every kind of message, well-formed or not."""
    from swarm.robot.strategy import Strategy

    rng = np.random.default_rng(0)
    fast, base = (PolicyStrategy(0, 3, 5, 4, np.random.default_rng(1)) for _ in range(2))
    for s in (fast, base):
        s.observe(0, 2, 1, 0b0101)
    candidates = [[2, 1, 0b0101], [2, 1, 0b0011], [4, 3, 9], [5, 0, 1], [0, 4, 1], [1, 1, 16], [1, 1, -1],
                  [1, 1], [1, 1, 2, 3], [1.0, 1, 2], [True, 1, 2], "x", None, [[1], 1, 2], (1, 1, 2)]
    for i in range(3000):
        msg = candidates[i % len(candidates)] if i < 2 * len(candidates) else \
            [int(v) for v in rng.integers(-1, 17, 3)]
        src = int(rng.integers(1, 3))
        outcome = []
        for s, receive in ((fast, fast.receive), (base, lambda a, b: Strategy.receive(base, a, b))):
            s.t = i // 7
            try:
                receive(src, msg)
                outcome.append(None)
            except (ValueError, TypeError, KeyError, IndexError) as e:
                outcome.append((type(e), str(e)))
        assert outcome[0] == outcome[1], msg
    for field in ("walls", "sensed", "visited", "own"):
        assert np.array_equal(getattr(fast.map, field), getattr(base.map, field)), field
    assert fast.teammates == base.teammates
