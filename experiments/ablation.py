"""Ablations: each strategy switch on the 17 paper mazes x seeds, paired against the full strategy.

Every episode runs in-process (``swarm.sim``: the same cores and bytes as the multi-process runtime, so the
numbers are those of a real run) in a process pool. For each variant (a strategy with some parameters changed)
and loss rate the table gives the mean ticks to 99% coverage with a 95% confidence interval, and the paired
comparison with the full strategy (same strategy, default parameters) on the same mazes and seeds: the mean
difference with its 95% confidence interval (Student t on the paired differences) and the two-sided p-value of
the Wilcoxon signed-rank test, plus how many episodes' trajectories differ from the full strategy's.

An episode that does not reach 99% within ``--max-ticks`` counts as ``--max-ticks`` (column "not 99%").

Usage::

    python -m experiments.ablation                 # the default switches, 17 mazes x seeds 1..10, loss 0
    python -m experiments.ablation --losses 0 0.1 --seeds 1-10 --jobs 2
    python -m experiments.ablation --variants commrl commrl:share_q=false commrl:policy=runs/t/policy.json

A variant is ``STRATEGY`` or ``STRATEGY:KEY=VALUE,KEY=VALUE``; the first variant of each strategy with no
parameters is the reference of its rows (added if missing).
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy import stats

from swarm.cli import Parser, add_list, int_range, non_negative, probability, seed_list
from swarm.config import ConfigError, resolve_run
from swarm.robot.strategy import StrategyError, parse_param_args
from swarm.sim import run_config
from world.maze import PAPER_MAZES, MazeError, load_maze

DEFAULT_VARIANTS = (
    "dfs", "dfs:share_walls=false",
    "memory-greedy", "memory-greedy:learn=false", "memory-greedy:share_walls=false",
    "commrl", "commrl:share_q=false", "commrl:share_walls=false", "commrl:share_walls=false,share_q=false",
    "frontier", "frontier:share_walls=false",
    "nearest", "nearest:share_walls=false", "utility", "utility:share_walls=false",
    "minpos", "minpos:share_walls=false", "auction", "auction:share_walls=false",
)


@dataclass(frozen=True)
class Variant:
    """A strategy spec and the parameters it changes (text, as ``--param`` gives them)."""

    strategy: str
    params: tuple[tuple[str, str], ...] = ()

    @classmethod
    def parse(cls, text: str) -> Variant:
        strategy, _, rest = text.partition(":")
        items = [p for p in rest.split(",") if p.strip()] if rest else []
        return cls(strategy.strip(), tuple(sorted(parse_param_args(items).items())))

    @property
    def reference(self) -> Variant:
        return Variant(self.strategy)


@dataclass(frozen=True)
class Outcome:
    t99: int | None
    ticks: int
    bytes_tx: int
    robot_ticks: int
    trajectory: str  # sha256 of the trajectories: equal iff the runs moved identically


def run_episode(task: tuple[Variant, str, int, float, float, int, int]) -> Outcome:
    """One episode of a variant in this process."""
    variant, maze, seed, loss, range_px, robots, max_ticks = task
    cfg = resolve_run(maze, variant.strategy, params=dict(variant.params), robots=robots, seed=seed,
                      max_ticks=max_ticks, loss=loss, range_px=range_px)
    res = run_config(cfg)
    s = res.summary
    robot_ticks = sum(r["alive"] for r in res.rows[:-1])  # robots that sent at ticks 0..T-1
    digest = hashlib.sha256(repr(res.trajectories).encode()).hexdigest()
    return Outcome(s["ticks_to_99"], s["ticks"], s["comm"]["bytes_tx"], robot_ticks, digest)


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and its Student-t confidence interval."""
    a = np.asarray(values, dtype=float)
    m = float(a.mean())
    if a.size < 2 or float(a.std()) == 0.0:
        return m, m, m
    lo, hi = stats.t.interval(level, a.size - 1, loc=m, scale=stats.sem(a))
    return m, float(lo), float(hi)


def paired(values: Sequence[float], reference: Sequence[float]) -> tuple[float, float, float, float]:
    """Mean difference values - reference with its t confidence interval, and the Wilcoxon signed-rank p."""
    d = np.asarray(values, dtype=float) - np.asarray(reference, dtype=float)
    m, lo, hi = mean_ci(d)
    if not np.any(d):
        return m, lo, hi, 1.0
    return m, lo, hi, float(stats.wilcoxon(d).pvalue)


def run_grid(variants: list[Variant], mazes: list[str], seeds: list[int], losses: list[float], robots: int,
             max_ticks: int, jobs: int, range_px: float = 1500.0
             ) -> dict[tuple[Variant, float], list[Outcome]]:
    """Every (variant, loss) -> outcomes in the order (maze, seed)."""
    keys = [(v, loss) for v in variants for loss in losses]
    tasks = [(v, m, s, loss, range_px, robots, max_ticks) for v, loss in keys for m in mazes for s in seeds]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            results = list(pool.map(run_episode, tasks, chunksize=8))
    else:
        results = [run_episode(t) for t in tasks]
    n = len(mazes) * len(seeds)
    return {k: results[i * n:(i + 1) * n] for i, k in enumerate(keys)}


def label(v: Variant) -> str:
    return v.strategy + (":" + ",".join(f"{k}={val}" for k, val in v.params) if v.params else "")


def table(grid: dict[tuple[Variant, float], list[Outcome]], max_ticks: int) -> str:
    """The Markdown table of a :func:`run_grid` result."""
    head = ("| variant | loss | episodes | t99 mean [95% CI] | not 99% | vs full: diff [95% CI] | Wilcoxon p "
            "| trajectories differ | bytes/robot/tick |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for (v, loss), outs in grid.items():
        t = [o.t99 if o.t99 is not None else max_ticks for o in outs]
        m, lo, hi = mean_ci(t)
        cells = [label(v), f"{loss:g}", str(len(outs)), f"{m:.1f} [{lo:.1f}, {hi:.1f}]",
                 str(sum(o.t99 is None for o in outs))]
        ref = grid.get((v.reference, loss))
        if ref is None or v == v.reference:
            cells += ["-", "-", "-"]
        else:
            rt = [o.t99 if o.t99 is not None else max_ticks for o in ref]
            dm, dlo, dhi, p = paired(t, rt)
            differ = sum(a.trajectory != b.trajectory for a, b in zip(outs, ref))
            cells += [f"{dm:+.1f} [{dlo:+.1f}, {dhi:+.1f}]", f"{p:.2g}", f"{differ}/{len(outs)}"]
        bpt = sum(o.bytes_tx for o in outs) / max(1, sum(o.robot_ticks for o in outs))
        cells.append(f"{bpt:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.ablation", description=__doc__.splitlines()[0])
    p.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS),
                   help="STRATEGY or STRATEGY:KEY=VALUE,... , space-separated (default: every switch of the "
                        "built-ins)")
    add_list(p, "--mazes", default=list(PAPER_MAZES), help="maze names or files (default: the 17 paper mazes)")
    add_list(p, "--seeds", parse=seed_list, default=list(range(1, 11)),
             help="seeds: S, A-B or A,B,C (default 1-10)")
    add_list(p, "--losses", probability, default=[0.0], help="loss probabilities in [0, 1] (default 0)")
    p.add_argument("--robots", type=int_range(1, 4096), default=4, help="team size (default 4)")
    p.add_argument("--range", dest="range_px", type=non_negative, default=1500.0,
                   help="radio range, px (default 1500)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000, help="horizon in ticks (default 1000)")
    p.add_argument("--jobs", type=int_range(1, 256), default=2,
                   help="worker processes (results do not depend on it; default 2)")
    a = p.parse_args(argv)
    try:
        seeds = a.seeds
        variants: list[Variant] = []
        for text in a.variants:
            v = Variant.parse(text)
            for w in (v.reference, v):
                if w not in variants:
                    variants.append(w)
        for m in a.mazes:
            load_maze(m)
        for v in variants:  # every parameter checked (and a policy file read) before anything runs
            resolve_run(a.mazes[0], v.strategy, params=dict(v.params), robots=a.robots, max_ticks=a.max_ticks)
    except (ConfigError, MazeError, StrategyError, ValueError) as e:
        p.error(str(e))
    # Each strategy's reference first, then its variants, in the order given.
    first = {v.strategy: i for i, v in reversed(list(enumerate(variants)))}
    variants.sort(key=lambda v: first[v.strategy])
    grid = run_grid(variants, list(a.mazes), seeds, list(a.losses), a.robots, a.max_ticks, a.jobs, a.range_px)
    losses = " ".join(f"{v:g}" for v in a.losses)
    seed_text = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else \
        ",".join(map(str, seeds))
    print(f"<!-- python -m experiments.ablation --seeds {seed_text} --losses {losses} --robots {a.robots} "
          f"--range {a.range_px:g} --max-ticks {a.max_ticks}; {len(a.mazes)} mazes x {len(seeds)} seeds -->")
    print(table(grid, a.max_ticks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
