"""``python -m experiments.bench_env``: swarm.env's team steps per second beside the raw simulator's ticks/s.

One team step of the env is one tick of the whole team (every robot acts, the radio delivers, the world
arbitrates, every robot senses and computes its observation): the same work as one tick of
``swarm.sim.run_config``, plus the observations. Both are timed on the same configuration, a fixed horizon of
``--ticks`` ticks (no stop at 99% coverage, so every repeat does the same number of ticks):

* **env, random**: uniformly random allowed moves (the policy's time is not counted: only ``env.step``);
* **env, greedy**: PolicyStrategy's hand-set linear policy applied outside the robots (again only
  ``env.step``); its episode is the simulator's ``policy-v1`` episode;
* **sim policy-v1 / sim dfs**: ``swarm.sim.run_config`` with the policy strategy and with dfs.

The target is >= 3,000 team steps/s for 4 robots on a 16x16 maze at loss 0.05, on one core (``--cpu K`` pins
this process to core K), per wall-clock second. It prints the load average before and after: figures taken
while other work runs on the machine are not the machine's; the rate per CPU second of this process, printed
beside, is less (not un-) affected by other work.

    python -m experiments.bench_env --maze 2013japan --robots 4 --loss 0.05 --ticks 1000 --repeats 5 --cpu 0
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from dataclasses import replace

import numpy as np

from swarm.config import ConfigError, RunConfig, resolve_run
from swarm.flag_types import Parser, int_range, probability, team_size
from swarm.robot.policy import PolicyStrategy, linear_choice
from swarm.sim import run_config

POLICY_SPEC = "swarm.robot.policy:PolicyStrategy"
TARGET = 3000.0


def env_rate(cfg: RunConfig, policy: str, seed: int) -> tuple[float, float]:
    """Team steps per second of ``env.step`` over one episode of ``cfg`` (fixed horizon): per wall-clock
    second and per CPU second of this process."""
    from swarm.env import parallel_env

    env = parallel_env(config=cfg)
    rng = np.random.default_rng(seed)
    weights = np.asarray(PolicyStrategy.WEIGHTS)
    obs, _ = env.reset(seed=cfg.seed)
    wall = cpu = 0.0
    steps = 0
    while env.agents:
        if policy == "random":
            actions = {a: int(rng.choice(np.flatnonzero(o["action_mask"]))) for a, o in obs.items()}
        else:
            actions = {a: linear_choice(o, weights) for a, o in obs.items()}
        t0, c0 = time.perf_counter(), time.process_time()
        obs, *_ = env.step(actions)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        steps += 1
    return steps / wall, steps / cpu


def sim_rate(cfg: RunConfig) -> tuple[float, float]:
    """Ticks per wall-clock second and per CPU second of swarm.sim.run_config on ``cfg``."""
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_config(cfg)
    ticks = len(res.rows) - 1
    return ticks / (time.perf_counter() - t0), ticks / (time.process_time() - c0)


def load_average() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.bench_env", description=__doc__.splitlines()[0])
    p.add_argument("--maze", default="2013japan",
                   help="a shipped maze name or a maze file (default 2013japan)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--loss", type=probability, default=0.05, help="radio loss probability (default 0.05)")
    p.add_argument("--ticks", type=int_range(1, 10**6), default=1000, help="ticks per repeat (default 1000)")
    p.add_argument("--repeats", type=int_range(1, 100), default=5,
                   help="repeats of each measurement (default 5)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1, help="run seed (default 1)")
    p.add_argument("--cpu", type=int_range(0, 4095), default=None,
                   help="pin this process to this core (os.sched_setaffinity) (default: not pinned)")
    a = p.parse_args(argv)
    try:
        cfgs = {name: replace(resolve_run(a.maze, spec, robots=a.robots, loss=a.loss, seed=a.seed,
                                          max_ticks=a.ticks), stop_on_coverage=False)
                for name, spec in (("policy", POLICY_SPEC), ("dfs", "dfs"))}
    except ConfigError as e:
        p.error(str(e))
    if a.cpu is not None:
        try:
            os.sched_setaffinity(0, {a.cpu})
        except (OSError, AttributeError) as e:
            p.error(f"--cpu {a.cpu}: {e}")
    cfg = cfgs["policy"]
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    print(f"bench_env: {cfg.maze} {cfg.maze_size[0]}x{cfg.maze_size[1]}, {cfg.robots} robots, "
          f"loss {cfg.loss:g}, {a.ticks} ticks x {a.repeats} repeats; python {platform.python_version()}, "
          f"numpy {np.__version__}, cores allowed {cores}")
    print(f"load average before: {load_average()}")
    runs = {"env, random actions (team steps/s)": lambda: env_rate(cfg, "random", a.seed),
            "env, greedy policy-v1 (team steps/s)": lambda: env_rate(cfg, "greedy", a.seed),
            "sim policy-v1 (ticks/s)": lambda: sim_rate(cfgs["policy"]),
            f"sim {cfgs['dfs'].strategy_id} (ticks/s)": lambda: sim_rate(cfgs["dfs"])}
    rates: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}
    for _ in range(a.repeats):  # interleaved, so a change of load hits every measurement alike
        for name, fn in runs.items():
            rates[name].append(fn())
    for name, rs in rates.items():
        wall, cpu = [r[0] for r in rs], [r[1] for r in rs]
        print(f"  {name:38s} median {statistics.median(wall):8.0f}   best {max(wall):8.0f}   "
              f"(per CPU second: median {statistics.median(cpu):8.0f})")
    best_env = max(r[0] for r in rates["env, random actions (team steps/s)"])
    print(f"load average after: {load_average()}")
    print(f"target >= {TARGET:.0f} team steps/s (env, random actions, best): "
          f"{'met' if best_env >= TARGET else 'NOT met'} ({best_env:.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
