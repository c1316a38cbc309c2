"""Figures and ``report.md`` of a sweep, from its table: our numbers beside each claim of the paper.

    python -m experiments.report --table runs/loss_sweep/table.parquet        # or table.csv
    python -m experiments.report --table runs/coverage/table.parquet --out somewhere/

Which figures and claims depends on the table's ``sweep`` column:

* ``coverage``: figures/time_per_coverage.png (ticks to 33/66/99% per strategy), coverage_results.png and
  overlap_results.png (per-tick mean over all episodes, then the 100- and 400-tick checkpoints); the claims
  of the paper's "Results" section (and the Conclusion's summary figures).
* ``loss`` / ``range``: figures/loss_results.png or range_results.png (ticks to 99%, average coverage,
  average overlap against the parameter, mean and IQR band over mazes and seeds); the claims of "Ablation
  studies on communication efficiency".

An episode that never reaches a coverage level within ``max_ticks`` counts as ``max_ticks`` for that level,
and figures and tables say how many did. "Average coverage" / "average overlap" are read two ways: each
episode's final value (at 99% coverage or at max_ticks) and the value averaged over ticks 0..max_ticks
(``coverage_avg``, ``overlap_avg``), each then averaged over mazes and seeds. ``curves.parquet`` beside the
table (written by every sweep) feeds the per-tick panels; without it those panels and two claims are left
out.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from experiments.episodes import read_json
from experiments.execute import fmt_duration
from experiments.grids import EXTRA_STRATEGIES, PAPER_STRATEGIES, SWEEP_TITLES
from experiments.tables import read_curves, read_table
from swarm.cli import Parser

STYLE = {"dfs": ("tab:blue", "-", "o"), "memory-greedy": ("tab:orange", "-", "s"),
         "commrl": ("tab:green", "-", "^"), "frontier": ("tab:gray", "--", "D")}
OTHER_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:red")
PAPER_NAMES = {"dfs": "DFS", "memory-greedy": "memory-greedy RL", "commrl": "proposed (commrl)"}
# Tolerances for the paper's approximate numbers (stated in the report).
TOL_TICKS = 0.25  # "approx. 100 more iterations": within +-25% of the stated amount
TOL_PP = 5.0      # a stated percentage: within +-5 percentage points
COMPARABLE = 0.10  # "comparable": within 10% of each other
FLAT_PP = 1.0     # "decreases": by more than 1 percentage point between the grid's ends
FIGURES = {"coverage": ("time_per_coverage.png", "coverage_results.png", "overlap_results.png"),
           "loss": ("loss_results.png",), "range": ("range_results.png",)}


def base(sid: str) -> str:
    return sid.rsplit("-v", 1)[0] if "-v" in sid else sid


def is_extra(sid: str) -> bool:
    return sid in EXTRA_STRATEGIES or base(sid) not in PAPER_NAMES


def ordered(strategies) -> list[str]:
    rank = {b: i for i, b in enumerate(("dfs", "memory-greedy", "commrl", "frontier"))}
    return sorted(set(strategies), key=lambda s: (rank.get(base(s), 99), s))


def label(sid: str) -> str:
    return f"{sid} (extra baseline, not in the paper)" if is_extra(sid) else sid


def style(sid: str, k: int) -> tuple[str, str, str]:
    return STYLE.get(base(sid), (OTHER_COLOURS[k % len(OTHER_COLOURS)], ":", "x"))


def level(r: dict, key: str) -> int:
    """A coverage level's tick, ``max_ticks`` if never reached."""
    return r[key] if r[key] is not None else r["max_ticks"]


def never(rows: list[dict], key: str = "ticks_to_99") -> int:
    return sum(r[key] is None for r in rows)


def mean(xs) -> float:
    xs = list(xs)
    return float(np.mean(xs)) if xs else float("nan")


def iqr(xs) -> tuple[float, float]:
    xs = list(xs)
    if not xs:
        return float("nan"), float("nan")
    q1, q3 = np.percentile(xs, [25, 75])
    return float(q1), float(q3)


def pick(strategies: list[str], name: str) -> str | None:
    """The table's strategy id for a paper name (dfs, memory-greedy, commrl): the paper-era id if present."""
    cands = [s for s in strategies if base(s) == name]
    if not cands:
        return None
    for s in PAPER_STRATEGIES:
        if s in cands:
            return s
    return sorted(cands)[-1]


def curve_matrix(curves: list[dict], episodes: set[str], metric: str, t_max: int) -> np.ndarray:
    """Episodes x ticks 0..t_max, each episode's final value carried past its end."""
    by_ep: dict[str, dict[int, float]] = {}
    for c in curves:
        if c["episode"] in episodes:
            by_ep.setdefault(c["episode"], {})[c["tick"]] = c[metric]
    mat = np.full((len(by_ep), t_max + 1), np.nan)
    for i, (_, pts) in enumerate(sorted(by_ep.items())):
        last = 0.0
        for t in range(t_max + 1):
            last = pts.get(t, last)
            mat[i, t] = last
    return mat


# --------------------------------------------------------------------------------------------------- figures

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _spread_note(rows: list[dict]) -> str:
    mazes = len({r["maze_id"] for r in rows})
    seeds = len({r["seed"] for r in rows})
    return f"{mazes} maze{'s' if mazes != 1 else ''} x {seeds} seed{'s' if seeds != 1 else ''}"


def fig_against(rows: list[dict], param: str, path: Path) -> None:
    """The paper's ablation figure (ticks to 99%, average coverage, average overlap vs ``param``) and more."""
    plt = _plt()
    xs = sorted({r[param] for r in rows})
    scale = 100.0 if param == "loss" else 1.0
    xlabel = "packet loss (%)" if param == "loss" else "communication range (CORE px)"
    fig, grid = plt.subplots(2, 3, figsize=(16, 9.5))
    axes = list(grid.flat)
    strategies = ordered(r["strategy"] for r in rows)

    def avg(key):
        return lambda r: 100 * r[key] if r[key] is not None else float("nan")

    def dropped(r):
        lost = (r["msgs_dropped_loss"] or 0) + (r["msgs_dropped_range"] or 0)
        return 100 * lost / max(1, r["msgs_sent"] or 0)

    panels = (("ticks to 99% coverage (never reached = max_ticks)", lambda r: level(r, "ticks_to_99")),
              ("average coverage (%): final", lambda r: 100 * r["coverage"]),
              ("average overlap (%): final", lambda r: 100 * r["overlap"]),
              ("messages dropped by range or loss (%)", dropped),
              ("coverage (%) averaged over ticks 0..max_ticks", avg("coverage_avg")),
              ("overlap (%) averaged over ticks 0..max_ticks", avg("overlap_avg")))
    for k, sid in enumerate(strategies):
        colour, ls, marker = style(sid, k)
        mine = [r for r in rows if r["strategy"] == sid]
        for ax, (_, f) in zip(axes, panels):
            m, lo, hi = [], [], []
            for x in xs:
                vals = [f(r) for r in mine if r[param] == x]
                m.append(mean(vals))
                q1, q3 = iqr(vals)
                lo.append(q1)
                hi.append(q3)
            xv = [x * scale for x in xs]
            lab = label(sid)
            if ax is axes[0]:
                lab += f": {never(mine)} of {len(mine)} never reach 99%"
            ax.plot(xv, m, ls, color=colour, marker=marker, label=lab, lw=2 if not is_extra(sid) else 1.5)
            ax.fill_between(xv, lo, hi, color=colour, alpha=0.12, lw=0)
    max_ticks = max(r["max_ticks"] for r in rows)
    for ax, (ylabel, _) in zip(axes, panels):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if any(r["ticks_to_99"] is None for r in rows):  # show the ceiling the never-finished episodes sit on
        axes[0].axhline(max_ticks, color="k", lw=0.8, ls=":")
        axes[0].set_ylim(0, max_ticks * 1.05)
    else:
        axes[0].set_ylim(bottom=0)
    if param == "range":
        for ax in axes:
            ax.invert_xaxis()  # the paper reads from strong (1500) to weak (500) communication
    what = "packet loss" if param == "loss" else "communication range"
    fig.suptitle(f"Impact of the {what}. Top: the paper's panels, iterations, average coverage, average "
                 f"overlap "
                 f"(final values). Bottom: radio drops; coverage and overlap averaged over time.\n"
                 f"{_spread_note(rows)}; line = mean, band = IQR")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(2, len(labels)), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 0.94))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _boxes(ax, groups: list[list[list[float]]], strategies: list[str], never_counts=None) -> None:
    """Grouped box plots: groups[g][k] = values of strategy k in group g.

    Box = IQR, whiskers 1.5 IQR, ^ = mean; ``never_counts[g][k]`` > 0 is written above its box.
    """
    n = len(strategies)
    width = 0.8 / n
    for k, sid in enumerate(strategies):
        colour, _, _ = style(sid, k)
        data = [g[k] for g in groups]
        pos = [g + (k - (n - 1) / 2) * width for g in range(len(groups))]
        keep = [(p, d) for p, d in zip(pos, data) if d]
        if not keep:
            continue
        bp = ax.boxplot([d for _, d in keep], positions=[p for p, _ in keep], widths=width * 0.85,
                        patch_artist=True, showmeans=True, manage_ticks=False, medianprops={"color": "k"},
                        meanprops={"marker": "^", "markerfacecolor": "white", "markeredgecolor": "k"})
        for patch in bp["boxes"]:
            patch.set_facecolor(colour)
            patch.set_alpha(0.6)
            if is_extra(sid):
                patch.set_hatch("//")
        if never_counts:
            for g, p in enumerate(pos):
                c = never_counts[g][k]
                if c:
                    ax.annotate(f"{c} never", (p, max(groups[g][k])), textcoords="offset points",
                                xytext=(0, 4), ha="center", fontsize=7, color="darkred")


def _legend_patches(strategies: list[str]):
    from matplotlib.patches import Patch

    return [Patch(facecolor=style(s, k)[0], alpha=0.6, hatch="//" if is_extra(s) else None, label=label(s))
            for k, s in enumerate(strategies)]


def fig_time_per_coverage(rows: list[dict], path: Path) -> None:
    plt = _plt()
    strategies = ordered(r["strategy"] for r in rows)
    keys = ("ticks_to_33", "ticks_to_66", "ticks_to_99")
    groups = [[[level(r, key) for r in rows if r["strategy"] == s] for s in strategies] for key in keys]
    counts = [[never([r for r in rows if r["strategy"] == s], key) for s in strategies] for key in keys]
    fig, ax = plt.subplots(figsize=(9, 5.2))
    _boxes(ax, groups, strategies, counts)
    ax.set_xticks(range(3), ["one-third (33%)", "two-thirds (66%)", "full (99%)"])
    ax.set_ylabel("ticks (iterations); never reached = max_ticks")
    ax.set_title(f"Time to three levels of coverage; {_spread_note(rows)}; box = IQR, ^ = mean")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(handles=_legend_patches(strategies), fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_checkpoints(rows: list[dict], curves: list[dict] | None, metric: str, path: Path) -> None:
    """Coverage or overlap: mean per-tick curve over all episodes (left); at 100 and 400 ticks (boxes)."""
    plt = _plt()
    strategies = ordered(r["strategy"] for r in rows)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    ax = axes[0]
    if curves:
        t_max = max(c["tick"] for c in curves)
        for k, sid in enumerate(strategies):
            colour, ls, _ = style(sid, k)
            eps = {r["episode"] for r in rows if r["strategy"] == sid}
            mat = 100 * curve_matrix(curves, eps, metric, t_max)
            if not len(mat):
                continue
            t = np.arange(t_max + 1)
            ax.plot(t, mat.mean(axis=0), ls, color=colour)
            q1, q3 = np.percentile(mat, [25, 75], axis=0)
            ax.fill_between(t, q1, q3, color=colour, alpha=0.12, lw=0)
        for c in (100, 400):
            if c <= t_max:
                ax.axvline(c, color="k", lw=0.8, ls=":")
        ax.set_xlabel("tick (iteration)")
    else:
        ax.text(0.5, 0.5, "no curves.parquet beside the "
                          "table", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel(f"{metric} (%)")
    ax.set_title("average over all episodes (line = mean, band = IQR)")
    ax.grid(alpha=0.3)
    for ax, c in zip(axes[1:], (100, 400)):
        groups = [[[100 * r[f"{metric}_at_{c}"] for r in rows if r["strategy"] == s] for s in strategies]]
        _boxes(ax, groups, strategies)
        ax.set_xticks([0], [f"after {c} ticks"])
        ax.set_ylabel(f"{metric} (%)")
        ax.set_title(f"{metric} at {c} ticks (box = IQR, ^ = mean)")
        ax.grid(axis="y", alpha=0.3)
    fig.legend(handles=_legend_patches(strategies), loc="lower center", ncol=len(strategies), fontsize=8,
               frameon=False)
    fig.suptitle(f"Map {metric} percentage; {_spread_note(rows)}; an episode ends at 99% coverage and a "
                 f"checkpoint after its end carries the final state")
    fig.tight_layout(rect=(0, 0.06, 1, 0.94))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def make_figures(rows: list[dict], curves: list[dict] | None, fig_dir: Path) -> list[Path]:
    fig_dir.mkdir(parents=True, exist_ok=True)
    sweep = rows[0]["sweep"]
    paths = [fig_dir / name for name in FIGURES[sweep]]
    if sweep == "coverage":
        fig_time_per_coverage(rows, paths[0])
        fig_checkpoints(rows, curves, "coverage", paths[1])
        fig_checkpoints(rows, curves, "overlap", paths[2])
    else:
        fig_against(rows, sweep, paths[0])
    return paths


# ---------------------------------------------------------------------------------------------------- claims

@dataclass
class Claim:
    quote: str
    ours: str
    verdict: str  # holds | partly holds | does not hold | not testable


HOLDS, PARTLY, NOT, UNTESTABLE = "holds", "partly holds", "does not hold", "not testable"


def _pct(x: float) -> str:
    return "-" if x != x else f"{100 * x:.1f}%"


def _pp(x: float) -> str:
    return f"{100 * x:+.1f} pp"


def _t(x: float) -> str:
    return "-" if x != x else f"{x:.1f}"


def _verdict(all_ok: bool, some_ok: bool = False) -> str:
    return HOLDS if all_ok else PARTLY if some_ok else NOT


def _near(x: float, target: float, rel: float | None = None, abs_: float | None = None) -> bool:
    if x != x:
        return False
    return abs(x - target) <= (rel * abs(target) if rel is not None else abs_)


class Stats:
    """Means over mazes and seeds of one strategy (optionally at one value of the swept parameter)."""

    def __init__(self, rows: list[dict], curves: list[dict] | None = None) -> None:
        self.rows = rows
        self.curves = curves
        self.strategies = ordered(r["strategy"] for r in rows)
        self.ids = {n: pick(self.strategies, n) for n in PAPER_NAMES}
        self._mats: dict = {}

    def sel(self, name: str, **cond) -> list[dict]:
        sid = self.ids.get(name) or name
        return [r for r in self.rows if r["strategy"] == sid and all(r[k] == v for k, v in cond.items())]

    def m(self, name: str, metric: str | Callable, **cond) -> float:
        if callable(metric):
            f = metric
        elif metric.startswith("ticks_to"):
            def f(r):
                return level(r, metric)
        else:
            def f(r):
                return r[metric]
        return mean(f(r) for r in self.sel(name, **cond))

    def missing(self, *names: str) -> list[str]:
        return [n for n in names if self.ids.get(n) is None]

    def curve_mean_at(self, name: str, t: int) -> float:
        mat = self._mat(name, "coverage")
        if mat is None or not len(mat):
            return float("nan")
        return float(mat[:, min(t, mat.shape[1] - 1)].mean())

    def _mat(self, name: str, metric: str):
        if not self.curves:
            return None
        key = (name, metric)
        if key not in self._mats:
            eps = {r["episode"] for r in self.sel(name)}
            t_max = max(r["max_ticks"] for r in self.rows)
            self._mats[key] = curve_matrix(self.curves, eps, metric, t_max)
        return self._mats[key]

    def ticks_to(self, name: str, frac: float) -> list[int]:
        """Per episode, the first tick with coverage >= frac (max_ticks if never), from the curves."""
        mat = self._mat(name, "coverage")
        if mat is None:
            return []
        out = []
        for row in mat:
            hit = np.nonzero(row >= frac)[0]
            out.append(int(hit[0]) if len(hit) else len(row) - 1)
        return out


def _untestable(quote: str, why: str) -> Claim:
    return Claim(quote, why, UNTESTABLE)


def coverage_claims(st: Stats) -> list[Claim]:
    D, M, C = "dfs", "memory-greedy", "commrl"
    miss = st.missing(D, M, C)
    if miss:
        return [_untestable("(all claims of the Results section)", f"the table lacks {', '.join(miss)}")]
    out = []
    t = {n: {k: st.m(n, k) for k in ("ticks_to_33", "ticks_to_66", "ticks_to_99")} for n in (D, M, C)}
    q = "DFS outperformed other approaches for one-third coverage"
    ok = t[D]["ticks_to_33"] < min(t[M]["ticks_to_33"], t[C]["ticks_to_33"])
    out.append(Claim(q, "mean ticks to 33%: "
                        "" + ", ".join(f"{n} {_t(t[n]['ticks_to_33'])}" for n in (D, M, C)),
                     _verdict(ok)))
    q = "DFS and our approach have comparable completion times for two-thirds coverage"
    a, b = t[D]["ticks_to_66"], t[C]["ticks_to_66"]
    rel = abs(a - b) / ((a + b) / 2)
    out.append(Claim(q, f"mean ticks to 66%: dfs {_t(a)}, commrl {_t(b)} ({100 * rel:.0f}% apart; "
                        f"comparable = within {100 * COMPARABLE:.0f}%)", _verdict(rel <= COMPARABLE)))
    for other, amount in ((C, 100), (M, 25)):
        q = ("DFS takes approx. 100 [...] more iterations than the proposed" if other == C else
             "DFS takes approx. [...] 25 more iterations than the [...] memory-greedy RL")
        d = t[D]["ticks_to_99"] - t[other]["ticks_to_99"]
        out.append(Claim(q + " (to 99%)", f"mean ticks to 99%: dfs {_t(t[D]['ticks_to_99'])}, {other} "
                                          f"{_t(t[other]['ticks_to_99'])}: dfs takes {d:+.1f}",
                         _verdict(_near(d, amount, rel=TOL_TICKS), d > 0)))
    q = "Standalone DFS works better for a few initial iterations for coverage"
    if st.curves:
        at = {n: (st.curve_mean_at(n, 10), st.curve_mean_at(n, 20)) for n in (D, M, C)}
        best = [max((D, M, C), key=lambda n: at[n][i]) for i in (0, 1)]
        out.append(Claim(q, "mean coverage at ticks 10 / 20: " + ", ".join(
            f"{n} {_pct(at[n][0])} / {_pct(at[n][1])}" for n in (D, M, C)),
            _verdict(best == [D, D], D in best)))
        q = ("after half of the maze coverage, the proposed approach can cover the region more rapidly "
             "than DFS")
        half = {}
        for n in (D, C):
            t50 = st.ticks_to(n, 0.5)
            t99 = [level(r, "ticks_to_99") for r in sorted(st.sel(n), key=lambda r: r["episode"])]
            half[n] = mean(b - a for a, b in zip(t50, t99))
        out.append(Claim(q, f"mean ticks from 50% to 99% coverage: dfs {_t(half[D])}, commrl {_t(half[C])}",
                         _verdict(half[C] < half[D])))
    else:
        out.append(_untestable(q, "needs curves.parquet"))
    q = "Overall, both approaches can cover 99% of the explorable region within 400 iterations for all mazes"
    parts, ok = [], True
    for n in (D, C):
        rs = st.sel(n)
        k = sum(r["ticks_to_99"] is not None and r["ticks_to_99"] <= 400 for r in rs)
        ok &= k == len(rs)
        parts.append(f"{n}: {k} of {len(rs)} episodes reach 99% by tick 400 (worst "
                     f"{max(level(r, 'ticks_to_99') for r in rs)})")
    out.append(Claim(q, "; ".join(parts), _verdict(ok)))
    c100 = {n: st.m(n, "coverage_at_100") for n in (D, M, C)}
    c400 = {n: st.m(n, "coverage_at_400") for n in (D, M, C)}
    o100 = {n: st.m(n, "overlap_at_100") for n in (D, M, C)}
    o400 = {n: st.m(n, "overlap_at_400") for n in (D, M, C)}
    q = ("DFS and memory-greedy RL approaches have better coverage percentages than the proposed approach "
         "initially at 100 iterations")
    ok = [c100[D] > c100[C], c100[M] > c100[C]]
    out.append(Claim(q, "mean coverage at 100: " + ", ".join(f"{n} {_pct(c100[n])}" for n in (D, M, C)),
                     _verdict(all(ok), any(ok))))
    q = "at 400 iterations, the proposed approach is approximately 10% better in coverage"
    d = [c400[C] - c400[D], c400[C] - c400[M]]
    out.append(Claim(q, "mean coverage at 400: " + ", ".join(f"{n} {_pct(c400[n])}" for n in (D, M, C))
                     + f"; commrl - dfs {_pp(d[0])}, commrl - memory-greedy {_pp(d[1])} "
                       f"(episodes end at 99%)",
                     _verdict(all(_near(100 * x, 10, abs_=TOL_PP) for x in d),
                              all(100 * x > FLAT_PP for x in d))))
    q = ("DFS has a higher overlap than the proposed approach at both iteration cycles, which is 3% and 20% "
         "for "
         "100 and 400 iterations")
    d100, d400 = o100[D] - o100[C], o400[D] - o400[C]
    exact = _near(100 * d100, 3, abs_=TOL_PP) and _near(100 * d400, 20, abs_=TOL_PP) and d100 > 0 and d400 > 0
    out.append(Claim(q, f"mean overlap at 100: dfs {_pct(o100[D])}, commrl {_pct(o100[C])} ({_pp(d100)}); "
                        f"at 400: dfs {_pct(o400[D])}, commrl {_pct(o400[C])} ({_pp(d400)})",
                     _verdict(exact, d100 > 0 and d400 > 0)))
    q = ("the memory-greedy RL approach balanced the charts by providing a faster coverage rate but at a "
         "loss of "
         "map overlap ratio")
    ok = [c100[M] > c100[C], o400[M] > o400[C]]
    out.append(Claim(q, f"memory-greedy vs commrl: coverage at 100 {_pct(c100[M])} vs {_pct(c100[C])}, "
                        f"overlap at "
                        f"400 {_pct(o400[M])} vs {_pct(o400[C])}", _verdict(all(ok), any(ok))))
    q = ("(Conclusion) shorter maze coverage times, offering 20% and 10% improvements than the Depth First "
         "Search "
         "and memory-greedy RL approaches")
    imp = [(t[n]["ticks_to_99"] - t[C]["ticks_to_99"]) / t[n]["ticks_to_99"] for n in (D, M)]
    out.append(Claim(q, f"commrl's mean ticks to 99% is {100 * imp[0]:.0f}% below dfs, {100 * imp[1]:.0f}% "
                        f"below "
                        f"memory-greedy", _verdict(_near(100 * imp[0], 20, abs_=TOL_PP)
                                                    and _near(100 * imp[1], 10, abs_=TOL_PP),
                                                    imp[0] > 0 and imp[1] > 0)))
    q = "(Conclusion) lower overall map overlap percentage"
    ov = {n: st.m(n, "overlap") for n in (D, M, C)}
    out.append(Claim(q, "mean final overlap: " + ", ".join(f"{n} {_pct(ov[n])}" for n in (D, M, C)),
                     _verdict(ov[C] < min(ov[D], ov[M]), ov[C] < max(ov[D], ov[M]))))
    return out


def ablation_claims(st: Stats, param: str) -> list[Claim]:
    D, M, C = "dfs", "memory-greedy", "commrl"
    miss = st.missing(D, M, C)
    values = sorted({r[param] for r in st.rows})
    if miss:
        return [_untestable("(all claims of this ablation)", f"the table lacks {', '.join(miss)}")]
    if len(values) < 2:
        return [_untestable("(all claims of this ablation)", f"the table has one {param} level only")]
    # The weak end: loss 10% (the grid's highest), range 500 (the lowest).
    good, bad = (values[0], values[-1]) if param == "loss" else (values[-1], values[0])
    fmt = (lambda v: f"{100 * v:g}%") if param == "loss" else (lambda v: f"{v:g} px")
    g, b = {param: good}, {param: bad}
    t_good = {n: st.m(n, "ticks_to_99", **g) for n in (D, M, C)}
    t_bad = {n: st.m(n, "ticks_to_99", **b) for n in (D, M, C)}
    delta = {n: t_bad[n] - t_good[n] for n in (D, M, C)}
    nev = {n: never(st.sel(n, **b)) for n in (D, M, C)}
    impact = (f"mean ticks to 99% from {param} {fmt(good)} to {fmt(bad)}: "
              + ", ".join(f"{n} {_t(t_good[n])} -> {_t(t_bad[n])} ({delta[n]:+.1f})" for n in (D, M, C)))
    out = []
    if param == "range":
        q = "our approach has the most negligible impact of weak communication for coverage time"
        out.append(Claim(q, impact, _verdict(abs(delta[C]) <= min(abs(delta[D]), abs(delta[M])))))
        q = "reduced range drastically affects the memory-greedy RL approach, and DFS moderately"
        # Two parts: memory-greedy hit hardest (and by more than TOL_TICKS of its own time), DFS less but hit.
        ok = [delta[M] >= max(delta.values()) and delta[M] > TOL_TICKS * t_good[M], 0 < delta[D] < delta[M]]
        out.append(Claim(q, "increase in mean ticks to 99%: "
                            "" + ", ".join(f"{n} {delta[n]:+.1f}" for n in (D, M, C))
                         + f"; never reaching 99% at {fmt(bad)}: "
                           f"" + ", ".join(f"{n} {nev[n]}" for n in (D, M, C)),
                         _verdict(all(ok), any(ok))))
    else:
        q = "the proposed strategy has the most negligible influence on packet loss for coverage time"
        out.append(Claim(q, impact, _verdict(abs(delta[C]) <= min(abs(delta[D]), abs(delta[M])))))
        q = ("a higher packet loss of 10% significantly impacts the DFS technique and requires 300 more "
             "iterations to cover the labyrinth space")
        out.append(Claim(q, f"dfs: {_t(t_good[D])} -> {_t(t_bad[D])} ticks to 99% ({delta[D]:+.1f}); at "
                            f"{fmt(bad)} dfs - commrl = {t_bad[D] - t_bad[C]:+.1f}",
                         _verdict(_near(delta[D], 300, rel=TOL_TICKS),
                                  delta[D] > 0 and delta[D] >= max(delta.values()))))
        q = ("The memory-greedy RL had a minor impact on packet loss on the maze coverage time, but it "
             "could still "
             "cover the entire area in 753 iterations")
        ok = [abs(delta[M]) < abs(delta[D]), _near(t_bad[M], 753, rel=TOL_TICKS)]
        out.append(Claim(q, f"memory-greedy: {_t(t_good[M])} -> {_t(t_bad[M])} ticks to 99% "
                            f"({delta[M]:+.1f}; "
                            f"dfs {delta[D]:+.1f}); {nev[M]} of {len(st.sel(M, **b))} never reach 99% at "
                            f"{fmt(bad)}",
                         _verdict(all(ok), any(ok))))
    # Coverage and overlap claims, under two readings of "average coverage / overlap": the episode's final
    # value (primary) and the value averaged over ticks 0..max_ticks (coverage_avg, overlap_avg).
    readings = (("final", ""), ("time-averaged", "_avg"))

    def both(make) -> Claim:
        res = [make(suffix) for _, suffix in readings]
        quote = res[0][0]
        ours = "; ".join(f"{name}: {text}" for (name, _), (_, text, _) in zip(readings, res)
                         if not (name == "time-averaged" and text is None))
        verdict = res[0][2]
        if res[1][1] is not None and res[1][2] != verdict:
            verdict += f" (time-averaged reading: {res[1][2]})"
        return Claim(quote, ours, verdict)

    def has(suffix: str) -> bool:
        return all(r.get("coverage" + suffix) is not None for r in st.rows)

    def cov(n: str, suffix: str, **cond) -> float:
        return st.m(n, "coverage" + suffix, **cond)

    def c_decrease(sfx):
        q = ("The coverage percentage reduces with the reduction in range for all "
             "approaches" if param == "range"
             else "each technique's average coverage percentage decreases as the packet loss percentage "
                  "rises")
        if not has(sfx):
            return q, None, UNTESTABLE
        ok = [100 * (cov(n, sfx, **g) - cov(n, sfx, **b)) > FLAT_PP for n in (D, M, C)]
        text = (f"mean coverage at {fmt(good)} -> {fmt(bad)}: "
                + ", ".join(f"{n} {_pct(cov(n, sfx, **g))} -> {_pct(cov(n, sfx, **b))}" for n in (D, M, C)))
        return q, text, _verdict(all(ok), any(ok))

    out.append(both(c_decrease))

    def c_level(q, n, target, larger_than=None):
        def make(sfx):
            if not has(sfx):
                return q, None, UNTESTABLE
            v = cov(n, sfx, **b)
            ok = [_near(100 * v, target, abs_=TOL_PP)]
            text = f"{n} at {fmt(bad)}: {_pct(v)}"
            if larger_than:
                w = cov(larger_than, sfx, **b)
                ok.append(v > w)
                text += f", {larger_than} {_pct(w)}"
            return q, text, _verdict(all(ok), any(ok))
        return make

    def c_max(q, target=None):
        def make(sfx):
            if not has(sfx):
                return q, None, UNTESTABLE
            v = {n: cov(n, sfx, **b) for n in (D, M, C)}
            ok = [v[C] >= max(v[D], v[M])] + ([_near(100 * v[C], target, abs_=TOL_PP)] if target else [])
            text = f"at {fmt(bad)}: " + ", ".join(f"{n} {_pct(v[n])}" for n in (D, M, C))
            return q, text, _verdict(all(ok), any(ok))
        return make

    if param == "range":
        out.append(both(c_level("DFS only able to cover 82% of the overall maze with the 500 range", D, 82)))
        out.append(both(c_level("memory-greedy RL covers a slightly larger area of 87% maze than "
                                "DFS", M, 87, D)))
        out.append(both(c_max("The proposed approach [...] can cover the maximum region even with a range "
                              "of 500 "
                              "units")))
    else:
        q = ("With a 10% packet loss, memory-greedy RL covers 83% of the entire maze, whereas DFS covers a "
             "slightly "
             "larger area")

        def c_mg(sfx):
            if not has(sfx):
                return q, None, UNTESTABLE
            vm, vd = cov(M, sfx, **b), cov(D, sfx, **b)
            ok = [_near(100 * vm, 83, abs_=TOL_PP), vd > vm]
            return q, f"at {fmt(bad)}: memory-greedy {_pct(vm)}, dfs {_pct(vd)}", _verdict(all(ok), any(ok))

        out.append(both(c_mg))
        out.append(both(c_max("The proposed method can cover the maximum region (92%) even with a 10 percent "
                              "packet loss", 92)))

    def c_overlap(sfx):
        q = ("robots in the proposed strategy intentionally avoid already explored regions [...] resulting "
             "in less "
             "overlap than other strategies")
        if not has(sfx):
            return q, None, UNTESTABLE
        key = "overlap" + sfx
        lowest = [v for v in values if st.m(C, key, **{param: v}) < min(st.m(D, key, **{param: v}),
                                                                       st.m(M, key, **{param: v}))]
        ov = {n: st.m(n, key) for n in (D, M, C)}
        return q, ("mean overlap over the grid: " + ", ".join(f"{n} {_pct(ov[n])}" for n in (D, M, C))
                   + f", commrl lowest at {len(lowest)} of {len(values)} {param} levels"), \
            _verdict(len(lowest) == len(values), bool(lowest))

    out.append(both(c_overlap))
    if param == "range":
        def c_dfs_overlap(sfx):
            q = ("DFS has high overlap during overall coverage and almost re-explored three-quarters of the "
                 "whole "
                 "maze in the slightest communication range")
            if not has(sfx):
                return q, None, UNTESTABLE
            ob = st.m(D, "overlap" + sfx, **b)
            return q, f"dfs overlap at {fmt(bad)}: {_pct(ob)}", _verdict(_near(100 * ob, 75, abs_=TOL_PP))

        out.append(both(c_dfs_overlap))
    return out


# ---------------------------------------------------------------------------------------------------- report

def numbers_table(rows: list[dict], param: str | None) -> list[str]:
    strategies = ordered(r["strategy"] for r in rows)
    values = sorted({r[param] for r in rows}) if param else [None]
    head = ["strategy"] + ([param] if param else []) + [
        "n", "t33", "t66", "t99 mean", "t99 median "
                                       "[IQR]", "not 99%", "coverage", "overlap", "cov avg", "ovl avg",
        "cov@100", "cov@400", "ovl@100", "ovl@400", "dropped", "bytes/robot/tick"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for sid in strategies:
        for v in values:
            rs = [r for r in rows if r["strategy"] == sid and (param is None or r[param] == v)]
            if not rs:
                continue
            t99 = [level(r, "ticks_to_99") for r in rs]
            q1, q3 = iqr(t99)
            robot_ticks = sum(r["ticks"] * r["robots"] for r in rs)
            cells = [sid + (" (extra)" if is_extra(sid) else "")]
            if param:
                cells.append(f"{100 * v:g}%" if param == "loss" else f"{v:g}")
            cells += [str(len(rs)), _t(mean(level(r, "ticks_to_33") for r in rs)),
                      _t(mean(level(r, "ticks_to_66") for r in rs)), _t(mean(t99)),
                      f"{np.median(t99):.0f} [{q1:.0f}, {q3:.0f}]", str(never(rs))]
            cells += [_pct(mean(r[k] for r in rs)) if all(r[k] is not None for r in rs) else "-"
                      for k in ("coverage", "overlap", "coverage_avg", "overlap_avg", "coverage_at_100",
                                "coverage_at_400", "overlap_at_100", "overlap_at_400")]
            sent = sum(r["msgs_sent"] or 0 for r in rs)
            dropped = sum((r["msgs_dropped_loss"] or 0) + (r["msgs_dropped_range"] or 0) for r in rs)
            cells.append(_pct(dropped / sent) if sent else "-")
            bpt = sum(r["bytes_tx"] or 0 for r in rs) / max(1, robot_ticks)
            cells.append(f"{bpt:.2f}")
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def timing_lines(rows: list[dict], meta: dict | None) -> list[str]:
    eps = [r["episode_s"] for r in rows if r["episode_s"] is not None]
    walls = [r["wall_s"] for r in rows if r["wall_s"] is not None and r["episode_s"] is not None]
    lines = []
    if eps:
        over = mean(e - w for e, w in zip(eps, walls))
        lines.append(f"- Per episode (timing columns `episode_s`, `wall_s`): {mean(eps):.2f} s on average "
                     f"from "
                     f"process start to exit, of which the tick loop (`wall_s`, tick 0 to the end) "
                     f"{mean(walls):.2f} s and start-up, join and shutdown of the "
                     f"{rows[0]['robots'] + 2} processes {over:.2f} s; {sum(eps) / 60:.1f} episode-minutes "
                     f"in all.")
    groups = []
    if meta:
        if meta.get("runs"):
            groups.append(("", meta["runs"]))
        for sh in meta.get("shards", []):
            if sh.get("runs"):
                groups.append((f"shard {sh.get('shard')} ({sh.get('dir')}): ", sh["runs"]))
    total_ran = total_wall = 0.0
    for prefix, runs in groups:
        ran = sum(r["ran"] for r in runs)
        wall = sum(r["wall_s"] for r in runs)
        total_ran, total_wall = total_ran + ran, total_wall + wall
        jobs = sorted({r["jobs"] for r in runs})
        loads = [r["load_before"][0] for r in runs if r.get("load_before") and r["ran"]]
        rate = f", {60 * ran / wall:.1f} episodes/min" if ran and wall else ""
        load = f"; 1-min load average {min(loads):.1f}-{max(loads):.1f} at the start" if loads else ""
        lines.append(f"- {prefix}{len(runs)} invocation{'s' if len(runs) != 1 else ''} (first "
                     f"{runs[0].get('started', '?')}) ran {ran} episodes in {fmt_duration(wall)} with --jobs "
                     f"{'/'.join(map(str, jobs))} on {runs[-1].get('cpus', '?')} CPUs{rate}{load}.")
    if len(groups) > 1 and total_ran and total_wall:
        lines.append(f"- All shards: {int(total_ran)} episodes in {fmt_duration(total_wall)} of sweep time, "
                     f"{60 * total_ran / total_wall:.1f} episodes/min.")
    return lines


def render_report(rows: list[dict], curves: list[dict] | None, meta: dict | None, figures: list[Path]) -> str:
    sweep = rows[0]["sweep"]
    plan = (meta or {}).get("plan") or {}
    st = Stats(rows, curves)
    param = sweep if sweep in ("loss", "range") else None
    strategies = ordered(r["strategy"] for r in rows)
    mazes = sorted({r["maze"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    lines = [f"# {SWEEP_TITLES[sweep]}: our numbers against the paper", ""]
    if meta and meta.get("command"):
        lines += [f"Sweep command: `{meta['command']}`" + (" (merged from "
                                                           "shards)" if meta.get("shards") else ""), ""]
    lines += ["Regenerate figures and this report: `python -m experiments.report --table TABLE` "
              "(`table.parquet` or `table.csv`).", ""]
    expected = (meta or {}).get("episodes")
    lines += ["## Setup", "",
              f"- {len(rows)} episodes: {len(mazes)} mazes x {len(strategies)} strategies"
              + (f" x {len({r[param] for r in rows})} {param} levels" if param else "")
              + f" x {len(seeds)} seed{'s' if len(seeds) != 1 else ''} ({', '.join(map(str, seeds))}); "
              f"{rows[0]['robots']} robots at the corners; max {rows[0]['max_ticks']} ticks; an episode "
              f"ends at "
              f"99% coverage of the reachable cells.",
              "- Every episode is a real multi-process run (`swarm.launch.run`: world, netem and one "
              "process per "
              "robot, over Zenoh, lockstep clock, `paper` radio profile) into `episodes/<episode key>/` "
              "with its "
              "config.json, metrics.csv, trajectories.csv, summary.json and logs; "
              + ("with" if plan.get("record") else "without") + " the Rerun recording (`record="
              + ("True" if plan.get("record") else "False") + "`; `--record` turns it on).",
              ]
    if expected is not None and expected != len(rows):
        lines.append(f"- **Incomplete:** {len(rows)} of the grid's {expected} episodes are in this table.")
    conds = sorted({(r["loss"], r["range"]) for r in rows})
    if sweep == "loss":
        losses = ", ".join(f"{100 * v:g}%" for v in sorted({r["loss"] for r in rows}))
        ranges = ", ".join(f"{v:g}" for v in sorted({r["range"] for r in rows}))
        lines.append(f"- Loss levels {losses} (per receiver, per packet) at range {ranges} px.")
    elif sweep == "range":
        ranges = ", ".join(f"{v:g}" for v in sorted({r["range"] for r in rows}))
        losses = ", ".join(f"{100 * v:g}%" for v in sorted({r["loss"] for r in rows}))
        lines.append(f"- Ranges {ranges} px (CORE canvas pixels; cells are 72 x 48 px) at loss {losses}. "
                     f"The paper states no loss for "
                     f"this ablation; our default is 0, the error of the reference CORE scenario (maze.xml) "
                     f"and "
                     f"CORE's default.")
    else:
        lines.append("- Radio: " + "; ".join(f"loss {100 * lo:g}%, range {rg:g} px" for lo, rg in conds)
                     + ". The paper states no loss for its main results; our default is 0, the error of the "
                       "reference CORE scenario (maze.xml) and CORE's default.")
    extra = [s for s in strategies if is_extra(s)]
    lines.append(f"- Strategies: {', '.join(strategies)}."
                 + (f" {', '.join(extra)} is an extra baseline the paper does not compare with (dashed / "
                    f"hatched in "
                    f"the figures, '(extra)' in the tables); no paper claim is about it." if extra else ""))
    lines += ["- How to read: the paper's numbers are averages over its 17 mazes (one run each, CORE). Ours "
              "are "
              "means over mazes and seeds; a level never reached counts as max_ticks (and is counted). "
              "The paper does not say what its \"average coverage / overlap percentage\" averages over: we "
              "read "
              "it first as each episode's final value (at 99% coverage or max_ticks), then as the value "
              "averaged "
              "over ticks 0..max_ticks (`coverage_avg`, `overlap_avg`), and give the second verdict where it "
              "differs. Some claims are testable in direction only.",
              f"- Verdicts: *holds* = direction and (where the paper gives a number) magnitude agree, with "
              f"tolerances {100 * TOL_TICKS:.0f}% for tick differences, {TOL_PP:g} percentage points (pp) "
              f"for "
              f"percentages, {100 * COMPARABLE:.0f}% for \"comparable\", more than {FLAT_PP:g} pp for "
              f"\"decreases\"; *partly holds* = the direction (or one of two parts) agrees; *does not hold* "
              f"= "
              f"neither.", ""]
    section = ("Results" if sweep == "coverage" else "Ablation studies on communication efficiency: "
               + ("Packet Loss" if sweep == "loss" else "Communication Range"))
    claims = coverage_claims(st) if sweep == "coverage" else ablation_claims(st, sweep)
    counts = {v: sum(c.verdict.split(" (")[0] == v for c in claims) for v in (HOLDS, PARTLY, NOT, UNTESTABLE)}
    lines += [f"## Claims of the paper's \"{section}\"", "",
              f"{counts[HOLDS]} hold, {counts[PARTLY]} partly hold, {counts[NOT]} do not hold"
              + (f", {counts[UNTESTABLE]} not testable" if counts[UNTESTABLE] else "") + ".", "",
              "| # | the paper says | our numbers | verdict |", "|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        head, _, rest = c.verdict.partition(" (")
        v = (f"**{head}**" if head in (HOLDS, NOT) else head) + (f" ({rest}" if rest else "")
        lines.append(f"| {i} | \"{c.quote}\" | {c.ours} | {v} |")
    lines += ["", "## Numbers", "",
              "Means over mazes and seeds. `tNN` = ticks to NN% coverage (never reached = max_ticks); "
              "`not 99%` = episodes that never reached 99%; coverage / overlap = final values; `cov avg` / "
              "`ovl avg` = averaged over ticks 0..max_ticks (final state carried past the end); "
              "`cov@`/`ovl@` at "
              "100 and 400 ticks; dropped = (message, receiver) pairs lost to range or loss / all pairs; "
              "bytes/robot/tick = payload bytes put on the air / (ticks x robots).", ""]
    lines += numbers_table(rows, param)
    lines += ["", "## Figures", ""]
    for f in figures:
        lines += [f"![{f.stem}](figures/{f.name})", ""]
    tl = timing_lines(rows, meta)
    if tl:
        lines += ["## Run time", ""] + tl + [""]
    return "\n".join(lines)


def build_report(rows: list[dict], curves: list[dict] | None, out: Path, meta: dict | None) -> Path:
    """Figures into ``out``/figures and ``out``/report.md; returns the report's path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.md"
    if not rows:
        path.write_text("# No finished episodes\n\nThe table is empty: nothing to report.\n")
        return path
    sweeps = {r["sweep"] for r in rows}
    if len(sweeps) != 1:
        raise ValueError(f"the table mixes sweeps {', '.join(sorted(sweeps))}")
    figures = make_figures(rows, curves, out / "figures")
    path.write_text(render_report(rows, curves, meta, figures) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.report", description=__doc__.strip().splitlines()[0])
    p.add_argument("--table", required=True, help="table.parquet or table.csv of a sweep or merge")
    p.add_argument("--out", default=None, help="where figures/ and report.md go (default: beside the table)")
    args = p.parse_args(argv)
    table = Path(args.table)
    if not table.is_file():
        p.error(f"--table: {table} is not a file")
    try:
        rows = read_table(table)
    except Exception as e:  # noqa: BLE001 - any unreadable table is a usage error here
        p.error(f"--table: cannot read {table}: {' '.join(str(e).split())}")
    sweeps = {r["sweep"] for r in rows}
    if len(sweeps) > 1 or not sweeps <= set(FIGURES):
        p.error(f"--table: {table} has sweep values {sorted(sweeps)}; expected one of {sorted(FIGURES)}")
    try:
        curves = read_curves(table.with_name("curves.parquet"))
    except Exception:  # noqa: BLE001 - curves are optional
        curves = None
    meta = read_json(table.with_name("sweep.json"))
    out = Path(args.out) if args.out else table.parent
    path = build_report(rows, curves, out, meta)
    print(f"wrote {path} and {out / 'figures'}/ from {len(rows)} episodes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
