"""The figures of a sweep's report (matplotlib, Agg), every mean drawn with its 95% confidence interval.

* ``coverage``: ``time_per_coverage.png`` (ticks to 33/66/99% per strategy), ``coverage_results.png`` and
  ``overlap_results.png`` (per-tick mean curve with its band, then the 100- and 400-tick checkpoints).
* ``loss`` / ``range``: ``loss_results.png`` / ``range_results.png`` (the paper's three panels against the
  swept parameter, then radio drops and the time-averaged readings).
* ``team``: ``ticks_to_99_vs_robots.png`` (ticks to 99% against team size per strategy, one panel per maze
  size: 16x16 and 32x32).
* the paper's sweeps: ``communication.png`` (bytes and messages per robot per tick, bytes and messages until
  99%).

Points and error bars use the report's interval method (``cluster``, over mazes, by default; ``t`` or the
stratified ``bootstrap`` for these mazes only: experiments/stats.py); the per-tick bands of the curves are
always t intervals (a bootstrap per tick would cost 1000 times as much), and their titles say so. Each dot is
one episode. Times to a level are censored at the horizon: a censored episode is drawn as a dark red ``x`` at
``max_ticks``, the mean is the restricted mean to the horizon (RMST), and every point or cell with censored
episodes is marked (hollow marker, "k never" beside it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.claims import METRICS, base, horizon_of, is_extra, ordered
from experiments.stats import DEFAULT_METHOD, METHOD_NAMES, band, estimate

STYLE = {"dfs": ("tab:blue", "-", "o"), "memory-greedy": ("tab:orange", "-", "s"),
         "commrl": ("tab:green", "-", "^"), "frontier": ("tab:gray", "--", "D")}
OTHER_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:red")
FIGURES = {"coverage": ("time_per_coverage.png", "coverage_results.png", "overlap_results.png",
                        "communication.png"),
           "loss": ("loss_results.png", "communication.png"),
           "range": ("range_results.png", "communication.png"),
           "team": ("ticks_to_99_vs_robots.png",)}
COMM_PANELS = ("bytes_per_robot_tick", "msgs_per_robot_tick", "bytes_to_99", "msgs_to_99")


def style(label: str, k: int) -> tuple[str, str, str]:
    """(colour, line style, marker): fixed for the paper's strategies and frontier; variants dotted."""
    colour, ls, marker = STYLE.get(base(label), (OTHER_COLOURS[k % len(OTHER_COLOURS)], ":", "x"))
    return colour, (":" if "[" in label else ls), marker


def legend_label(label: str) -> str:
    if base(label) not in STYLE or base(label) == "frontier":
        return f"{label} (extra baseline, not in the paper)"
    return f"{label} (variant)" if "[" in label else label


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def spread_note(rows: list[dict], ci: str) -> str:
    mazes, seeds = len({r["maze_id"] for r in rows}), len({r["seed"] for r in rows})
    return (f"{mazes} maze{'s' if mazes != 1 else ''} x {seeds} seed{'s' if seeds != 1 else ''} per "
            f"strategy{' and level' if rows and rows[0]['sweep'] != 'coverage' else ''}; "
            f"mean and 95% CI ({METHOD_NAMES[ci]})")


def _est(rows: list[dict], metric: str, ci: str):
    f = METRICS[metric].value
    vals = [(f(r), r["maze_id"]) for r in rows]
    vals = [(v, m) for v, m in vals if v is not None]
    return estimate([v for v, _ in vals], [m for _, m in vals], ci), [v for v, _ in vals]


def _points(ax, groups: list[tuple[str, str | None, list[list[dict]]]], strategies: list[str],
            ci: str) -> None:
    """Grouped dots (one per episode), the mean (white marker) and its CI (error bar) per strategy, one group
    per x position: ``(metric, never_key, rows)`` with ``rows[k]`` the rows of strategy k; the episodes whose
    ``never_key`` is null are counted above their dots."""
    n = len(strategies)
    width = 0.8 / max(1, n)
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is the same every time
    for g, (metric, never_key, by_strategy) in enumerate(groups):
        for k, (sid, rows) in enumerate(zip(strategies, by_strategy)):
            colour, _, marker = style(sid, k)
            e, vals = _est(rows, metric, ci)
            if not vals:
                continue
            x = g + (k - (n - 1) / 2) * width
            cens = np.array([bool(never_key) and r.get(never_key) is None for r in rows
                             if METRICS[metric].value(r) is not None])
            jitter = x + rng.uniform(-width / 4, width / 4, len(vals))
            v = np.asarray(vals, dtype=float)
            ax.scatter(jitter[~cens], v[~cens], s=9, color=colour, alpha=0.35, lw=0)
            if cens.any():  # censored at the horizon: not a time, marked as such
                ax.scatter(jitter[cens], v[cens], s=14, color="darkred", marker="x", lw=0.8, alpha=0.6)
            yerr = [[e.mean - e.lo], [e.hi - e.mean]] if e.has_ci else None
            ax.errorbar([x], [e.mean], yerr=yerr, fmt=marker, color=colour, mfc="white", mec=colour, ms=7,
                        capsize=4, lw=1.8, zorder=3)
            c = int(cens.sum())
            if c:
                ax.annotate(f"{c} never", (x, max(vals)), textcoords="offset points", xytext=(0, 5),
                            ha="center", fontsize=7, color="darkred")


def _by_strategy(rows: list[dict], strategies: list[str]) -> list[list[dict]]:
    return [[r for r in rows if r["strategy"] == s] for s in strategies]


def _legend(fig_or_ax, strategies: list[str], **kw) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=style(s, k)[0], ls=style(s, k)[1], marker=style(s, k)[2], mfc="white",
                      label=legend_label(s)) for k, s in enumerate(strategies)]
    fig_or_ax.legend(handles=handles, fontsize=8, frameon=False, **kw)


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=110)
    _plt().close(fig)


def fig_time_per_coverage(rows: list[dict], path: Path, ci: str) -> None:
    plt = _plt()
    strategies = ordered(r["strategy"] for r in rows)
    fig, ax = plt.subplots(figsize=(9, 5.4))
    by = _by_strategy(rows, strategies)
    _points(ax, [(f"t{c}", f"ticks_to_{c}", by) for c in (33, 66, 99)], strategies, ci)
    ax.set_xticks(range(3), ["one-third (33%)", "two-thirds (66%)", "full (99%)"])
    ax.set_ylabel("ticks (iterations); restricted mean to max_ticks;\nx = never reached (censored at max_ticks)")
    ax.set_title(f"Time to three levels of coverage\n{spread_note(rows, ci)}", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.set_ylim(bottom=0)
    _legend(ax, strategies, loc="upper left")
    fig.tight_layout()
    _save(fig, path)


def curve_matrix(curves: list[dict], episodes: list[str], metric: str, t_max: int) -> np.ndarray:
    """Episodes x ticks 0..t_max (in ``episodes`` order), each episode's final value carried past its end."""
    by_ep: dict[str, dict[int, float]] = {}
    wanted = set(episodes)
    for c in curves:
        if c["episode"] in wanted:
            by_ep.setdefault(c["episode"], {})[c["tick"]] = c[metric]
    eps = [e for e in episodes if e in by_ep]
    mat = np.full((len(eps), t_max + 1), np.nan)
    for i, ep in enumerate(eps):
        pts, last = by_ep[ep], 0.0
        for t in range(t_max + 1):
            last = pts.get(t, last)
            mat[i, t] = last
    return mat


def fig_checkpoints(rows: list[dict], curves: list[dict] | None, metric: str, path: Path, ci: str) -> None:
    """Coverage or overlap: the per-tick mean curve with its t band (left); at 100 and 400 ticks (points)."""
    plt = _plt()
    strategies = ordered(r["strategy"] for r in rows)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2))
    ax = axes[0]
    if curves:
        t_max = max(r["max_ticks"] for r in rows)
        t = np.arange(t_max + 1)
        for k, sid in enumerate(strategies):
            colour, ls, _ = style(sid, k)
            eps = sorted(r["episode"] for r in rows if r["strategy"] == sid)
            mat = 100 * curve_matrix(curves, eps, metric, t_max)
            if not len(mat):
                continue
            m, lo, hi = band(mat)
            ax.plot(t, m, ls, color=colour)
            ax.fill_between(t, lo, hi, color=colour, alpha=0.18, lw=0)
        for c in (100, 400):
            if c <= t_max:
                ax.axvline(c, color="k", lw=0.8, ls=":")
        ax.set_xlabel("tick (iteration)")
    else:
        ax.text(0.5, 0.5, "no curves.parquet beside the table", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_ylabel(f"{metric} (%)")
    ax.set_title("all episodes: mean, band = 95% t-CI per tick", fontsize=10)
    ax.grid(alpha=0.3)
    for ax, c in zip(axes[1:], (100, 400)):
        _points(ax, [(f"{metric}_at_{c}", None, _by_strategy(rows, strategies))], strategies, ci)
        ax.set_xticks([0], [f"after {c} ticks"])
        ax.set_ylabel(f"{metric} (%)")
        ax.set_title(f"{metric} at {c} ticks (dots = episodes)", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    _legend(fig, strategies, loc="lower center", ncol=len(strategies))
    fixed = all(horizon_of(r) == "fixed" for r in rows)
    horizon = ("every episode ran all max_ticks ticks (fixed horizon)" if fixed else
               "episodes end at 99% coverage: a checkpoint after the end carries the final state "
               "(rerun with --fixed-horizon to measure it)")
    fig.suptitle(f"Map {metric} percentage; {spread_note(rows, ci)}\n{horizon}", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.92))
    _save(fig, path)


def _lines(ax, rows: list[dict], param: str, metric: str, strategies: list[str], ci: str, scale: float,
           label_never: bool = False) -> bool:
    """Mean against the swept parameter with its CI band, per strategy; False if nothing to draw."""
    xs = sorted({r[param] for r in rows})
    drew = False
    for k, sid in enumerate(strategies):
        colour, ls, marker = style(sid, k)
        mine = [r for r in rows if r["strategy"] == sid]
        ests = [_est([r for r in mine if r[param] == x], metric, ci)[0] for x in xs]
        keep = [(x * scale, e) for x, e in zip(xs, ests) if e.n]
        if not keep:
            continue
        drew = True
        xv = [x for x, _ in keep]
        lab = legend_label(sid)
        if label_never:
            lab += f": {sum(r['ticks_to_99'] is None for r in mine)} of {len(mine)} never reach 99%"
        ax.plot(xv, [e.mean for _, e in keep], ls, color=colour, marker=marker, label=lab,
                lw=1.5 if is_extra(sid) else 2)
        ax.fill_between(xv, [e.lo if e.has_ci else e.mean for _, e in keep],
                        [e.hi if e.has_ci else e.mean for _, e in keep], color=colour, alpha=0.15, lw=0)
        if metric in ("t33", "t66", "t99"):  # mark the points whose episodes are partly censored
            key = f"ticks_to_{metric[1:]}"
            for x, e in zip(xs, ests):
                never = sum(r.get(key) is None for r in mine if r[param] == x)
                if never and e.n:
                    ax.plot([x * scale], [e.mean], "o", ms=10, mfc="none", mec="darkred", mew=1.2, zorder=4)
                    ax.annotate(f"{never} never", (x * scale, e.mean), textcoords="offset points",
                                xytext=(5, 5), fontsize=7, color="darkred")
    return drew


def fig_against(rows: list[dict], param: str, path: Path, ci: str) -> None:
    """The paper's ablation figure (ticks to 99%, average coverage, average overlap vs ``param``) and more."""
    plt = _plt()
    scale = 100.0 if param == "loss" else 1.0
    xlabel = "packet loss (%)" if param == "loss" else "communication range (CORE px)"
    fig, grid = plt.subplots(2, 3, figsize=(16, 9.5))
    axes = list(grid.flat)
    strategies = ordered(r["strategy"] for r in rows)
    panels = (("t99", "ticks to 99% coverage: restricted mean to max_ticks\n(red ring: some censored)"),
              ("coverage", "average coverage (%): final"), ("overlap", "average overlap (%): final"),
              ("dropped_pct", "messages dropped by range or loss (%)"),
              ("coverage_avg", "coverage (%) averaged over ticks 0..max_ticks"),
              ("overlap_avg", "overlap (%) averaged over ticks 0..max_ticks"))
    for i, (ax, (metric, ylabel)) in enumerate(zip(axes, panels)):
        if not _lines(ax, rows, param, metric, strategies, ci, scale, label_never=i == 0):
            ax.text(0.5, 0.5, "not in this table", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    max_ticks = max(r["max_ticks"] for r in rows)
    if any(r["ticks_to_99"] is None for r in rows):  # the ceiling the never-finished episodes sit on
        axes[0].axhline(max_ticks, color="k", lw=0.8, ls=":")
        axes[0].set_ylim(0, max_ticks * 1.05)
    else:
        axes[0].set_ylim(bottom=0)
    if param == "range":
        for ax in axes:
            ax.invert_xaxis()  # the paper reads from strong (1500) to weak (500) communication
    what = "packet loss" if param == "loss" else "communication range"
    fixed = all(horizon_of(r) == "fixed" for r in rows)
    fig.suptitle(f"Impact of the {what}. Top: the paper's panels (final values). Bottom: radio drops; "
                 f"coverage and overlap averaged over time.\n{spread_note(rows, ci)}; "
                 + ("fixed horizon" if fixed else "episodes end at 99% coverage (final coverage is then ~99% "
                                                  "by construction)"), fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(2, len(labels)), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 0.93))
    _save(fig, path)


def fig_communication(rows: list[dict], path: Path, ci: str) -> None:
    """What each strategy puts on the air: per robot per tick, and in all until 99% coverage."""
    plt = _plt()
    strategies = ordered(r["strategy"] for r in rows)
    sweep = rows[0]["sweep"]
    param = sweep if sweep in ("loss", "range") else None
    fig, grid = plt.subplots(2, 2, figsize=(12, 9))
    for ax, metric in zip(grid.flat, COMM_PANELS):
        m = METRICS[metric]
        missing = [c for c in m.columns if c not in rows[0]]
        ax.set_title(m.label, fontsize=10)
        ax.grid(alpha=0.3)
        if missing:
            ax.text(0.5, 0.5, f"not scored: no {', '.join(missing)} column", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        if param:
            _lines(ax, rows, param, metric, strategies, ci, 100.0 if param == "loss" else 1.0)
            ax.set_xlabel("packet loss (%)" if param == "loss" else "communication range (CORE px)")
            if param == "range":
                ax.invert_xaxis()
        else:
            key = "ticks_to_99" if metric.endswith("_to_99") else None
            _points(ax, [(metric, key, _by_strategy(rows, strategies))], strategies, ci)
            ax.set_xticks([])
        ax.set_ylim(bottom=0)
    _legend(fig, strategies, loc="lower center", ncol=min(4, len(strategies)))
    fig.suptitle("Communication: payload bytes and messages put on the air (a broadcast counts once)\n"
                 "'to 99%' = until the tick that reached 99% coverage (episodes that never did: left out)\n"
                 + spread_note(rows, ci), fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.91))
    _save(fig, path)


def side(size: str) -> tuple[int, str]:
    """Sort key of a ``maze_size`` such as ``16x16`` (by area; an unknown size last)."""
    try:
        w, h = (int(v) for v in size.split("x"))
    except (AttributeError, ValueError):
        return (1 << 62, str(size))
    return (w * h, size)


def team_name(tid: str | None) -> str:
    """A team id without its hash (``mixed-cycled-3fa0b1c2d3e4`` -> ``mixed-cycled``; one name for the
    cycled teams of every size), or "the default uniform team"."""
    return tid.rsplit("-", 1)[0] if tid else "the default uniform team"


def fig_team(rows: list[dict], path: Path, ci: str) -> None:
    """Ticks to 99% against team size: one panel per maze size, one line per strategy, mean and 95% CI over
    the mazes and seeds of each point (restricted mean to max_ticks); a hollow marker where some episodes
    never reached 99% (censored at max_ticks), the count written beside it."""
    plt = _plt()
    sizes = sorted({r.get("maze_size") or "?" for r in rows}, key=side)
    strategies = ordered(r["strategy"] for r in rows)
    fig, axes = plt.subplots(1, len(sizes), figsize=(6.2 * len(sizes), 5.2), squeeze=False)
    for ax, size in zip(axes[0], sizes):
        at = [r for r in rows if (r.get("maze_size") or "?") == size]
        robots = sorted({r["robots"] for r in at})
        for k, sid in enumerate(strategies):
            colour, ls, marker = style(sid, k)
            shift = 2 ** ((k - (len(strategies) - 1) / 2) * 0.04)  # side by side on the log axis
            pts = []
            for n in robots:
                group = [r for r in at if r["strategy"] == sid and r["robots"] == n]
                e, _ = _est(group, "t99", ci)
                if e.n:
                    pts.append((n * shift, e, sum(r.get("ticks_to_99") is None for r in group)))
            if not pts:
                continue
            x = [p[0] for p in pts]
            ax.plot(x, [p[1].mean for p in pts], ls, color=colour, lw=1.5 if is_extra(sid) else 2,
                    label=legend_label(sid))
            for xi, e, never in pts:
                yerr = [[e.mean - e.lo], [e.hi - e.mean]] if e.has_ci else None
                ax.errorbar([xi], [e.mean], yerr=yerr, fmt=marker, color=colour, ms=7, capsize=4, lw=1.4,
                            mfc="white" if never else colour, mec=colour, zorder=3)
                if never:
                    ax.annotate(f"{never} never", (xi, e.mean), textcoords="offset points", xytext=(6, 4),
                                fontsize=7, color="darkred")
        if any(r.get("ticks_to_99") is None for r in at):  # the ceiling the never-finished episodes sit on
            ax.axhline(max(r["max_ticks"] for r in at), color="k", lw=0.8, ls=":")
        ax.set_xscale("log", base=2)
        ax.set_xticks(robots, [str(n) for n in robots])
        ax.minorticks_off()
        ax.set_ylim(bottom=0)
        ax.set_xlabel("robots in the team")
        ax.set_ylabel("ticks to 99% coverage (restricted mean to max_ticks)")
        mazes, seeds = len({r["maze_id"] for r in at}), len({r["seed"] for r in at})
        ax.set_title(f"{size} mazes: {mazes} maze{'s' if mazes != 1 else ''} x {seeds} "
                     f"seed{'s' if seeds != 1 else ''} per point", fontsize=10)
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8, frameon=False)
    teams = sorted({team_name(r.get("team")) for r in rows})
    fig.suptitle(f"Ticks to 99% coverage against team size; mean and 95% CI ({METHOD_NAMES[ci]}) over mazes "
                 f"and seeds\nteam: {', '.join(teams) if len(teams) <= 2 else f'{len(teams)} teams'}; hollow "
                 f"marker: some episodes never reached 99% (censored at max_ticks)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.9))
    _save(fig, path)


def make_figures(rows: list[dict], curves: list[dict] | None, fig_dir: Path, ci: str = DEFAULT_METHOD
                 ) -> list[Path]:
    """Every figure of the table's sweep into ``fig_dir``; returns their paths.

    A table with both horizons draws its checkpoint figures from the fixed-horizon episodes and the others
    from those that stopped at 99% (the same runs up to that tick)."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    sweep = rows[0]["sweep"]
    fixed = [r for r in rows if horizon_of(r) == "fixed"]
    stopped = [r for r in rows if horizon_of(r) != "fixed"]
    primary = stopped or fixed
    paths = [fig_dir / name for name in FIGURES[sweep]]
    if sweep == "team":
        fig_team(primary, paths[0], ci)
        return paths
    if sweep == "coverage":
        fig_time_per_coverage(primary, paths[0], ci)
        fig_checkpoints(fixed or primary, curves, "coverage", paths[1], ci)
        fig_checkpoints(fixed or primary, curves, "overlap", paths[2], ci)
    else:
        fig_against(fixed or primary, sweep, paths[0], ci)
    fig_communication(primary, paths[-1], ci)
    return paths
