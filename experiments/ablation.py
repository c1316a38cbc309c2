"""Ablations: each strategy switch on a maze set x seeds, paired against the full strategy.

Every episode runs in-process (``swarm.sim``: the same cores and bytes as the multi-process runtime, so the
numbers are those of a real run) in a process pool. For each variant (a strategy with some parameters changed)
and loss rate the table gives, for ticks to 99% coverage (censored at ``--max-ticks``: an episode that never
gets there is counted in "not 99%", never averaged as if it took ``--max-ticks``), the Kaplan-Meier median and
the restricted mean time to the horizon (RMST: mean of min(T, horizon), the area under the survival curve) with
its 95% cluster-bootstrap interval over mazes; and the paired comparison with the full strategy (same strategy,
default parameters) on the same mazes and seeds: the RMST difference with its 95% interval over mazes, the
two-sided Wilcoxon signed-rank p (Pratt's treatment of zero differences, as experiments/stats.py) on the
per-maze mean differences, the same p Holm-adjusted across every row of the table, plus how many episodes'
trajectories differ from the full strategy's. experiments/stats.py has the methods.

Usage::

    python -m experiments.ablation                 # the default switches, the 17 paper mazes x seeds 1..10
    python -m experiments.ablation --mazes eval --seeds 1-3 --jobs 2
    python -m experiments.ablation --variants commrl commrl:share_q=false commrl:policy=runs/t/policy.json
    python -m experiments.ablation --variants path/to/mine.py:Mine path/to/mine.py:Mine:k=v

A variant is ``STRATEGY`` or ``STRATEGY:KEY=VALUE,KEY=VALUE``, STRATEGY in any strategy spec form (a built-in
name, ``package.module:Class``, ``path/to/file.py:Class``, an entry point): the parameters are the part after
the last ``:`` when it holds ``=``. The first variant of each strategy with no parameters is the reference of
its rows (added if missing).
"""

from __future__ import annotations

import hashlib
import math
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from experiments.optimum.gap import GAP_NOTE, gap_table
from experiments.optimum.plans import add_plans_flag
from experiments.stats import ALPHA, censored_times, holm, paired
from swarm.config import ConfigError, resolve_run
from swarm.flag_types import Parser, add_list, int_range, non_negative, probability, seed_list, team_size
from swarm.robot.strategy import StrategyError, parse_param_args
from swarm.sim import run_config
from world.maze import MazeError, load_maze
from world.mazesets import expand

DEFAULT_VARIANTS = (
    "dfs", "dfs:share_walls=false",
    "memory-greedy", "memory-greedy:planner=bfs", "memory-greedy:share_walls=false",
    "commrl", "commrl:planner=bfs", "commrl:share_q=false", "commrl:share_walls=false",
    "commrl:share_walls=false,share_q=false", "memory-greedy-v1", "memory-greedy-v1:planner=bfs",
    "commrl-v1", "commrl-v1:planner=bfs",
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
        """``SPEC`` or ``SPEC:KEY=VALUE,...``; a SPEC may hold colons (``module:Class``, ``file.py:Class``), a
        class name never holds ``=``, so the parameters are the last ``:``-part when it has one."""
        spec, colon, rest = text.rpartition(":")
        if not colon or "=" not in rest:
            spec, rest = text, ""
        if not spec.strip():
            raise ValueError(f"variant {text!r}: no strategy before the parameters")
        items = [p for p in rest.split(",") if p.strip()]
        return cls(spec.strip(), tuple(sorted(parse_param_args(items).items())))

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


def t99s(outs: Sequence[Outcome]) -> list[int | None]:
    return [o.t99 for o in outs]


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


def table(grid: dict[tuple[Variant, float], list[Outcome]], max_ticks: int, mazes: Sequence[str]) -> str:
    """The Markdown table of a :func:`run_grid` result (outcomes in the order maze, seed: ``mazes`` names the
    maze of each)."""
    head = ("| variant | loss | episodes | not 99% | t99 KM median | t99 RMST [95% CI over mazes] "
            "| vs full: RMST diff [95% CI over mazes] | Wilcoxon p (maze means) | Holm p | trajectories differ "
            "| bytes/robot/tick |")
    rows, pvals = [], []
    for (v, loss), outs in grid.items():
        strata = list(mazes)
        c = censored_times(t99s(outs), max_ticks, strata)
        cells = [label(v), f"{loss:g}", str(len(outs)), str(c.never), c.fmt_median(), c.rmst.fmt(1)]
        ref = grid.get((v.reference, loss))
        p = float("nan")
        if ref is None or v == v.reference:
            cells += ["-", "-", None, "-"]
        else:
            capped = [min(t, max_ticks) if t is not None else max_ticks for t in t99s(outs)]
            ref_capped = [min(t, max_ticks) if t is not None else max_ticks for t in t99s(ref)]
            d = paired(capped, ref_capped, strata)
            p = d.p
            differ = sum(a.trajectory != b.trajectory for a, b in zip(outs, ref))
            cells += [d.diff.fmt(1, signed=True), d.fmt_p(), None, f"{differ}/{len(outs)}"]
        bpt = sum(o.bytes_tx for o in outs) / max(1, sum(o.robot_ticks for o in outs))
        cells.append(f"{bpt:.2f}")
        rows.append(cells)
        pvals.append(p)
    adjusted = holm(pvals)
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for cells, q in zip(rows, adjusted):
        i = cells.index(None)
        cells[i] = "-" if math.isnan(q) else (f"{q:.2g}" if q >= 0.001 else "< 0.001") + (
            " *" if q < ALPHA else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


NOTE = ("RMST: restricted mean ticks to 99% within the horizon (mean of min(T, horizon)); an episode that never "
        "reaches 99% is censored at the horizon and counted in `not 99%`; KM median `> H`: fewer than half reach "
        "99%. Intervals: cluster bootstrap over mazes (experiments/stats.py). Holm p: the Wilcoxon p adjusted "
        "(Holm) across every row of this table; `*`: below 0.05 after the adjustment.")


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.ablation", description=__doc__.splitlines()[0])
    p.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS),
                   help="STRATEGY or STRATEGY:KEY=VALUE,... , space-separated (default: every switch of the "
                        "built-ins)")
    add_list(p, "--mazes", default=["paper"],
             help="maze names, files or sets (paper, train, eval, 32x32: world.mazesets; default paper)")
    add_list(p, "--seeds", parse=seed_list, default=list(range(1, 11)),
             help="seeds: S, A-B or A,B,C (default 1-10)")
    add_list(p, "--losses", probability, default=[0.0], help="loss probabilities in [0, 1] (default 0)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--range", dest="range_px", type=non_negative, default=1500.0,
                   help="radio range, px (default 1500)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000, help="horizon in ticks (default 1000)")
    p.add_argument("--jobs", type=int_range(1, 256), default=2,
                   help="worker processes (results do not depend on it; default 2)")
    add_plans_flag(p)
    a = p.parse_args(argv)
    try:
        seeds = a.seeds
        mazes = expand(a.mazes)
        variants: list[Variant] = []
        for text in a.variants:
            v = Variant.parse(text)
            for w in (v.reference, v):
                if w not in variants:
                    variants.append(w)
        for m in mazes:
            load_maze(m)
        for v in variants:  # every parameter checked (and a policy file read) before anything runs
            resolve_run(mazes[0], v.strategy, params=dict(v.params), robots=a.robots, max_ticks=a.max_ticks)
    except (ConfigError, MazeError, StrategyError, ValueError) as e:
        p.error(str(e))
    # Each strategy's reference first, then its variants, in the order given.
    first = {v.strategy: i for i, v in reversed(list(enumerate(variants)))}
    variants.sort(key=lambda v: first[v.strategy])
    grid = run_grid(variants, mazes, seeds, list(a.losses), a.robots, a.max_ticks, a.jobs, a.range_px)
    losses = " ".join(f"{v:g}" for v in a.losses)
    seed_text = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else \
        ",".join(map(str, seeds))
    maze_text = " ".join(a.mazes)
    print(f"<!-- python -m experiments.ablation --mazes {maze_text} --seeds {seed_text} --losses {losses} "
          f"--robots {a.robots} --range {a.range_px:g} --max-ticks {a.max_ticks}; {len(mazes)} mazes x "
          f"{len(seeds)} seeds -->")
    print(table(grid, a.max_ticks, [m for m in mazes for _ in seeds]))
    print()
    print(NOTE)
    if a.plans is not None:
        print()
        print("\n".join(gap_lines(grid, a.max_ticks, [m for m in mazes for _ in seeds], a.plans, a.robots)))
    return 0


def gap_lines(grid: dict[tuple[Variant, float], list[Outcome]], max_ticks: int, mazes: Sequence[str],
              plans: dict, robots: int) -> list[str]:
    """Each variant's optimality gap (experiments.optimum.gap: ticks to 99% over the plan's and the bound,
    censoring-aware, cluster bootstrap over mazes), one row per variant and loss, and its note."""
    groups = [(label(v), loss, t99s(outs), list(mazes), [max_ticks] * len(outs)) for (v, loss), outs in grid.items()]
    return gap_table(groups, plans, robots) + ["", GAP_NOTE]


if __name__ == "__main__":
    sys.exit(main())
