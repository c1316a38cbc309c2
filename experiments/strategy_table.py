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

Usage::

    python -m experiments.strategy_table --seeds 1-10     # the 17 paper mazes, loss 0 and 0.1
    python -m experiments.strategy_table --losses 0,0.05 --strategies dfs,frontier --jobs 2
"""

from __future__ import annotations

import contextlib
import csv
import sys
from pathlib import Path
from statistics import mean

from experiments.episodes import Episode, episode_dir, is_finished
from experiments.optimum.gap import GAP_NOTE, gap_table, per_maze_gaps, restricted_gap
from experiments.stats import censored_times
from experiments.sweep import make_parser, plan_from_args, run_sweep
from experiments.tables import write_csv, write_parquet
from swarm.flag_types import add_list, non_negative, probability

PROG = "python -m experiments.strategy_table"
DEFAULT_LOSSES = (0.0, 0.1)
LEVELS = ("ticks_to_33", "ticks_to_66", "ticks_to_99")
CHECKPOINTS = ("coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400")


def grid(p):
    add_list(p, "--losses", probability, default=list(DEFAULT_LOSSES), metavar="LOSS",
             help="per-receiver loss probabilities in [0, 1], comma- or space-separated (default 0,0.1)")
    p.add_argument("--range", type=non_negative, default=1500.0,
                   help="radio range in CORE canvas pixels (default 1500)")
    return lambda a: (a.losses, [a.range])


def robot_ticks(out: Path, ep: Episode, ticks: int) -> int:
    """Robot-ticks that could send: live robots summed over ticks 0..ticks-1 (metrics.csv ``alive``)."""
    with open(episode_dir(out, ep) / "metrics.csv", newline="") as f:
        return sum(int(r["alive"]) for r in csv.DictReader(f) if int(r["tick"]) < ticks)


def markdown(rows: list[dict], sent_by: dict[str, int], max_ticks: int) -> str:
    """One Markdown row per strategy label and loss, in the order of ``rows``."""
    head = ("| strategy | loss | t33 RMST [95% CI] | t66 RMST [95% CI] | t99 RMST [95% CI] | t99 KM median "
            "| not 99% | cov@100 | cov@400 | ovl@100 | ovl@400 | bytes/robot/tick |")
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
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = make_parser(PROG, __doc__.splitlines()[0], "runs/strategy_table", default_engine="sim")
    args, plan, mine = plan_from_args(p, "loss", argv, grid)
    out = Path(args.out)
    if args.list:  # list the episodes (done/todo), as every sweep does; run nothing
        for ep in mine:
            print(f"{'done' if is_finished(out, ep, args.engine) else 'todo'} {ep.key}")
        return 0
    command = f"{PROG} " + " ".join(sys.argv[1:] if argv is None else argv)
    with contextlib.redirect_stdout(sys.stderr):
        status, rows, _, meta = run_sweep(PROG, args, plan, mine, out, command)
    if meta is None:
        return status
    write_parquet(out / "table.parquet", rows)
    write_csv(out / "table.csv", rows)
    order = {label: i for i, label in enumerate(plan.labels)}
    rows.sort(key=lambda r: (order.get(r["strategy"], len(order)), r["loss"], r["episode"]))
    by_key = {ep.key: ep for ep in mine}
    sent_by = {r["episode"]: robot_ticks(out, by_key[r["episode"]], r["ticks"]) for r in rows}
    losses = ",".join(f"{v:g}" for v in plan.losses)
    seeds = ",".join(map(str, plan.seeds))
    robots = ",".join(map(str, plan.robots))
    maze_flag = f"--mazes {','.join(args.mazes)} " if args.mazes else ""
    print(f"<!-- {PROG} {maze_flag}--seeds {seeds} --robots {robots} --range {plan.ranges[0]:g} --max-ticks "
          f"{plan.max_ticks} --losses {losses} --engine {args.engine}; {len(plan.mazes)} mazes -->")
    print(markdown(rows, sent_by, plan.max_ticks))
    if args.plans is not None:
        print()
        print("\n".join(gap_lines(rows, args.plans, out)))
    return status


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
