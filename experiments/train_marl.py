"""Train the marl-v1 policy with stable-baselines3 PPO on the PettingZoo env, through SuperSuit.

One policy shared by every robot (parameter sharing): SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns
the env's robots into the entries of a vectorised env and ``concat_vec_envs_v1`` runs ``--envs`` episodes side
by side, so SB3's PPO (``MultiInputPolicy``, a tanh MLP) learns one network from all of them. Observations are
swarm.robot.window's (``parallel_env(obs="window")``: move, frontier and local-window features of the
robot's own knowledge; the very function marl-v1 applies when it runs the policy); rewards are the env's
defaults (1 for entering a cell no robot stood in, -0.01 per step, per robot); messages are the env's
strategy's (one ``[x, y, walls]`` broadcast per robot per tick).

Training mazes only: each episode is a maze of ``--mazes`` (default: the shipped ``train`` set, none of them a
paper or evaluation maze) in a seeded random order, with a run seed drawn from 1000..999999 (evaluation uses
seeds below 1000). ``--steps`` counts agent-steps (one robot's move in one tick), SB3's timesteps here.
``--minutes`` stops the learning earlier, at the end of the rollout where the wall time runs out.

Writes into ``--out``: ``policy.npz`` (the network for ``--strategy marl --param policy=FILE``;
swarm.robot.strategies.marl), ``curve.csv`` (one row per finished training episode: agent-steps so far, maze,
seed, ticks, whether it reached 99% coverage, the team's return) and ``curve.png``.

Usage::

    python -m experiments.train_marl --algo ppo --steps 1000000 --seed 1 --out runs/marl --minutes 25
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from swarm.config import ConfigError
from swarm.flag_types import Parser, add_list, int_range, output_dir, positive, probability, team_size
from world.maze import MazeError, load_maze, training_mazes
from world.mazesets import expand

PROG = "python -m experiments.train_marl"
SMOOTH = 20
ALGOS = ("ppo",)
#: PPO's settings (SB3's defaults but for the rollout length, batch, epochs and the entropy bonus).
PPO = {"n_steps": 256, "batch_size": 512, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.99,
       "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.01}
HIDDEN = (128, 128)


def maze_cycle(mazes: list[str], seed: int, *, robots: int, max_ticks: int, loss: float):
    """A PettingZoo ParallelEnv playing one training maze per episode (``obs="window"``), the mazes in a
    random order and the run seeds drawn from 1000..999999, both from ``seed`` (reset(seed=s) restarts them
    from s, as SuperSuit's vector envs do with seed + i for their i-th copy)."""
    from pettingzoo import ParallelEnv

    from swarm.env import parallel_env

    class MazeCycle(ParallelEnv):
        metadata = {"name": "mazeswarm_cycle_v1", "is_parallelizable": True, "render_modes": []}
        render_mode = None

        def __init__(self) -> None:
            self.envs = [parallel_env(m, obs="window", robots=robots, max_ticks=max_ticks, loss=loss)
                         for m in mazes]
            self.names = mazes
            self.possible_agents = list(self.envs[0].possible_agents)
            self.agents: list[str] = []
            self.log: list[dict[str, Any]] = []  # finished episodes
            self._seed(seed)
            self.env = self.envs[0]

        def _seed(self, s: int) -> None:
            self.rng = np.random.default_rng(s)
            self.order: list[int] = []

        def observation_space(self, agent):
            return self.envs[0].observation_space(agent)

        def action_space(self, agent):
            return self.envs[0].action_space(agent)

        def reset(self, seed=None, options=None):
            if seed is not None:
                self._seed(int(seed))
            if not self.order:
                self.order = list(self.rng.permutation(len(self.envs)))
            self.k = int(self.order.pop())
            self.env = self.envs[self.k]
            self.run_seed = int(self.rng.integers(1000, 1_000_000))
            self.ret = 0.0
            obs, infos = self.env.reset(seed=self.run_seed)
            self.agents = list(self.env.agents)
            return obs, infos

        def step(self, actions):
            obs, rew, term, trunc, infos = self.env.step(actions)
            self.ret += float(sum(rew.values()))
            self.agents = list(self.env.agents)
            if not self.agents:
                self.log.append({"maze": self.names[self.k], "seed": self.run_seed, "ticks": self.env.world.t,
                                 "reached_99": int(any(term.values())), "team_return": round(self.ret, 3)})
            return obs, rew, term, trunc, infos

    return MazeCycle()


def export(model) -> dict[str, np.ndarray]:
    """The policy network of an SB3 ``MultiInputPolicy`` (features: the flattened Dict observation; a tanh
    MLP; the action head) as marl-v1's weights."""
    pol = model.policy
    layers = [m for m in pol.mlp_extractor.policy_net if hasattr(m, "weight")] + [pol.action_net]
    if len(layers) != 3:
        raise RuntimeError(f"expected two hidden layers and the action head, got {len(layers)} layers")
    out = {}
    for i, lin in enumerate(layers):
        out[f"w{i}"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        out[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    return out


def train(mazes: list[str], steps: int, seed: int, *, envs: int = 2, robots: int = 4, max_ticks: int = 400,
          loss: float = 0.0, minutes: float | None = None, threads: int = 1, progress=None):
    """Run PPO; returns (model, weights, curve rows, training record)."""
    import supersuit as ss
    import torch
    from stable_baselines3 import PPO as Ppo
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(threads)
    base = maze_cycle(mazes, seed, robots=robots, max_ticks=max_ticks, loss=loss)
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(base), envs, num_cpus=0,
                                base_class="stable_baselines3")
    cycles = [v.par_env for v in vec.venv.vec_envs]
    # SuperSuit's vector env has no seed() for SB3 to call (PPO(seed=...) fails on it): seed the copies (each
    # its own maze order and run seeds) and SB3's generators (network initialisation, action sampling) here.
    for i, c in enumerate(cycles):
        c._seed(seed + i)
    set_random_seed(seed)
    rows: list[dict[str, Any]] = []
    started = time.monotonic()
    deadline = None if minutes is None else started + 60.0 * minutes

    class Curve(BaseCallback):
        """Collects the finished episodes; after the rollout in which the wall time ran out, stops the
        learning at the next step (the last rollout is trained on first)."""

        out_of_time = False

        def _on_step(self) -> bool:
            for c in cycles:
                while c.log:
                    rows.append({"episode": len(rows) + 1, "agent_steps": self.num_timesteps, **c.log.pop(0),
                                 "wall_s": round(time.monotonic() - started, 1)})
                    if progress:
                        progress(rows[-1])
            return not self.out_of_time

        def _on_rollout_end(self) -> None:
            self.out_of_time = deadline is not None and time.monotonic() > deadline

    model = Ppo("MultiInputPolicy", vec, device="cpu", verbose=0,
                policy_kwargs={"net_arch": {"pi": list(HIDDEN), "vf": list(HIDDEN)}}, **PPO)
    model.learn(total_timesteps=steps, callback=Curve())
    wall = time.monotonic() - started
    ticks = np.array([r["ticks"] for r in rows]) if rows else np.zeros(0)
    record = {"library": "stable-baselines3 PPO + SuperSuit", "algo": "ppo", "seed": seed,
              "agent_steps": int(model.num_timesteps), "episodes": len(rows), "wall_s": round(wall, 1),
              "mazes": [load_maze(m).maze_id for m in mazes], "robots": robots, "max_ticks": max_ticks,
              "loss": loss, "envs": envs, "ppo": PPO, "hidden": list(HIDDEN), "threads": threads,
              "reward": "1 per new cell, -0.01 per step, per robot",
              "first_mean_ticks": float(ticks[:SMOOTH].mean()) if ticks.size else None,
              "last_mean_ticks": float(ticks[-SMOOTH:].mean()) if ticks.size else None}
    return model, export(model), rows, record


def moving_average(x: np.ndarray, k: int = SMOOTH) -> np.ndarray:
    c = np.cumsum(np.insert(x.astype(float), 0, 0.0))
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - k)
    return (c[idx] - c[lo]) / (idx - lo)


def write_curve(out: Path, rows: list[dict], record: dict) -> None:
    fields = ["episode", "agent_steps", "maze", "seed", "ticks", "reached_99", "team_return", "wall_s"]
    with open(out / "curve.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=fields)
        wr.writeheader()
        wr.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=120)
    if rows:
        x = np.array([r["agent_steps"] for r in rows])
        t = np.array([r["ticks"] for r in rows])
        ok = np.array([r["reached_99"] for r in rows], dtype=bool)
        ax.plot(x[ok], t[ok], ".", ms=3, alpha=0.4, label="episode: ticks to 99%")
        ax.plot(x[~ok], t[~ok], "x", ms=3, alpha=0.4, label="episode cut at the horizon (censored)")
        ax.plot(x, moving_average(t), "-", lw=2, label=f"moving average of ticks ({SMOOTH} episodes)")
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("episode ticks")
    ax.set_title(f"marl-v1: PPO on {len(record['mazes'])} training mazes, seed {record['seed']}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "curve.png")
    plt.close(fig)


def write_outputs(out: Path, weights: dict[str, np.ndarray], maze_size: tuple[int, int], rows: list[dict],
                  record: dict) -> str:
    """``policy.npz``, ``curve.csv`` and ``curve.png`` into ``out``; returns the policy's SHA-256."""
    from swarm.robot.strategies import marl

    out.mkdir(parents=True, exist_ok=True)
    sha = marl.save(out / "policy.npz", weights, maze_size, record)
    write_curve(out, rows, record)
    return sha


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=ALGOS, default="ppo", help="the learner (stable-baselines3 PPO)")
    p.add_argument("--steps", type=int_range(1, 10**9), required=True,
                   help="agent-steps to train (SB3 timesteps)")
    p.add_argument("--seed", type=int_range(0, 2**32 - 1), default=1,
                   help="training seed: maze order, run seeds, network initialisation (default 1)")
    p.add_argument("--out", type=output_dir, required=True,
                   help="folder for policy.npz and the learning curve")
    add_list(p, "--mazes", default=None, help="training mazes: names, files or sets (default: train)")
    p.add_argument("--envs", type=int_range(1, 64), default=2,
                   help="episodes played side by side (default 2)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--max-ticks", type=int_range(1, 10**6), default=400, help="episode horizon (default 400)")
    p.add_argument("--loss", type=probability, default=0.0, help="packet loss during training (default 0)")
    p.add_argument("--minutes", type=positive, default=None, help="stop after this wall time (minutes)")
    p.add_argument("--threads", type=int_range(1, 64), default=1, help="torch threads (default 1)")
    a = p.parse_args(argv)
    mazes = expand(a.mazes) if a.mazes else training_mazes()
    try:
        sizes = {load_maze(m).walls.shape for m in mazes}
        if len(sizes) != 1:
            raise ValueError("training mazes must all have one size (a policy is made for one maze size)")
        import stable_baselines3  # noqa: F401
        import supersuit  # noqa: F401
    except ImportError as e:
        p.error(f"{e.name or e} is not installed: pip install torch==2.13.0 && pip install -e '.[marl]'")
    except (ConfigError, MazeError, ValueError) as e:
        p.error(str(e))

    def progress(r: dict) -> None:
        if r["episode"] % 10 == 0:
            print(f"{r['agent_steps']} agent-steps, episode {r['episode']}: {r['maze']} {r['ticks']} ticks "
                  f"({'99%' if r['reached_99'] else 'cut'}), {r['wall_s']} s", file=sys.stderr, flush=True)

    _, weights, rows, record = train(mazes, a.steps, a.seed, envs=a.envs, robots=a.robots,
                                     max_ticks=a.max_ticks, loss=a.loss, minutes=a.minutes, threads=a.threads,
                                     progress=progress)
    (h, w), = sizes
    sha = write_outputs(Path(a.out), weights, (w, h), rows, record)
    print(f"{record['agent_steps']} agent-steps, {record['episodes']} episodes in {record['wall_s']} s; mean "
          f"episode ticks: first {SMOOTH} {record['first_mean_ticks']}, last {SMOOTH} "
          f"{record['last_mean_ticks']}")
    print(f"policy {out / 'policy.npz'} sha256 {sha[:12]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
