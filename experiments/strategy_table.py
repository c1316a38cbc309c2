"""The strategy comparison table of ``docs/strategies.md``: a loss sweep on the simulator, as Markdown.

It is a front end of the sweep machinery (``experiments.sweep``: the same flags, plan, resume and engines),
with the in-process simulator as its default engine (``--engine sim``: the same numbers as real runs in
every deterministic column) and loss 0 and 0.1 as its default grid. Episodes go to ``--out`` (default
``runs/strategy_table``; rerunning skips finished ones) with ``table.parquet`` and ``table.csv``; stdout gets
one Markdown row per strategy and loss: ticks to 33/66/99% coverage, mean coverage and overlap at 100 and 400
ticks, and bytes sent per robot per tick (all transmissions / robot-ticks, pooled over mazes and seeds). The
sweep's own lines go to stderr.

Ticks to a level are censored at ``--max-ticks``: an episode that never reaches it is counted (column "not
99%") and never averaged as a time; each level gets the restricted mean time to the horizon (RMST, the mean of
min(T, max_ticks)) with its 95% cluster-bootstrap interval over mazes, and ticks to 99% also the Kaplan-Meier
median (experiments/stats.py).

**Compute per tick** (column ``step us``): the median thread CPU time of one robot's ``Agent.step`` (sense,
merge the tick's messages, decide, encode) per robot-tick, in microseconds, measured by a short replay of each
strategy in this process after the sweep (the plan's first maze, seed, loss and team size, up to
``--compute-ticks`` ticks; 0: no column). Thread CPU time leaves out other processes, but not the caches and
cores they share: the figure is load-dependent, compare it only within one table.

**Equal information** (``--information equal``): every strategy with ``share_walls=true`` and
``share_intent=true`` where it declares them (the walls of its cell and the target it heads for in every
broadcast; docs/strategies.md, "Equal information"), so no strategy is denied a channel another one has.
``--information both`` runs the defaults and the equal-information tables on the same mazes and seeds into
one ``--out`` (episodes of a strategy whose defaults already share both are run once), writes the second as
``table_equal.parquet`` / ``.csv``, and prints both tables and, per strategy, the paired difference of ticks
to 99% (equal - defaults, capped at the horizon; cluster bootstrap over mazes, Wilcoxon on the per-maze
means, Holm across the rows).

Usage::

    python -m experiments.strategy_table --seeds 1-10     # the 17 paper mazes, loss 0 and 0.1
    python -m experiments.strategy_table --losses 0,0.05 --strategies dfs,frontier --jobs 2
    python -m experiments.strategy_table --information both --seeds 1-3 --losses 0
"""

from __future__ import annotations

import contextlib
import csv
import math
import sys
import time
from pathlib import Path
from statistics import mean, median

from experiments.episodes import Episode, episode_dir, is_finished
from experiments.optimum.gap import GAP_NOTE, gap_table, per_maze_gaps, restricted_gap
from experiments.stats import censored_times
from experiments.sweep import make_parser, plan_from_args, run_sweep
from experiments.tables import write_csv, write_parquet
from swarm.flag_types import add_list, int_range, non_negative, probability

PROG = "python -m experiments.strategy_table"
DEFAULT_LOSSES = (0.0, 0.1)
LEVELS = ("ticks_to_33", "ticks_to_66", "ticks_to_99")
CHECKPOINTS = ("coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400")
INFORMATION = ("default", "equal", "both")
#: The parameters ``--information equal`` sets on every strategy that declares them.
EQUAL_INFORMATION = (("share_walls", "true"), ("share_intent", "true"))
DEFAULT_COMPUTE_TICKS = 200


def grid(p, equal: bool = False):
    """The table's grid flags; with ``equal`` the plan gets the equal-information parameters."""
    add_list(p, "--losses", probability, default=list(DEFAULT_LOSSES), metavar="LOSS",
             help="per-receiver loss probabilities in [0, 1], comma- or space-separated (default 0,0.1)")
    p.add_argument("--range", type=non_negative, default=1500.0,
                   help="radio range in CORE canvas pixels (default 1500)")
    p.add_argument("--information", choices=INFORMATION, default="default",
                   help="default: each strategy's own messages; equal: every strategy with share_walls and "
                        "share_intent on where it declares them; both: the two tables and their paired "
                        "differences (module docstring)")
    p.add_argument("--compute-ticks", type=int_range(0, 100000), default=DEFAULT_COMPUTE_TICKS, metavar="N",
                   help=f"ticks of the replay that measures Agent.step per robot-tick (default "
                        f"{DEFAULT_COMPUTE_TICKS}; 0: no compute column)")

    def resolve(a):
        if equal:
            given = {item.partition("=")[0].strip() for item in a.param}
            for key, value in EQUAL_INFORMATION:
                if key in given:
                    p.error(f"--information {a.information} sets {key}; do not give it with --param")
                a.param = [*a.param, f"{key}={value}"]
        return a.losses, [a.range]

    return resolve


class TimedRobots:
    """The in-process robots of swarm.sim, each robot's sense + act (its ``Agent.step``) timed in thread CPU
    nanoseconds per robot-tick."""

    def __init__(self, robots) -> None:
        self.robots, self.agents = robots, robots.agents
        self.samples: list[int] = []
        self._sensed: dict[int, int] = {}

    def sense(self, observations, inbox, final: bool) -> None:
        self.robots.obs = observations
        if final:
            return
        clock, agents, sensed = time.thread_time_ns, self.agents, {}
        for k, obs in observations.items():
            c0 = clock()
            agents[k].sense(obs, inbox.get(k, []))
            sensed[k] = clock() - c0
        self._sensed = sensed

    def decide(self, t, cells):
        intents, batches = {}, {}
        clock, agents, obs = time.thread_time_ns, self.agents, self.robots.obs
        for k in cells:
            c0 = clock()
            intents[k], batches[k] = agents[k].act(obs[k])
            self.samples.append(self._sensed.get(k, 0) + clock() - c0)
        return intents, batches


def step_cost(spec: str, params: dict, maze: str, robots: int, seed: int, loss: float, range_px: float,
              ticks: int) -> float:
    """Median thread CPU microseconds of ``Agent.step`` per robot-tick over one replayed episode of up to
    ``ticks`` ticks (swarm.sim's tick, swarm.lockstep.play)."""
    from netem.core import Radio
    from swarm import seeding
    from swarm.config import load_config_maze, resolve_run
    from swarm.lockstep import Lockstep, play
    from swarm.sim import Robots

    cfg = resolve_run(maze, spec, params=params, robots=robots, seed=seed, max_ticks=ticks, loss=loss,
                      range_px=range_px)
    mz = load_config_maze(cfg)
    lock = Lockstep(cfg, mz)
    prof = cfg.radio
    net = Radio(cfg.robots, prof, seeding.stream(cfg.seed, seeding.NETEM),
                mz.walls if prof.loss_model == "walls" else None, cfg.ranges)
    minds = TimedRobots(Robots.of(cfg, mz))
    play(lock, minds, net)
    return median(minds.samples) / 1000.0 if minds.samples else math.nan


def compute_column(plan, ticks: int) -> dict[str, float]:
    """Label -> median Agent.step per robot-tick (:func:`step_cost`) of every strategy of ``plan``."""
    from swarm.robot.strategies import load

    out: dict[str, float] = {}
    if ticks <= 0:
        return out
    for spec, label in zip(plan.strategies, plan.labels):
        declared = load(spec).PARAMS
        own = {k: v for k, v in plan.params if k in declared}
        out[label] = step_cost(spec, own, plan.mazes[0], plan.robots[0], plan.seeds[0], plan.losses[0],
                               plan.ranges[0], ticks)
    return out


def robot_ticks(out: Path, ep: Episode, ticks: int) -> int:
    """Robot-ticks that could send: live robots summed over ticks 0..ticks-1 (metrics.csv ``alive``)."""
    with open(episode_dir(out, ep) / "metrics.csv", newline="") as f:
        return sum(int(r["alive"]) for r in csv.DictReader(f) if int(r["tick"]) < ticks)


def markdown(rows: list[dict], sent_by: dict[str, int], max_ticks: int,
             compute: dict[str, float] | None = None) -> str:
    """One Markdown row per strategy label and loss, in the order of ``rows``; with ``compute`` (label ->
    median Agent.step microseconds per robot-tick) a last column ``step us``."""
    head = ("| strategy | loss | t33 RMST [95% CI] | t66 RMST [95% CI] | t99 RMST [95% CI] | t99 KM median "
            "| not 99% | cov@100 | cov@400 | ovl@100 | ovl@400 | bytes/robot/tick |")
    if compute is not None:
        head += " step us (CPU) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    groups: dict[tuple[str, float], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["strategy"], r["loss"]), []).append(r)
    for (label, loss), rs in groups.items():
        cells = [label, f"{loss:g}"]
        mazes = [r["maze_id"] for r in rs]
        cens = [censored_times([r[k] for r in rs], max_ticks, mazes) for k in LEVELS]
        cells += [c.rmst.fmt(1) for c in cens] + [cens[-1].fmt_median(), str(cens[-1].never)]
        cells += [f"{mean(r[k] for r in rs):.3f}" for k in CHECKPOINTS]
        bpt = sum(r["bytes_tx"] for r in rs) / max(1, sum(sent_by[r["episode"]] for r in rs))
        cells.append(f"{bpt:.2f}")
        if compute is not None:
            us = compute.get(label, math.nan)
            cells.append("-" if math.isnan(us) else f"{us:.0f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def information_compare(equal: list[dict], default: list[dict], max_ticks: int) -> str:
    """Per strategy id: ticks to 99% with equal information minus with its defaults, paired by maze, seed,
    loss and team size (capped at the horizon; censored counted), cluster bootstrap over mazes, Wilcoxon on
    per-maze means, Holm across the rows. A strategy whose defaults already are equal information (the same
    label in both tables: the same episodes) gets no test."""
    from experiments.stats import holm, paired

    def by_id(rows: list[dict], bare: bool) -> dict[str, tuple[str, dict]]:
        out: dict[str, tuple[str, dict]] = {}
        for r in rows:
            if bare and r["strategy"] != r["strategy_id"]:
                continue
            out.setdefault(r["strategy_id"], (r["strategy"], {}))[1][
                (r["maze_id"], r["seed"], r["loss"], r["robots"])] = r["ticks_to_99"]
        return out

    eq, de = by_id(equal, False), by_id(default, True)
    cells, ps = [], []
    for sid, (label, a) in eq.items():
        if sid not in de:
            continue
        b = de[sid][1]
        keys = sorted(set(a) & set(b))
        never = f"{sum(a[k] is None for k in keys)} / {sum(b[k] is None for k in keys)}"
        if label == sid:
            cells.append([sid, label, str(len(keys)), str(len({k[0] for k in keys})), never,
                          "same configuration", "-"])
            ps.append(math.nan)
            continue
        cap = [[max_ticks if x[k] is None else min(x[k], max_ticks) for k in keys] for x in (a, b)]
        d = paired(cap[0], cap[1], [k[0] for k in keys])
        cells.append([sid, label, str(len(keys)), str(len({k[0] for k in keys})), never,
                      d.diff.fmt(1, signed=True), d.fmt_p()])
        ps.append(d.p)
    lines = ["| strategy | equal information | episodes | mazes | not 99% (equal / defaults) | RMST t99 diff, "
             "equal - defaults [95% CI over mazes] | Wilcoxon p (maze means) | Holm p |",
             "|---|---|---|---|---|---|---|---|"]
    for c, q in zip(cells, holm(ps)):
        lines.append("| " + " | ".join(c + ["-" if math.isnan(q) else f"{q:.2g}"]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = make_parser(PROG, __doc__.splitlines()[0], "runs/strategy_table", default_engine="sim")
    args, plan, mine = plan_from_args(p, "loss", argv, grid)
    runs = []  # (plan, its episodes, table file stem)
    if args.information != "equal":
        runs.append((args, plan, mine, "table"))
    if args.information != "default":
        q = make_parser(PROG, __doc__.splitlines()[0], "runs/strategy_table", default_engine="sim")
        eargs, eplan, emine = plan_from_args(q, "loss", argv, lambda parser: grid(parser, equal=True))
        runs.append((eargs, eplan, emine, "table_equal" if args.information == "both" else "table"))
    out = Path(args.out)
    if args.list:  # list the episodes (done/todo), as every sweep does; run nothing
        seen = set()
        for _, _, eps, _ in runs:
            for ep in eps:
                if ep.key not in seen:
                    seen.add(ep.key)
                    print(f"{'done' if is_finished(out, ep, args.engine) else 'todo'} {ep.key}")
        return 0
    command = f"{PROG} " + " ".join(argv)
    tables, status = [], 0
    for a, pl, eps, stem in runs:
        with contextlib.redirect_stdout(sys.stderr):
            st, rows, _, meta = run_sweep(PROG, a, pl, eps, out, command)
        status = status or st
        if meta is None:
            return status
        write_parquet(out / f"{stem}.parquet", rows)
        write_csv(out / f"{stem}.csv", rows)
        order = {label: i for i, label in enumerate(pl.labels)}
        rows.sort(key=lambda r: (order.get(r["strategy"], len(order)), r["loss"], r["episode"]))
        by_key = {ep.key: ep for ep in eps}
        sent_by = {r["episode"]: robot_ticks(out, by_key[r["episode"]], r["ticks"]) for r in rows}
        compute = compute_column(pl, args.compute_ticks) if args.compute_ticks else None
        tables.append((pl, rows, sent_by, compute, stem))
    for pl, rows, sent_by, compute, stem in tables:
        losses = ",".join(f"{v:g}" for v in pl.losses)
        seeds = ",".join(map(str, pl.seeds))
        robots = ",".join(map(str, pl.robots))
        maze_flag = f"--mazes {','.join(args.mazes)} " if args.mazes else ""
        info = "" if args.information == "default" else \
            f" --information {'equal' if stem == 'table_equal' or args.information == 'equal' else 'default'}"
        if len(tables) > 1:
            print(f"{'Equal information' if stem == 'table_equal' else 'Defaults'}:")
            print()
        print(f"<!-- {PROG} {maze_flag}--seeds {seeds} --robots {robots} --range {pl.ranges[0]:g} --max-ticks "
              f"{pl.max_ticks} --losses {losses} --engine {args.engine}{info}; {len(pl.mazes)} mazes -->")
        print(markdown(rows, sent_by, pl.max_ticks, compute))
        if compute is not None:
            print()
            print(f"step us: median thread CPU microseconds of Agent.step per robot-tick, a replay of "
                  f"{args.compute_ticks} ticks on {pl.mazes[0]} (seed {pl.seeds[0]}, loss {pl.losses[0]:g}, "
                  f"{pl.robots[0]} robots) in this process; load average {_load1()}: load-dependent.")
        if args.plans is not None:
            print()
            print("\n".join(gap_lines(rows, args.plans, out)))
        print()
    if len(tables) == 2:
        print(f"<!-- equal information - defaults, ticks to 99%, horizon {plan.max_ticks} -->")
        print(information_compare(tables[1][1], tables[0][1], plan.max_ticks))
    return status


def _load1() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "unknown"


def gap_groups(rows: list[dict]) -> dict[tuple[str, float], list[dict]]:
    groups: dict[tuple[str, float], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["strategy"], r["loss"]), []).append(r)
    return groups


def gap_lines(rows: list[dict], plans: dict, out: Path | None = None) -> list[str]:
    """The optimality-gap table (experiments.optimum.gap: ticks to 99% over the plan's and the bound, per
    strategy and loss, censoring-aware) and its note; with ``out``, ``gap_mazes.csv`` (per maze) and
    ``gap.png`` (the figure, at 4 robots or the smallest team) there."""
    groups = gap_groups([r for r in rows if not r.get("team")])
    robots = sorted({r["robots"] for r in rows})
    lines = []
    for n in robots:
        sel = [(label, loss, [r["ticks_to_99"] for r in rs if r["robots"] == n],
                [r["maze"] for r in rs if r["robots"] == n], [r["max_ticks"] for r in rs if r["robots"] == n])
               for (label, loss), rs in groups.items()]
        sel = [s for s in sel if s[2]]
        lines += ([f"Optimality gap, {n} robots:", ""] if len(robots) > 1 else []) + gap_table(sel, plans, n) + [""]
    lines.append(GAP_NOTE)
    if out is not None:
        from experiments.gap import restricted_figure

        n = 4 if 4 in robots else robots[0]
        restricted_figure([(label, loss, restricted_gap([r["ticks_to_99"] for r in rs if r["robots"] == n],
                                                         [r["maze"] for r in rs if r["robots"] == n],
                                                         [r["max_ticks"] for r in rs if r["robots"] == n], plans,
                                                         [n] * sum(r["robots"] == n for r in rs)))
                           for (label, loss), rs in groups.items()], out / "gap.png")
        with open(out / "gap_mazes.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["strategy", "loss", "robots", "maze", "episodes", "never", "rmst_99", "plan_ticks",
                        "lower_bound", "over_plan", "over_bound"])
            for (label, loss), rs in groups.items():
                for n in robots:
                    mine = [r for r in rs if r["robots"] == n]
                    for m in per_maze_gaps([r["ticks_to_99"] for r in mine], [r["maze"] for r in mine],
                                           [r["max_ticks"] for r in mine], plans, n):
                        w.writerow([label, loss, n, m["maze"], m["episodes"], m["never"], f"{m['rmst_99']:.3f}",
                                    m["plan_ticks"], m["lower_bound"], f"{m['over_plan']:.4f}",
                                    f"{m['over_bound']:.4f}"])
    return lines


if __name__ == "__main__":
    sys.exit(main())
