"""Train a policy with the PettingZoo environment (swarm.env), then run it on the real runtime.

The policy is linear in the features of :class:`swarm.robot.policy.PolicyStrategy` (each robot scores its
five moves by ``features @ w`` and takes the best allowed one), trained by the cross-entropy method: sample
weight vectors from a Gaussian, run each as the whole team's policy for a few episodes of the env, refit the
Gaussian to the best ones. numpy only; the defaults run in about a minute on one core.

    pip install -e '.[rl]'
    python examples/train_with_pettingzoo.py --out policy.json          # train, save, evaluate
    python -m swarm.run --strategy examples/train_with_pettingzoo.py:LinearPolicy \\
        --param policy=policy.json --maze 2013japan --loss 0.05 --out runs/trained

The second command runs the trained policy as a strategy (:class:`LinearPolicy`, which loads the file given
with ``--param policy=FILE``) in one process per robot; each computes the same features from the same bytes as
the env did, so with the same seed the run is the env's episode (tests/test_env.py checks this end to end).

**Mazes and seeds** (tune on one set, report on another): training uses :data:`TRAIN_MAZES` with seeds
from 1000 on; the evaluation printed at the end uses the other paper mazes (:data:`EVAL_MAZES`) with seeds
1, 2, ..., and compares with the hand-set weights of PolicyStrategy and with dfs on the same mazes and seeds.

**What it gives** (the defaults; training and evaluation are deterministic given ``--seed``, only the time
varies): from zero weights, the trained team reached 99% coverage in 24 of the 28 held-out episodes (mean
ticks to 99% 326, charging the 1000-tick horizon to the 4 that never got there), against 28/28 and 231 for the
hand-set weights and 28/28 and 239 for dfs. Started from the hand-set weights (``--init hand-set``) it
reached 28/28 with a mean of 238: within these 28 episodes, no gain over the hand-set weights. The features
are the limit: nothing in them points at an unexplored cell beyond the neighbours but the robot's own trail
(a path-to-the-nearest-frontier feature would need a search per robot per tick, which the env's speed target
does not leave room for). The example shows the loop, train in the env, deploy on the runtime; it is not a
better strategy.

This module is also the strategy's file: robot processes load it, so it imports neither PettingZoo nor the
env at module level (only :func:`train` and :func:`main` do).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from swarm.robot.policy import FEATURES, PolicyStrategy, linear_choice
from swarm.robot.strategy import Param, StrategyError

POLICY_FORMAT = "mazeswarm-linear-policy/1"
#: Training mazes (disjoint from the evaluation's): the reference code's test maze and three paper mazes.
TRAIN_MAZES = ("maze2", "2009japanb", "2010japan", "2011robotic")
#: The other 14 paper mazes.
EVAL_MAZES = ("2011minos", "2011uk-techfest", "2012japan-ef", "2012japan-eq", "2012minos", "2012uk-techfest",
              "2013apec", "2013japan", "2014apec", "2014japan", "2015apec", "2015japan", "2016apec", "95japx")
TRAIN_SEED0 = 1000
EVAL_TICKS = 1000


class LinearPolicy(PolicyStrategy):
    """A trained linear policy over PolicyStrategy's features, read from ``--param policy=FILE``."""

    id = "trained-linear-v1"
    PARAMS = {**PolicyStrategy.PARAMS,
              "policy": Param(str, "", "the policy file train_with_pettingzoo.py wrote (JSON weights)")}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.weights = read_policy(self.params["policy"])


def read_policy(path: str) -> np.ndarray:
    """The weights of a policy file.

    Raises:
        StrategyError: No file given, unreadable, or not a policy over PolicyStrategy's features.
    """
    if not path:
        raise StrategyError("trained-linear-v1 needs --param policy=FILE "
                            "(written by train_with_pettingzoo.py)")
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise StrategyError(f"policy {path}: cannot read: {e}") from None
    if not isinstance(data, dict) or data.get("format") != POLICY_FORMAT:
        raise StrategyError(f"policy {path}: not a {POLICY_FORMAT} file")
    if data.get("features") != list(FEATURES):
        raise StrategyError(f"policy {path}: trained on features {data.get('features')}, "
                            f"these are {FEATURES}")
    w = data.get("weights")
    if not (isinstance(w, list) and len(w) == len(FEATURES)
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in w)):
        raise StrategyError(f"policy {path}: weights must be {len(FEATURES)} finite numbers")
    return np.asarray(w, dtype=np.float64)


def write_policy(path: str | Path, weights: np.ndarray, meta: dict) -> None:
    # Floats as JSON keep every bit (repr round-trips), so every process reads the same weights.
    Path(path).write_text(json.dumps({"format": POLICY_FORMAT, "features": list(FEATURES),
                                      "weights": [float(v) for v in weights], **meta}, indent=2) + "\n")


# ------------------------------------------------------------------------------------------------- training

def episode_return(env, weights: np.ndarray, seed: int) -> float:
    """The team's summed reward of one episode of ``env`` with every robot on the linear policy."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while env.agents:
        obs, rewards, _, _, _ = env.step({a: linear_choice(o, weights) for a, o in obs.items()})
        total += sum(rewards.values())
    return total


def train(mazes=TRAIN_MAZES, *, generations: int = 10, population: int = 12, elite: int = 3,
          episodes: int = 4, max_ticks: int = 500, loss: float = 0.05, robots: int = 4,
          step_cost: float = 0.1, seed: int = 0, init: str = "zeros", log=print
          ) -> tuple[np.ndarray, list[float]]:
    """The cross-entropy method over linear weights, on the env.

    Every candidate of a generation runs the same ``episodes`` (maze, seed) pairs, cycling through ``mazes``
    with seeds from TRAIN_SEED0 on (common random numbers: candidates differ by their weights only; the next
    generation gets new seeds). The search starts from zero weights (``init="zeros"``, std 2) or from
    PolicyStrategy's hand-set ones (``init="hand-set"``, std 1). The result is the better, on the last
    generation's episodes, of the final mean and the best candidate seen in it.

    Returns:
        The weights and the best mean return of each generation.
    """
    from swarm.env import parallel_env

    envs = {m: parallel_env(m, robots=robots, loss=loss, max_ticks=max_ticks, step_cost=step_cost)
            for m in mazes}
    rng = np.random.default_rng(seed)
    if init == "hand-set":
        mean, std = np.asarray(PolicyStrategy.WEIGHTS, dtype=np.float64), np.full(len(FEATURES), 1.0)
    else:
        mean, std = np.zeros(len(FEATURES)), np.full(len(FEATURES), 2.0)
    history = []
    n_ep = 0

    def score(w: np.ndarray, trials) -> float:
        return float(np.mean([episode_return(envs[m], w, s) for m, s in trials]))

    for g in range(generations):
        trials = [(mazes[(n_ep + i) % len(mazes)], TRAIN_SEED0 + n_ep + i) for i in range(episodes)]
        n_ep += episodes
        cands = mean + std * rng.standard_normal((population, len(FEATURES)))
        scores = np.array([score(w, trials) for w in cands])
        order = np.argsort(scores)[::-1]
        best, best_score = cands[order[0]], float(scores[order[0]])
        top = cands[order[:elite]]
        mean, std = top.mean(axis=0), top.std(axis=0) + 0.1  # the floor keeps exploring
        history.append(best_score)
        log(f"generation {g + 1}/{generations}: best return {best_score:.1f}, mean {scores.mean():.1f}")
    return (mean if score(mean, trials) >= best_score else best), history


def evaluate(weights: np.ndarray, mazes, seeds, loss: float, robots: int, max_ticks: int) -> dict[str, list]:
    """ticks_to_99 (None: not reached) of the trained policy, PolicyStrategy's hand-set weights and dfs, on
    the same mazes and seeds, with the in-process simulator."""
    from swarm.config import resolve_run
    from swarm.sim import run_config

    out: dict[str, list] = {"trained": [], "hand-set": [], "dfs": []}
    for m in mazes:
        for s in seeds:
            for name, spec in (("hand-set", "swarm.robot.policy:PolicyStrategy"), ("dfs", "dfs")):
                cfg = resolve_run(m, spec, robots=robots, loss=loss, seed=s, max_ticks=max_ticks)
                out[name].append(run_config(cfg).summary["ticks_to_99"])
            cfg = resolve_run(m, "swarm.robot.policy:PolicyStrategy", robots=robots, loss=loss, seed=s,
                              max_ticks=max_ticks)
            out["trained"].append(_run_weights(cfg, weights))
    return out


def _run_weights(cfg, weights: np.ndarray):
    """ticks_to_99 of one episode with the linear policy ``weights`` (the env, every robot greedy)."""
    from swarm.env import parallel_env

    env = parallel_env(config=cfg)
    obs, _ = env.reset(seed=cfg.seed)
    while env.agents:
        obs, *_ = env.step({a: linear_choice(o, weights) for a, o in obs.items()})
    return env.world.summary()["ticks_to_99"]


def _describe(ticks: list, horizon: int) -> str:
    done = [t for t in ticks if t is not None]
    charged = [horizon if t is None else t for t in ticks]  # one that never got there costs the horizon
    return (f"reached 99% in {len(done)}/{len(ticks)} episodes; ticks to 99% mean {np.mean(charged):.0f} "
            f"(the horizon, {horizon}, where not reached)")


def main(argv: list[str] | None = None) -> int:
    from swarm.flag_types import Parser, int_range, non_negative, probability

    p = Parser(prog="python examples/train_with_pettingzoo.py", description=__doc__.splitlines()[0])
    p.add_argument("--out", default="policy.json",
                   help="where to write the trained policy (default policy.json)")
    p.add_argument("--generations", type=int_range(1, 1000), default=10, help="CEM generations (default 10)")
    p.add_argument("--population", type=int_range(2, 1000), default=12, help="candidates per generation (12)")
    p.add_argument("--elite", type=int_range(1, 1000), default=3, help="candidates kept per generation (3)")
    p.add_argument("--episodes", type=int_range(1, 1000), default=4,
                   help="training episodes per candidate and generation (default 4, one per training maze)")
    p.add_argument("--max-ticks", type=int_range(1, 10**6), default=500, help="episode horizon (default 500)")
    p.add_argument("--loss", type=probability, default=0.05, help="radio loss probability (default 0.05)")
    p.add_argument("--robots", type=int_range(1, 64), default=4, help="team size (default 4)")
    p.add_argument("--step-cost", type=non_negative, default=0.1,
                   help="the env's cost per robot and step (default 0.1: finishing sooner pays)")
    p.add_argument("--init", choices=("zeros", "hand-set"), default="zeros",
                   help="start the search from zero weights or from PolicyStrategy's hand-set ones "
                        "(default zeros)")
    p.add_argument("--seed", type=int_range(0, 2**32 - 1), default=0, help="seed of the CEM's own sampling")
    p.add_argument("--eval-seeds", type=int_range(0, 100), default=2,
                   help="evaluation seeds 1..N on each evaluation maze (default 2; 0 skips the evaluation)")
    a = p.parse_args(argv)
    if a.elite > a.population:
        p.error("--elite must not exceed --population")
    t0 = time.perf_counter()
    weights, history = train(generations=a.generations, population=a.population, elite=a.elite,
                             episodes=a.episodes, max_ticks=a.max_ticks, loss=a.loss, robots=a.robots,
                             step_cost=a.step_cost, seed=a.seed, init=a.init)
    write_policy(a.out, weights, {"trained_on": list(TRAIN_MAZES), "train_seed0": TRAIN_SEED0,
                                  "generations": a.generations, "population": a.population,
                                  "episodes": a.episodes, "loss": a.loss, "robots": a.robots,
                                  "step_cost": a.step_cost, "max_ticks": a.max_ticks, "init": a.init,
                                  "best_returns": history})
    print(f"trained in {time.perf_counter() - t0:.1f} s; weights "
          + ", ".join(f"{n} {w:+.2f}" for n, w in zip(FEATURES, weights)) + f"; wrote {a.out}")
    if a.eval_seeds:
        seeds = list(range(1, a.eval_seeds + 1))
        res = evaluate(weights, EVAL_MAZES, seeds, a.loss, a.robots, EVAL_TICKS)
        print(f"evaluation on {len(EVAL_MAZES)} held-out mazes x seeds {seeds}, loss {a.loss}:")
        for name, ticks in res.items():
            print(f"  {name:9s} {_describe(ticks, EVAL_TICKS)}")
    print(f"run it: python -m swarm.run --strategy {Path(__file__).resolve()}:LinearPolicy "
          f"--param policy={Path(a.out).resolve()} --maze 2013japan --loss {a.loss}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
