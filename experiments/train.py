"""Train a strategy's policy over many episodes (the paper's Algorithm 1) and write it to one file.

Algorithm 1 of the paper loops "for each episode": run the episode with the current policy, add up its reward,
"update agent's policy pi using gradient ascent on R". Here the policy is the vector of weights a strategy
gives the terms of its reward (``POLICY_WEIGHTS``, e.g. commrl's Eq. 2 weights, revisit cost, repelling and
intent weights, sub-maze bonus; swarm.robot.strategies.policy_file), the episode's return is ``R = -ticks to 99%
coverage`` (an episode that never gets there counts as ``--max-ticks``), and the gradient of R is estimated
from the episodes themselves by antithetic evolution strategies (Salimans et al. 2017, "Evolution strategies
as a scalable alternative to reinforcement learning"; a parameter-exploring policy gradient): each iteration
draws ``--batch / 2`` directions ``e ~ N(0, I)``, runs the weights ``w + sigma * scale * e`` and
``w - sigma * scale * e`` on one training maze with one seed (the same for all of them, so the maze's
difficulty cancels), turns the returns into centred ranks and steps ``w += lr * scale * mean(rank * e) /
sigma``, clipped to each parameter's bounds (``scale`` = max(|default|, 0.2) per weight).

Episodes run in-process (swarm.sim, the same cores as the distributed runtime) in a pool of ``--jobs``
processes; the result does not depend on ``--jobs``. Training mazes default to the shipped training set
(``world/mazes/train/``, none of them a paper maze); episode seeds are drawn from 1000..999999, so neither
mazes nor seeds overlap the evaluation (the 17 paper mazes, seeds 1..10).

Writes into ``--out``: ``policy.json`` (the weights, the training configuration, a content hash; load it with
``--param policy=FILE``), ``curve.csv`` (one row per episode) and ``curve.png`` (ticks to 99% per episode and
their moving average).

Usage::

    python -m experiments.train --strategy commrl --episodes 200 --seed 1 --out runs/train-commrl
"""

from __future__ import annotations

import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from swarm.config import ConfigError, resolve_run
from swarm.flag_types import Parser, add_list, int_range, output_dir, positive, probability, team_size
from swarm.robot.strategies import StrategyError, load
from swarm.robot.strategies import policy_file as policy
from swarm.sim import run_config
from world.maze import MazeError, load_maze, training_mazes
from world.mazesets import expand

SMOOTH = 20


def episode(task: tuple[str, dict[str, float], str, int, float, int, int]) -> int:
    """Ticks to 99% of one episode with the given weights (``max_ticks`` if never reached)."""
    strategy, w, maze, seed, loss, robots, max_ticks = task
    cfg = resolve_run(maze, strategy, params=w, robots=robots, seed=seed, max_ticks=max_ticks, loss=loss,
                      range_px=1500.0)
    t99 = run_config(cfg).summary["ticks_to_99"]
    return max_ticks if t99 is None else int(t99)


def centred_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks scaled to [-0.5, 0.5] (ties share their mean rank)."""
    from scipy.stats import rankdata

    return (rankdata(x) - 1) / max(1, x.size - 1) - 0.5


def moving_average(x: np.ndarray, k: int = SMOOTH) -> np.ndarray:
    """Mean of the last up to ``k`` values at each position."""
    c = np.cumsum(np.insert(x.astype(float), 0, 0.0))
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - k)
    return (c[idx] - c[lo]) / (idx - lo)


def train(strategy: str, mazes: list[str], episodes: int, seed: int, *, batch: int = 4, sigma: float = 0.3,
          lr: float = 0.05, loss: float = 0.0, robots: int = 4, max_ticks: int = 1000, jobs: int = 2,
          progress=None) -> tuple[dict, list[dict]]:
    """Run the training; returns (policy document, one row per episode)."""
    cls = load(strategy)
    names = tuple(getattr(cls, "POLICY_WEIGHTS", ()))
    if not names or "policy" not in cls.PARAMS:
        raise StrategyError(f"{cls.id} cannot be trained (it declares no POLICY_WEIGHTS)")
    if batch < 2 or batch % 2:
        raise ValueError(f"--batch must be an even number >= 2, got {batch}")
    params = {n: cls.PARAMS[n] for n in names}
    w = np.array([float(params[n].default) for n in names])
    w0 = w.copy()
    scale = np.maximum(np.abs(w0), 0.2)
    lo = np.array([-np.inf if params[n].lo is None else params[n].lo for n in names])
    hi = np.array([np.inf if params[n].hi is None else params[n].hi for n in names])
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(mazes))
    rows: list[dict] = []
    started = time.monotonic()
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        for it in range(episodes // batch):
            maze = mazes[int(order[it % len(mazes)])]
            ep_seed = int(rng.integers(1000, 1_000_000))
            eps = rng.standard_normal((batch // 2, len(names)))
            cands = [np.clip(w + sign * sigma * scale * e, lo, hi) for e in eps for sign in (1.0, -1.0)]
            tasks = [(cls.id, dict(zip(names, map(float, c))), maze, ep_seed, loss, robots, max_ticks)
                     for c in cands]
            t99 = np.array(list(pool.map(episode, tasks)) if pool else [episode(t) for t in tasks])
            u = centred_ranks(-t99.astype(float))
            grad = ((u[0::2] - u[1::2])[:, None] * eps).sum(axis=0) / (batch * sigma)
            w = np.clip(w + lr * scale * grad, lo, hi)
            for c, t in zip(cands, t99):
                rows.append({"episode": len(rows) + 1, "iteration": it + 1, "maze": maze, "seed": ep_seed,
                             "ticks_to_99": int(t), **{n: float(v) for n, v in zip(names, c)}})
            if progress:
                progress(len(rows), episodes, float(t99.mean()))
    finally:
        if pool:
            pool.shutdown()
    t = np.array([r["ticks_to_99"] for r in rows])
    sm = moving_average(t)
    for r, v in zip(rows, sm):
        r["smoothed"] = round(float(v), 3)
    training = {"strategy": cls.id, "mazes": [load_maze(m).maze_id for m in mazes], "episodes": len(rows),
                "seed": seed, "batch": batch, "sigma": sigma, "lr": lr, "loss": loss, "robots": robots,
                "max_ticks": max_ticks, "return": "-ticks_to_99", "method": "antithetic ES, centred ranks",
                "initial": dict(zip(names, map(float, w0))),
                "first_mean_ticks_to_99": float(t[:SMOOTH].mean()),
                "last_mean_ticks_to_99": float(t[-SMOOTH:].mean()),
                "wall_s": round(time.monotonic() - started, 1)}
    return policy.make(cls.id, dict(zip(names, map(float, w))), training), rows


def write_outputs(out: Path, doc: dict, rows: list[dict]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    policy.save(doc, out / "policy.json")
    with open(out / "curve.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = np.array([r["episode"] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=120)
    ax.plot(ep, [r["ticks_to_99"] for r in rows], ".", ms=3, alpha=0.4, label="episode")
    ax.plot(ep, [r["smoothed"] for r in rows], "-", lw=2, label=f"moving average ({SMOOTH})")
    ax.set_xlabel("training episode")
    ax.set_ylabel("ticks to 99% coverage")
    ax.set_title(f"{doc['strategy']}: training on {len(doc['training']['mazes'])} mazes, seed "
                 f"{doc['training']['seed']}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "curve.png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.train", description=__doc__.splitlines()[0])
    p.add_argument("--strategy", required=True, help="a trainable strategy (commrl, memory-greedy)")
    add_list(p, "--mazes", default=None, help="training mazes: names, files or sets (world.mazesets; default: "
                                               "train, every shipped train/NAME)")
    p.add_argument("--episodes", type=int_range(2, 10**6), default=200, help="training episodes (default 200)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1,
                   help="training seed: episode seeds and perturbations derive from it (default 1)")
    p.add_argument("--out", type=output_dir, required=True, help="folder for policy.json and the learning curve")
    p.add_argument("--batch", type=int_range(2, 10**4), default=4, help="episodes per update (an even number)")
    p.add_argument("--sigma", type=positive, default=0.3,
                   help="perturbation size, in units of each weight's scale")
    p.add_argument("--lr", type=positive, default=0.05, help="step size, in units of each weight's scale")
    p.add_argument("--loss", type=probability, default=0.0, help="packet loss during training (default 0)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000, help="horizon in ticks (default 1000)")
    p.add_argument("--jobs", type=int_range(1, 256), default=2, help="worker processes (default 2)")
    a = p.parse_args(argv)
    mazes = expand(a.mazes) if a.mazes else training_mazes()
    try:
        if a.batch < 2 or a.batch % 2:
            raise ValueError(f"--batch must be an even number >= 2, got {a.batch}")
        if a.episodes < a.batch:
            raise ValueError(f"--episodes must be at least --batch ({a.batch})")
        for m in mazes:
            resolve_run(m, a.strategy, robots=a.robots)
        cls = load(a.strategy)
        if not getattr(cls, "POLICY_WEIGHTS", ()):
            raise StrategyError(f"{cls.id} cannot be trained (it declares no POLICY_WEIGHTS)")
    except (ConfigError, MazeError, StrategyError, ValueError) as e:
        p.error(str(e))

    def progress(done: int, total: int, mean: float) -> None:
        print(f"episodes {done}/{total}: batch mean ticks to 99% {mean:.1f}", file=sys.stderr, flush=True)

    doc, rows = train(a.strategy, mazes, a.episodes, a.seed, batch=a.batch, sigma=a.sigma, lr=a.lr,
                      loss=a.loss, robots=a.robots, max_ticks=a.max_ticks, jobs=a.jobs, progress=progress)
    out = Path(a.out)
    write_outputs(out, doc, rows)
    tr = doc["training"]
    print(f"{len(rows)} episodes in {tr['wall_s']} s; mean ticks to 99%: first {SMOOTH} "
          f"{tr['first_mean_ticks_to_99']:.1f}, last {SMOOTH} {tr['last_mean_ticks_to_99']:.1f}")
    print(f"policy {out / 'policy.json'} sha256 {doc['sha256'][:12]}: "
          + ", ".join(f"{k}={v:.3f}" for k, v in doc["weights"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
