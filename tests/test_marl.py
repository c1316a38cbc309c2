"""marl-v1: a policy trained with stable-baselines3 PPO through SuperSuit, run on both engines.

A tiny training run (one rollout) end to end, the exported network against SB3's own, the window observation
of the env against the strategy's for the same knowledge, the same trajectories and bytes on the simulator
and the multi-process runtime, and bad policy files as one-line errors before anything starts.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch", reason="marl-v1 needs PyTorch (pip install torch==2.13.0, then -e '.[marl]')")
pytest.importorskip("stable_baselines3", reason="the [marl] extra is not installed")
pytest.importorskip("supersuit", reason="the [marl] extra is not installed")

from swarm.config import ConfigError, resolve_run  # noqa: E402
from swarm.robot import window  # noqa: E402
from swarm.robot.strategies import marl  # noqa: E402
from swarm.sim import simulate  # noqa: E402
from tests.conftest import REPO, run_swarm  # noqa: E402
from world.maze import load_maze, training_mazes  # noqa: E402

TRAIN_MAZE = training_mazes()[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """(policy file, SB3 model) of one PPO rollout on one training maze."""
    from experiments import train_marl

    out = tmp_path_factory.mktemp("marl")
    model, weights, rows, record = train_marl.train([TRAIN_MAZE], 300, 7, envs=1, max_ticks=50)
    train_marl.write_outputs(out, weights, (16, 16), rows, record)
    return out / "policy.npz", model


def test_training_writes_policy_curve_and_figure(trained) -> None:
    path, _ = trained
    policy = marl.read(path)
    head = policy["header"]
    assert head["strategy"] == "marl-v1" and head["obs"] == window.LAYOUT
    assert head["obs_size"] == window.OBS_SIZE
    assert head["maze_size"] == [16, 16] and head["training"]["seed"] == 7
    assert head["training"]["mazes"] == [load_maze(TRAIN_MAZE).maze_id]
    # One rollout: 256 ticks of 4 robots; 50-tick episodes, so 5 finished.
    assert head["training"]["agent_steps"] == 1024
    rows = (path.parent / "curve.csv").read_text().splitlines()
    assert rows[0] == "episode,agent_steps,maze,seed,ticks,reached_99,team_return,wall_s" and len(rows) == 6
    assert all(int(r.split(",")[3]) >= 1000 for r in rows[1:])  # training seeds, disjoint from evaluation's
    assert (path.parent / "curve.png").stat().st_size > 0


def test_exported_network_gives_sb3s_logits(trained) -> None:
    import torch

    path, model = trained
    net = marl.Network(marl.read(path)["weights"])
    from swarm.env import parallel_env

    env = parallel_env("2013japan", obs="window")
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        for ob in obs.values():
            t = {k: torch.as_tensor(v[None]) for k, v in ob.items()}
            with torch.no_grad():
                want = model.policy.get_distribution(t).distribution.logits.numpy()[0]
            have = net.logits(ob["action_mask"], ob["observation"])
            have = have - np.logaddexp.reduce(have.astype(np.float64))  # SB3 keeps normalised logits
            np.testing.assert_allclose(have, want, atol=1e-5)
        obs, *_ = env.step({a: int(np.flatnonzero(o["action_mask"])[-1]) for a, o in obs.items()})


def test_env_window_observation_is_the_strategys(trained, monkeypatch) -> None:
    """The simulator's marl-v1 robots and the env (obs="window", steered with the same moves) see the same
    numbers at every tick: one function of the same knowledge."""
    path, _ = trained
    seen: dict[tuple[int, int], tuple[np.ndarray, int]] = {}
    choose = marl.Marl.choose

    def probe(self, obs):
        move = choose(self, obs)
        seen[(self.t, self.robot_id)] = (window.window_observation(self, obs)["observation"], move)
        return move

    monkeypatch.setattr(marl.Marl, "choose", probe)
    ticks = 25
    simulate(load_maze("2015apec"), "marl", seed=4, loss=0.1, max_ticks=ticks, stop_on_coverage=False,
             params={"policy": str(path)})
    from swarm.env import agent_name, parallel_env

    env = parallel_env("2015apec", obs="window", seed=4, loss=0.1, max_ticks=ticks, stop_on_coverage=False)
    obs, _ = env.reset(seed=4)
    for t in range(ticks):
        for k in range(4):
            np.testing.assert_array_equal(obs[agent_name(k)]["observation"], seen[(t, k)][0])
        obs, *_ = env.step({agent_name(k): seen[(t, k)][1] for k in range(4)})
    assert len(seen) == 4 * ticks


def test_both_ways_of_acting_are_reproducible_and_sampling_follows_the_policy(trained) -> None:
    path, _ = trained
    runs = {act: [simulate(load_maze("2013japan"), "marl", seed=2, max_ticks=30, stop_on_coverage=False,
                           params={"policy": str(path), "act": act}).trajectories for _ in range(2)]
            for act in ("sample", "greedy")}
    assert all(a == b for a, b in runs.values())
    assert runs["sample"][0] != runs["greedy"][0]


def test_policy_is_bound_to_its_content(trained, tmp_path) -> None:
    path, _ = trained
    sha = marl.read(path)["sha256"][:12]
    cfg = resolve_run("2013japan", "marl", params={"policy": str(path)})
    assert cfg.strategy_id == "marl-v1"
    assert cfg.strategy_params["policy"] == f"{path.resolve()}#sha256={sha}"
    # Another policy written to the bound path afterwards: the configuration's robots refuse it.
    other = tmp_path / "p.npz"
    other.write_bytes(path.read_bytes())
    bound = resolve_run("2013japan", "marl", params={"policy": str(other)}).strategy_params["policy"]
    w = marl.read(path)["weights"]
    marl.save(other, {**w, "b2": w["b2"] + 1}, (16, 16), {})
    with pytest.raises(ConfigError, match="content changed"):
        resolve_run("2013japan", "marl", params={"policy": bound})


def _npz(path: Path, meta: dict | None, **arrays) -> Path:
    buf = io.BytesIO()
    if meta is not None:
        arrays["header"] = np.array(json.dumps(meta))
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    return path


def test_bad_policy_files_are_one_line_errors(trained, tmp_path) -> None:
    path, _ = trained
    good = marl.read(path)
    head, w = good["header"], good["weights"]
    data = path.read_bytes()
    (tmp_path / "garbage.npz").write_bytes(b"\x00garbage" * 100)
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    cases = {
        "missing": (tmp_path / "nope.npz", "cannot read"),
        "garbage": (tmp_path / "garbage.npz", "not a marl-v1 policy"),
        "truncated": (tmp_path / "trunc.npz", "not a marl-v1 policy"),
        "arrays": (_npz(tmp_path / "a.npz", head, w0=w["w0"]), "its arrays are"),
        "pickle": (_npz(tmp_path / "o.npz", None, header=np.array([{"x": 1}], dtype=object),
                        **w), "not a marl-v1 policy"),
        "format": (_npz(tmp_path / "f.npz", {**head, "format": "x"}, **w), "format is not"),
        "strategy": (_npz(tmp_path / "s.npz", {**head, "strategy": "commrl-v2"}, **w), "is for 'commrl-v2'"),
        "obs layout": (_npz(tmp_path / "l.npz", {**head, "obs": "window-r9-v1"}, **w),
                       "trained on observation"),
        "obs size": (_npz(tmp_path / "z.npz", head, **{**w, "w0": w["w0"][:, :-3]}), "expected float32"),
        "not finite": (_npz(tmp_path / "n.npz", head, **{**w, "b1": w["b1"] * np.nan}), "not finite"),
        "dtype": (_npz(tmp_path / "d.npz", head, **{**w, "b2": w["b2"].astype(np.float64)}),
                  "expected float32"),
        "maze size": (_npz(tmp_path / "m.npz", {**head, "maze_size": [32, 32]}, **w), "trained on 32x32"),
    }
    for name, (p, why) in cases.items():
        with pytest.raises(ConfigError, match=why) as e:
            resolve_run("2013japan", "marl", params={"policy": str(p)})
        assert "\n" not in str(e.value), name
    with pytest.raises(ConfigError, match="needs --param policy=FILE"):
        resolve_run("2013japan", "marl")
    with pytest.raises(ConfigError, match="trained on 16x16 mazes, not 32x32"):
        resolve_run("japan2016hef", "marl", params={"policy": str(path)})


def test_a_bad_policy_stops_the_run_before_it_starts(tmp_path) -> None:
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 not really")
    p = subprocess.run([sys.executable, "-m", "swarm.run", "--maze", "2013japan", "--strategy", "marl",
                        "--param", f"policy={tmp_path / 'bad.npz'}", "--out", str(tmp_path / "run")],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and "not a marl-v1 policy" in p.stderr, p.stderr
    assert not (tmp_path / "run").exists()


def test_the_core_and_the_check_import_no_torch(trained) -> None:
    """Torch is imported by marl-v1's robots only: checking a policy and resolving a run need numpy alone."""
    path, _ = trained
    code = ("import sys; import swarm.sim, swarm.run, swarm.env, swarm.robot.strategies.marl; "
            "from swarm.config import resolve_run; "
            f"resolve_run('2013japan', 'marl', params={{'policy': {str(path)!r}}}); "
            "assert 'torch' not in sys.modules, 'torch imported'")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr


def test_train_cli_rejects_bad_input_with_one_line(tmp_path) -> None:
    from experiments import train_marl

    for argv, why in ((["--steps", "0"], "--steps"), (["--steps", "10", "--algo", "dqn"], "--algo"),
                      (["--steps", "10", "--mazes", "2013japan", "32x32"], "one size")):
        p = subprocess.run([sys.executable, "-m", "experiments.train_marl", *argv, "--out",
                            str(tmp_path / "o")], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and why in p.stderr and p.stderr.strip().count("\n") <= 1, p.stderr
    assert train_marl.ALGOS == ("ppo",)


@pytest.mark.e2e
def test_runtime_and_simulator_play_the_same_trajectories_and_bytes(trained, tmp_path) -> None:
    path, _ = trained
    params = {"policy": str(path)}
    s = run_swarm(tmp_path, maze="2015apec", strategy="marl", params=params, loss=0.1, seed=4, max_ticks=40,
                  stop_on_coverage=False, record=False)
    sim = simulate(load_maze("2015apec"), "marl", loss=0.1, seed=4, max_ticks=40, stop_on_coverage=False,
                   params=params)
    traj = (tmp_path / "trajectories.csv").read_text().splitlines()[1:]
    assert [tuple(map(int, r.split(","))) for r in traj] == [tuple(r) for r in sim.trajectories]
    for k in ("ticks", "coverage", "overlap"):
        assert s[k] == sim.summary[k], k
    assert s["comm"] == sim.summary["comm"]
