"""``python -m experiments.gap``: each strategy's optimality gap, its ticks to 99% over the reference plan's
and over the lower bound (experiments.optimum.gap), per maze and averaged with maze-bootstrap intervals.

Episodes run on the in-process simulator (``--engine sim``, the runtime's bits) at each strategy, loss and
seed on the plans' mazes (their default starts). The ratios are the reports' (experiments.optimum.gap):
per episode min(ticks to 99%, horizon) over the plan's ticks (and over the bound), pooled, with a cluster
bootstrap over mazes; an episode that does not reach 99% within ``--max-ticks`` is counted and enters at
the horizon (so the ratio is then a lower bound), never averaged as a time. Episodes are kept in ``DIR/episodes.jsonl`` and
reused by a rerun (against new plans, say). Writes ``DIR/gap_mazes.csv`` (per maze), ``DIR/gap.md`` (the
table, printed too) and ``DIR/gap.png`` (the figure). docs/optimum.md.

Usage::

    python -m experiments.gap --plans runs/reference/plans.json --strategies dfs,frontier,commrl,memory-greedy \\
        --losses 0,0.1 --seeds 1-5 --engine sim --out runs/gap
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from experiments.optimum import gap
from swarm.config import ConfigError
from swarm.flag_types import Parser, add_list, int_range, output_dir, probability, seed_list
from swarm.paths import PathError, read_bounded

PROG = "python -m experiments.gap"


def run_episodes(mazes, strategies, losses, seeds, max_ticks: int, cache: Path | None = None) -> list[dict]:
    """Every episode's record, simulated, or taken from ``cache`` (episodes.jsonl of an earlier run with the
    same horizon: a rerun against new plans simulates nothing again); new records are appended there."""
    from swarm.sim import simulate

    done: dict[tuple, dict] = {}
    if cache is not None and cache.is_file():
        for line in cache.read_text().splitlines():
            e = json.loads(line)
            done[(e["strategy"], e["loss"], e["maze"], e["seed"], e["max_ticks"])] = e
    out = []
    with open(cache, "a") if cache is not None else open("/dev/null", "w") as log:
        for s in strategies:
            for loss in losses:
                for maze in mazes:
                    for seed in seeds:
                        e = done.get((s, loss, maze, seed, max_ticks))
                        if e is None:
                            res = simulate(maze, s, loss=loss, seed=seed, max_ticks=max_ticks)
                            e = {"strategy": s, "loss": loss, "maze": maze, "seed": seed,
                                 "max_ticks": max_ticks, "ticks_to_99": res.summary["ticks_to_99"]}
                            log.write(json.dumps(e) + "\n")
                            log.flush()
                        out.append(e)
    return out


def restricted_figure(summary: list[tuple[str, float, gap.RestrictedGap]], path: Path) -> None:
    """The reports' gap as bars (the strategy table's ``gap.png``): per strategy and loss the restricted
    ratio over the plan (left) and over the bound (right) with its 95% interval over mazes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    strategies = list(dict.fromkeys(s for s, _, _ in summary))
    losses = sorted({loss for _, loss, _ in summary})
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    width = 0.8 / max(1, len(losses))
    for ax, key, title in ((axes[0], "over_plan", "t99 / offline plan's ticks"),
                           (axes[1], "over_bound", "t99 / lower bound")):
        for i, loss in enumerate(losses):
            xs, ys, errs = [], [], [[], []]
            for j, s in enumerate(strategies):
                g = next((g for name, lv, g in summary if name == s and lv == loss), None)
                e = None if g is None else getattr(g, key)
                if e is None or e.n == 0:
                    continue
                xs.append(j + (i - (len(losses) - 1) / 2) * width)
                ys.append(e.mean)
                errs[0].append(e.mean - e.lo if e.has_ci else 0)
                errs[1].append(e.hi - e.mean if e.has_ci else 0)
            ax.bar(xs, ys, width, yerr=errs, capsize=3, label=f"loss {loss:g}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(range(len(strategies)), strategies, rotation=30, ha="right")
        ax.set_title(title + " (mean, 95% CI over mazes)", fontsize=10)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="Strategies' ticks to 99% over the reference plan's and the bound.")
    p.add_argument("--plans", required=True, help="plans.json of python -m experiments.reference")
    add_list(p, "--strategies", default=["dfs", "frontier", "commrl", "memory-greedy"], help="strategies")
    add_list(p, "--losses", probability, default=[0.0, 0.1], metavar="LOSS", help="message loss rates")
    p.add_argument("--seeds", type=seed_list, default=[1, 2, 3, 4, 5], help="seeds, e.g. 1-5")
    p.add_argument("--engine", choices=["sim"], default="sim", help="the in-process simulator (runtime's bits)")
    p.add_argument("--max-ticks", type=int_range(1, 1_000_000), default=1000, help="episode horizon")
    p.add_argument("--out", type=output_dir, required=True, help="folder for gap_mazes.csv, gap.md, gap.png")
    args = p.parse_args(argv)
    try:
        plans = json.loads(read_bounded(args.plans, 64 << 20))
        if not isinstance(plans, dict) or not all(
                isinstance(v, dict) and type(v.get("ticks")) is int and type(v.get("lower_bound")) is int
                for v in plans.values()):
            raise ValueError("not a plans.json (maze -> {lower_bound, ticks, paths})")
    except PathError as e:
        p.error(str(e))
    except (ValueError, UnicodeDecodeError) as e:
        p.error(f"{args.plans}: {e}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        episodes = run_episodes(list(plans), args.strategies, args.losses, args.seeds, args.max_ticks,
                                out / "episodes.jsonl")
    except ConfigError as e:
        p.error(str(e))
    groups: dict[tuple[str, float], list[dict]] = {}
    for e in episodes:
        groups.setdefault((e["strategy"], float(e["loss"])), []).append(e)
    with open(out / "gap_mazes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["strategy", "loss", "maze", "episodes", "never", "rmst_99", "plan_ticks", "lower_bound",
                    "over_plan", "over_bound"])
        for (s, loss), es in groups.items():
            for m in gap.per_maze_gaps([e["ticks_to_99"] for e in es], [e["maze"] for e in es],
                                       [e["max_ticks"] for e in es], plans):
                w.writerow([s, loss, m["maze"], m["episodes"], m["never"], m["rmst_99"], m["plan_ticks"],
                            m["lower_bound"], m["over_plan"], m["over_bound"]])
    cols = [(s, loss, [e["ticks_to_99"] for e in es], [e["maze"] for e in es], [e["max_ticks"] for e in es])
            for (s, loss), es in groups.items()]
    table = "\n".join(gap.gap_table(cols, plans) + ["", gap.GAP_NOTE])
    (out / "gap.md").write_text(table + "\n")
    restricted_figure([(s, loss, gap.restricted_gap(t, m, h, plans)) for s, loss, t, m, h in cols], out / "gap.png")
    print(table)
    print(f"wrote {out}/ (gap_mazes.csv, gap.md, gap.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
