"""Ticks against bytes: strategies x communication settings, the Pareto front of ticks to 99% coverage against
bytes sent per robot per tick.

A front end of the sweep machinery (``experiments.sweep``: the same flags, plan, resume, engines and Dask), run
once per communication setting (``--settings``; each setting's episodes go to ``--out``/SETTING, so a rerun
skips finished ones), on the simulator by default. A setting is the communication family's parameters
(swarm.robot.comm) joined by ``+``: ``every`` (the default: a broadcast every tick), ``comm=event+repeat=2``,
``comm=voi+price=2.5+heartbeat=30``; a parameter a strategy does not declare is not given to it.

Writes ``pareto.csv`` and ``pareto.md`` (one row per strategy, setting and loss), ``episodes.csv`` (one row
per episode, with its ``setting``) and ``pareto.png`` (one panel per loss) into ``--out``, and prints the Markdown. Ticks to 99% are censored at ``--max-ticks``: an episode that
never reaches 99% is counted (column "not 99%") and never averaged as a time; the point is the restricted
mean time to the horizon (RMST, the mean of min(T, max_ticks)) with its 95% cluster-bootstrap interval over
mazes (experiments/stats.py); bytes per robot per tick is the mean over episodes of bytes_tx / (ticks x
robots) (to the end of the episode: 99% coverage or the horizon) with the same interval. The non-dominated
points of each loss (no other point has fewer bytes and fewer ticks) are joined. The goal line says whether
a point at <= 1 byte per robot per tick is within 5% of the fastest point's RMST at that loss.

Usage::

    python -m experiments.pareto --mazes paper --losses 0,0.1 --seeds 1-2 --out runs/pareto
    python -m experiments.pareto --strategies nearest,frontier --settings every,comm=event --seeds 1
"""

from __future__ import annotations

import contextlib
import csv
import re
import sys
from pathlib import Path

from experiments.stats import censored_times, cluster_bootstrap, holm, paired
from experiments.sweep import make_parser, plan_from_args, run_sweep
from experiments.tables import TABLE_COLUMNS, write_csv
from swarm.flag_types import add_list, non_negative, probability

PROG = "python -m experiments.pareto"
DEFAULT_LOSSES = (0.0, 0.1)
DEFAULT_STRATEGIES = ("nearest", "frontier", "commrl", "memory-greedy", "dfs")
DEFAULT_SETTINGS = ("every", "comm=event", "comm=event+repeat=2", "comm=voi+price=1.5",
                    "comm=voi+price=2.5+heartbeat=30")
#: The goal: at most this many bytes per robot per tick, within this fraction of the fastest point's ticks.
GOAL_BYTES, GOAL_SLOWER = 1.0, 0.05
COLUMNS = ("strategy", "setting", "loss", "episodes", "t99_rmst", "t99_lo", "t99_hi", "not_99", "bytes",
           "bytes_lo", "bytes_hi", "msgs", "front")


def setting(text: str) -> tuple[str, ...]:
    """A ``--settings`` item: ``every`` or ``KEY=VALUE+KEY=VALUE``, as ``--param`` items."""
    text = text.strip()
    if text == "every":
        return ()
    items = tuple(t.strip() for t in text.split("+"))
    if not items or any(not re.fullmatch(r"[a-z_]+=[^+=\s]+", t) for t in items):
        raise ValueError(f"{text!r}: expected 'every' or KEY=VALUE+KEY=VALUE")
    return items


def slug(items: tuple[str, ...]) -> str:
    return "+".join(items) if items else "every"


def grid(p):
    add_list(p, "--losses", probability, default=list(DEFAULT_LOSSES), metavar="LOSS",
             help="per-receiver loss probabilities in [0, 1], comma- or space-separated (default 0,0.1)")
    p.add_argument("--range", type=non_negative, default=1500.0,
                   help="radio range in CORE canvas pixels (default 1500)")
    add_list(p, "--settings", setting, default=[setting(s) for s in DEFAULT_SETTINGS], metavar="SETTING",
             help="communication settings, comma- or space-separated, each 'every' or KEY=VALUE+KEY=VALUE "
                  f"(default {','.join(DEFAULT_SETTINGS)})")
    return lambda a: (a.losses, [a.range])


def summarise(rows: list[dict], max_ticks: int) -> list[dict]:
    """One point per (strategy label, setting, loss): RMST to 99% and bytes per robot per tick, with their
    cluster-bootstrap intervals over mazes, and whether it is on its loss's front."""
    groups: dict[tuple[str, str, float], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["strategy"], r["setting"], r["loss"]), []).append(r)
    points = []
    for (label, where, loss), rs in groups.items():
        mazes = [r["maze_id"] for r in rs]
        cens = censored_times([r["ticks_to_99"] for r in rs], max_ticks, mazes)
        per = [r["bytes_tx"] / (r["ticks"] * r["robots"]) for r in rs]
        msgs = [r["msgs_tx"] / (r["ticks"] * r["robots"]) for r in rs]
        b = cluster_bootstrap(per, mazes)
        points.append({"strategy": label, "setting": where, "loss": loss, "episodes": len(rs),
                       "t99_rmst": cens.rmst.mean, "t99_lo": cens.rmst.lo, "t99_hi": cens.rmst.hi,
                       "not_99": cens.never, "bytes": b.mean, "bytes_lo": b.lo, "bytes_hi": b.hi,
                       "msgs": sum(msgs) / len(msgs), "front": False})
    for loss in {p["loss"] for p in points}:
        mine = [p for p in points if p["loss"] == loss]
        for p in mine:
            p["front"] = not any(q is not p and q["bytes"] <= p["bytes"] and q["t99_rmst"] <= p["t99_rmst"]
                                 and (q["bytes"] < p["bytes"] or q["t99_rmst"] < p["t99_rmst"]) for q in mine)
    points.sort(key=lambda p: (p["loss"], p["bytes"]))
    return points


def goal_lines(points: list[dict]) -> list[str]:
    """Per loss: the fastest point, and the best point at <= GOAL_BYTES, and whether the goal is reached."""
    out = []
    for loss in sorted({p["loss"] for p in points}):
        mine = [p for p in points if p["loss"] == loss]
        fastest = min(mine, key=lambda p: p["t99_rmst"])
        cheap = [p for p in mine if p["bytes"] <= GOAL_BYTES]
        bound = fastest["t99_rmst"] * (1 + GOAL_SLOWER)
        head = (f"loss {loss:g}: fastest {fastest['strategy']} ({fastest['setting']}) t99 RMST "
                f"{fastest['t99_rmst']:.1f} at {fastest['bytes']:.2f} B/robot/tick; ")
        if not cheap:
            out.append(head + f"no point at <= {GOAL_BYTES:g} B/robot/tick: goal not reached")
            continue
        best = min(cheap, key=lambda p: p["t99_rmst"])
        verdict = "reached" if best["t99_rmst"] <= bound else "not reached"
        out.append(head + f"best at <= {GOAL_BYTES:g} B: {best['strategy']} ({best['setting']}) "
                          f"{best['t99_rmst']:.1f} ({100 * (best['t99_rmst'] / fastest['t99_rmst'] - 1):+.1f}%): "
                          f"goal {verdict} (point estimates)")
    return out


def paired_against_every(rows: list[dict], max_ticks: int) -> list[dict]:
    """Each strategy's setting against its own ``every`` at the same loss, paired by maze and seed: the mean
    difference of min(ticks to 99%, horizon) (negative: faster than ``every``) with its cluster-bootstrap
    interval over mazes, the Wilcoxon p over per-maze means, and Holm's adjustment across all of them."""
    capped = {}
    for r in rows:
        t = r["ticks_to_99"]
        capped[(r["strategy_id"], r["setting"], r["loss"], r["maze_id"], r["seed"])] = \
            min(float(t), max_ticks) if t is not None else float(max_ticks)
    out = []
    for sid, where, loss in sorted({(k[0], k[1], k[2]) for k in capped if k[1] != "every"}):
        keys = sorted((k[3], k[4]) for k in capped if k[:3] == (sid, where, loss)
                      and (sid, "every", loss, k[3], k[4]) in capped)
        if not keys:
            continue
        a = [capped[(sid, where, loss, m, sd)] for m, sd in keys]
        b = [capped[(sid, "every", loss, m, sd)] for m, sd in keys]
        pr = paired(a, b, [m for m, _ in keys])
        out.append({"strategy": sid, "setting": where, "loss": loss, "pairs": len(keys), "diff": pr.diff.mean,
                    "lo": pr.diff.lo, "hi": pr.diff.hi, "p": pr.p})
    for d, h in zip(out, holm([d["p"] for d in out])):
        d["p_holm"] = h
    return out


def paired_markdown(diffs: list[dict]) -> str:
    head = "| strategy | setting vs every | loss | pairs | t99 difference [95% CI] | p | p (Holm) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for d in diffs:
        lines.append(f"| {d['strategy']} | {d['setting']} | {d['loss']:g} | {d['pairs']} | {d['diff']:+.1f} "
                     f"[{d['lo']:+.1f}, {d['hi']:+.1f}] | {d['p']:.2g} | {d['p_holm']:.2g} |")
    return "\n".join(lines)


def markdown(points: list[dict]) -> str:
    head = ("| strategy | setting | loss | t99 RMST [95% CI] | not 99% | bytes/robot/tick [95% CI] | "
            "msgs/robot/tick | on front |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for p in points:
        lines.append(f"| {p['strategy']} | {p['setting']} | {p['loss']:g} | {p['t99_rmst']:.1f} "
                     f"[{p['t99_lo']:.1f}, {p['t99_hi']:.1f}] | {p['not_99']}/{p['episodes']} | "
                     f"{p['bytes']:.2f} [{p['bytes_lo']:.2f}, {p['bytes_hi']:.2f}] | {p['msgs']:.2f} | "
                     f"{'yes' if p['front'] else ''} |")
    return "\n".join(lines)


def figure(points: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    losses = sorted({p["loss"] for p in points})
    fig, axes = plt.subplots(1, len(losses), figsize=(6.5 * len(losses), 5.2), squeeze=False)
    names = sorted({p["strategy"].split("[")[0] for p in points})
    settings = sorted({p["setting"] for p in points})
    colours = {n: plt.cm.tab10(i % 10) for i, n in enumerate(names)}
    markers = dict(zip(settings, "osD^vP*X"))
    for ax, loss in zip(axes[0], losses):
        mine = [p for p in points if p["loss"] == loss]
        for p in mine:
            ax.errorbar(p["bytes"], p["t99_rmst"],
                        xerr=[[p["bytes"] - p["bytes_lo"]], [p["bytes_hi"] - p["bytes"]]],
                        yerr=[[p["t99_rmst"] - p["t99_lo"]], [p["t99_hi"] - p["t99_rmst"]]],
                        fmt=markers.get(p["setting"], "o"), color=colours[p["strategy"].split("[")[0]],
                        ms=6, capsize=2, lw=0.8, alpha=0.9)
        front = sorted((p for p in mine if p["front"]), key=lambda p: p["bytes"])
        ax.plot([p["bytes"] for p in front], [p["t99_rmst"] for p in front], "k--", lw=1, label="front")
        ax.axvline(GOAL_BYTES, color="grey", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_xlabel("bytes sent per robot per tick (log)")
        ax.set_ylabel("ticks to 99% coverage (RMST, 95% CI over mazes)")
        ax.set_title(f"loss {loss:g}")
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=colours[n], marker="o", ls="", label=n) for n in names]
    handles += [plt.Line2D([], [], color="k", marker=markers[s], ls="", label=s) for s in settings]
    handles.append(plt.Line2D([], [], color="k", ls="--", label="non-dominated"))
    axes[0][-1].legend(handles=handles, fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = make_parser(PROG, __doc__.splitlines()[0], "runs/pareto", default_engine="sim")
    p.set_defaults(strategies=None)
    args, _, _ = plan_from_args(p, "loss", argv + ["--list"], grid)  # parse and check once, run nothing
    out = Path(args.out)
    strategies = args.strategies or list(DEFAULT_STRATEGIES)
    base = list(argv)
    rows: list[dict] = []
    status = 0
    max_ticks = args.max_ticks
    for items in args.settings:
        where = slug(items)
        # Each setting is one sweep of its own folder; a parameter goes only to strategies declaring it.
        sub = base + ([] if args.strategies else ["--strategies", ",".join(strategies)]) + ["--out", str(out / where)]
        for item in items:
            sub += ["--param", item]
        sp = make_parser(PROG, __doc__.splitlines()[0], "runs/pareto", default_engine="sim")
        sargs, plan, mine = plan_from_args(sp, "loss", sub, grid)
        with contextlib.redirect_stdout(sys.stderr):
            st, srows, _, meta = run_sweep(PROG, sargs, plan, mine, out / where, f"{PROG} " + " ".join(sub))
        status = max(status, st)
        if meta is None:
            continue
        rows += [dict(r, setting=where) for r in srows]
        max_ticks = plan.max_ticks
    if not rows:
        return status or 1
    points = summarise(rows, max_ticks)
    write_csv(out / "episodes.csv", rows, (*TABLE_COLUMNS, ("setting", "s")))  # paired comparisons of settings
    with open(out / "pareto.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows({k: p[k] for k in COLUMNS} for p in points)
    command = f"{PROG} " + " ".join(argv)
    mazes = len({r["maze_id"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    diffs = paired_against_every(rows, max_ticks)
    md = "\n".join([f"<!-- {command}; {mazes} mazes, seeds {','.join(map(str, seeds))} -->", markdown(points),
                    "", *[f"- {g}" for g in goal_lines(points)], "",
                    "Each setting against the same strategy's `every` (t99 capped at the horizon, paired by maze "
                    "and seed; cluster bootstrap over mazes; Wilcoxon over per-maze means; Holm across the rows):",
                    "", paired_markdown(diffs)])
    (out / "pareto.md").write_text(md + "\n")
    figure(points, out / "pareto.png", f"{command}  ({mazes} mazes, seeds {','.join(map(str, seeds))})")
    print(md)
    return status


if __name__ == "__main__":
    sys.exit(main())
