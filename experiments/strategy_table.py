"""The strategy comparison table of ``docs/strategies.md``, measured with the in-process simulator.

``swarm.sim`` runs the same cores and feeds the agents the same bytes as the multi-process Zenoh runtime, so
its numbers are those of a real run. For each strategy and loss rate it runs every maze once (one seed) and
prints a Markdown table of the section-6 metrics: mean and max ticks to 33/66/99% coverage, mean coverage and
overlap at 100 and 400 ticks, and bytes sent per robot per tick (all transmissions / robot-ticks, pooled over
the mazes).

An episode that never reaches a level within ``--max-ticks`` counts as ``--max-ticks`` for that level, and the
table says how many did (column "not 99%").

Usage::

    python -m experiments.strategy_table                  # the 17 paper mazes, loss 0.0 and 0.1, seed 1
    python -m experiments.strategy_table --losses 0 0.05 --strategies dfs frontier --jobs 2
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from statistics import mean

from swarm.robot.strategies import resolve
from swarm.sim import simulate
from world.maze import PAPER_MAZES, MazeError, load_maze

DEFAULT_STRATEGIES = ("dfs", "memory-greedy", "commrl", "frontier")
LEVELS = ("ticks_to_33", "ticks_to_66", "ticks_to_99")


def run_one(args: tuple[str, str, float, int, int, float, int]) -> dict:
    """One episode's summary, reduced to what the table needs."""
    maze, strategy, loss, seed, robots, range_px, max_ticks = args
    res = simulate(load_maze(maze), strategy, robots=robots, loss=loss, range_px=range_px, seed=seed,
                   max_ticks=max_ticks)
    s = res.summary
    robot_ticks = sum(r["alive"] for r in res.rows[:-1])  # robots that sent at ticks 0..T-1
    out = {k: s[k] for k in LEVELS}
    out.update({k: s[k] for k in ("coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400")})
    out["bytes_tx"], out["robot_ticks"] = s["comm"]["bytes_tx"], robot_ticks
    return out


def table(strategies: list[str], losses: list[float], mazes: list[str], seed: int, robots: int,
          range_px: float, max_ticks: int, jobs: int = 1) -> str:
    """The Markdown table (one row per strategy and loss)."""
    ids = [resolve(s) for s in strategies]
    tasks = [(m, sid, loss, seed, robots, range_px, max_ticks)
             for sid in ids for loss in losses for m in mazes]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            results = list(pool.map(run_one, tasks, chunksize=4))
    else:
        results = [run_one(t) for t in tasks]
    head = ("| strategy | loss | t33 mean | t33 max | t66 mean | t66 max | t99 mean | t99 max | not 99% "
            "| cov@100 | cov@400 | ovl@100 | ovl@400 | bytes/robot/tick |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    i = 0
    for sid in ids:
        for loss in losses:
            rs = results[i:i + len(mazes)]
            i += len(mazes)
            cells = [sid, f"{loss:g}"]
            for k in LEVELS:
                vals = [r[k] if r[k] is not None else max_ticks for r in rs]
                cells += [f"{mean(vals):.1f}", f"{max(vals)}"]
            cells.append(str(sum(r["ticks_to_99"] is None for r in rs)))
            for k in ("coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400"):
                cells.append(f"{mean(r[k] for r in rs):.3f}")
            bpt = sum(r["bytes_tx"] for r in rs) / max(1, sum(r["robot_ticks"] for r in rs))
            cells.append(f"{bpt:.2f}")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.strategy_table",
                                description=__doc__.splitlines()[0])
    p.add_argument("--strategies", nargs="+", default=list(DEFAULT_STRATEGIES))
    p.add_argument("--losses", nargs="+", type=float, default=[0.0, 0.1])
    p.add_argument("--mazes", nargs="+", default=list(PAPER_MAZES))
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--robots", type=int, default=4)
    p.add_argument("--range", dest="range_px", type=float, default=1500.0)
    p.add_argument("--max-ticks", type=int, default=1000)
    p.add_argument("--jobs", type=int, default=1, help="worker processes (results do not depend on it)")
    a = p.parse_args(argv)
    try:
        for s in a.strategies:
            resolve(s)
        for m in a.mazes:
            load_maze(m)
        for loss in a.losses:
            if not 0.0 <= loss <= 1.0:
                raise ValueError(f"loss must be in [0, 1], got {loss}")
    except (KeyError, MazeError, ValueError) as e:
        print(f"error: {e.args[0] if isinstance(e, KeyError) else e}", file=sys.stderr)
        return 2
    losses = " ".join(f"{v:g}" for v in a.losses)
    print(f"<!-- python -m experiments.strategy_table --seed {a.seed} --robots {a.robots}"
          f" --range {a.range_px:g} --max-ticks {a.max_ticks} --losses {losses}; {len(a.mazes)} mazes -->")
    print(table(a.strategies, a.losses, a.mazes, a.seed, a.robots, a.range_px, a.max_ticks, a.jobs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
