"""``report.md`` and the figures of a sweep, from its table: our numbers, with confidence intervals, beside
each claim of the paper.

    python -m experiments.report --table runs/loss_sweep/table.parquet        # or table.csv
    python -m experiments.report --table runs/coverage/table.parquet --out somewhere/ --ci bootstrap
    python -m experiments.report --table runs/coverage/table.parquet --mazes eval --out runs/coverage/eval

The parts: experiments/claims.py (the paper's claims as data, claims.toml, and ``judge``),
experiments/stats.py (intervals and paired tests), experiments/figures.py (the figures); this module
assembles them. Which claims and figures depends on the table's ``sweep`` column (``coverage``: the paper's
"Results" and Conclusion; ``loss`` / ``range``: its "Ablation studies on communication efficiency"; those
three: the communication cost; ``team``, the team-size sweep: no claims, as the paper makes none about team
size, but its numbers per maze size, strategy and team size). ``curves.parquet`` beside the table feeds the
per-tick panels and two claims; ``sweep.json`` the header (command, engine) and the run time.
"""

from __future__ import annotations

import sys
from pathlib import Path

from experiments.claims import (
    METRICS,
    Frame,
    claims_for,
    horizon_of,
    is_extra,
    judge_all,
    ordered,
)
from experiments.episodes import read_json
from experiments.execute import fmt_duration
from experiments.figures import FIGURES, make_figures, side
from experiments.grids import SWEEP_TITLES
from experiments.stats import (
    DEFAULT_METHOD,
    MAZES_FIXED,
    METHOD_NAMES,
    METHODS,
    censored_times,
    estimate,
    paired,
)
from experiments.optimum.gap import GAP_NOTE, gap_table
from experiments.optimum.gap import per_maze_table as gap_per_maze_table
from experiments.optimum.plans import add_plans_flag
from experiments.tables import read_curves, read_table
from experiments.verdicts import DIRECTION_ONLY, HOLDS, INCONCLUSIVE, NOT, PARTLY, UNTESTABLE
from swarm.flag_types import Parser, add_list
from world.mazesets import expand

SECTIONS = {"coverage": "Results (and the Conclusion's summary)",
            "loss": "Ablation studies on communication efficiency: Packet Loss",
            "range": "Ablation studies on communication efficiency: Communication Range"}
TIME_COLUMNS = ("t33", "t66", "t99")
MAP_COLUMNS = ("coverage", "overlap", "coverage_avg", "overlap_avg", "coverage_at_100", "coverage_at_400",
               "overlap_at_100", "overlap_at_400")
COMM_COLUMNS = ("bytes_per_robot_tick", "msgs_per_robot_tick", "bytes_to_99", "msgs_to_99", "dropped_pct")
PAIRED_METRICS = ("t99", "overlap", "coverage")  # bytes to 99%: in the Communication section
SHORT = {"t33": "t33", "t66": "t66", "t99": "t99", "coverage": "coverage", "overlap": "overlap",
         "coverage_avg": "cov avg", "overlap_avg": "ovl avg", "coverage_at_100": "cov@100",
         "coverage_at_400": "cov@400", "overlap_at_100": "ovl@100", "overlap_at_400": "ovl@400",
         "bytes_per_robot_tick": "bytes/robot/tick", "msgs_per_robot_tick": "msgs/robot/tick",
         "bytes_to_99": "bytes to 99%", "msgs_to_99": "msgs to 99%", "dropped_pct": "dropped %"}


# -------------------------------------------------------------------------------------------------- helpers

def n_cell(rows: list[dict]) -> str:
    """``17x10`` (mazes x seeds) when every maze has every seed, else ``n=168 (17x10)``."""
    mazes, seeds = len({r["maze_id"] for r in rows}), len({r["seed"] for r in rows})
    pairs = len({(r["maze_id"], r["seed"]) for r in rows})
    return f"{mazes}x{seeds}" if pairs == mazes * seeds == len(rows) else f"n={len(rows)} ({mazes}x{seeds})"


def groups(frame: Frame, rows: list[dict]) -> list[tuple[str, float | None, str | None, list[dict]]]:
    """(strategy, level, horizon, rows) for each cell of the numbers tables, in order."""
    mixed = len(frame.horizons) > 1
    out = []
    for sid in ordered(r["strategy"] for r in rows):
        for v in frame.levels() or [None]:
            for h in (frame.horizons if mixed else [None]):
                rs = [r for r in rows if r["strategy"] == sid and (v is None or r[frame.param] == v)
                      and (h is None or horizon_of(r) == h)]
                if rs:
                    out.append((sid, v, h, rs))
    return out


RAW_TIMES = {"t33": "ticks_to_33", "t66": "ticks_to_66", "t99": "ticks_to_99"}


def time_cell(frame: Frame, rows: list[dict], metric: str) -> str:
    """A time to a coverage level, censored at the horizon: restricted mean [CI], Kaplan-Meier median, and how
    many never reached it."""
    horizon = max(r["max_ticks"] for r in rows)
    c = censored_times([r.get(RAW_TIMES[metric]) for r in rows], horizon, [r["maze_id"] for r in rows],
                       frame.ci)
    return f"{c.rmst.fmt(METRICS[metric].digits)}; med {c.fmt_median()}" + (f"; {c.never} never" if c.never
                                                                             else "")


def metric_cell(frame: Frame, rows: list[dict], metric: str) -> str:
    m = METRICS[metric]
    if frame.missing(metric):
        return "n/s"
    if metric in RAW_TIMES:
        return time_cell(frame, rows, metric)
    vals = [(m.value(r), r["maze_id"]) for r in rows]
    vals = [(v, s) for v, s in vals if v is not None]
    if not vals:
        return "-"
    e = estimate([v for v, _ in vals], [s for _, s in vals], frame.ci)
    return e.fmt(m.digits) + (f" (n={len(vals)})" if len(vals) != len(rows) else "")


def table(frame: Frame, rows: list[dict], metrics: tuple[str, ...], extra=None) -> list[str]:
    """A markdown table: one row per strategy (and level, horizon), one column per metric, mean [95% CI]."""
    mixed = len(frame.horizons) > 1
    head = ["strategy"] + ([frame.param] if frame.param else []) + (["horizon"] if mixed else []) + ["n"]
    head += [SHORT[m] for m in metrics] + ([extra[0]] if extra else [])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for sid, v, h, rs in groups(frame, rows):
        cells = [sid + (" (extra)" if is_extra(sid) else "")]
        if frame.param:
            cells.append(frame.level_text(v).split(" ", 1)[1])
        if mixed:
            cells.append(h)
        cells.append(n_cell(rs))
        cells += [metric_cell(frame, rs, m) for m in metrics]
        if extra:
            cells.append(extra[1](rs))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def paired_table(frame: Frame, rows: list[dict], metric: str) -> list[str]:
    """Each other strategy minus the proposed method (commrl), on the same mazes and seeds, per level."""
    ref = frame.ids["commrl"]
    m = METRICS[metric]
    others = [s for s in ordered(r["strategy"] for r in rows) if s != ref]
    if ref is None or not others or frame.missing(metric):
        return []
    head = ([frame.param] if frame.param else []) + [f"{s} - {ref}" for s in others]
    lines = [f"**{m.label}**: mean difference [95% CI], Wilcoxon signed-rank p, n pairs (maze x seed)", "",
             "| " + " | ".join(head or ["-"]) + " |", "|" + "---|" * max(1, len(head))]
    for v in frame.levels() or [None]:
        at = [r for r in rows if v is None or r[frame.param] == v]
        cells = [frame.level_text(v).split(" ", 1)[1]] if frame.param else []
        ra = {(r["maze_id"], r["seed"]): m.value(r) for r in at if r["strategy"] == ref}
        for s in others:
            rb = {(r["maze_id"], r["seed"]): m.value(r) for r in at if r["strategy"] == s}
            keys = sorted(k for k in set(ra) & set(rb) if ra[k] is not None and rb[k] is not None)
            if not keys:
                cells.append("-")
                continue
            p = paired([rb[k] for k in keys], [ra[k] for k in keys], [k[0] for k in keys], frame.ci)
            cells.append(f"{p.diff.fmt(m.digits, signed=True)}, {p.fmt_p()}, n={p.n}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def per_maze_table(frame: Frame, rows: list[dict]) -> list[str]:
    """Ticks to 99% per maze and strategy: restricted mean over seeds [95% CI] (t over the seeds: one maze, so
    mazes fixed by construction) and how many never reached it (censored)."""
    strategies = ordered(r["strategy"] for r in rows)
    m = METRICS["t99"]
    lines = ["| maze | " + " | ".join(strategies) + " |", "|---|" + "---|" * len(strategies)]
    for maze in sorted({r["maze"] for r in rows}):
        cells = [maze]
        for s in strategies:
            rs = [r for r in rows if r["maze"] == maze and r["strategy"] == s]
            e = estimate([m.value(r) for r in rs], None, "t")
            never = sum(r.get("ticks_to_99") is None for r in rs)
            cells.append(e.fmt(1) + (f" ({never} never)" if never else "") if rs else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


# ----------------------------------------------------------------------------------------------- sections

#: How the runtime's processes served the episodes (sweep.json's ``fresh_processes``): header, setup words.
PROCESSES = {
    False: ("persistent swarms: each worker's world, netem and robot processes started once per team size "
            "and reused for every episode",
            "played by a persistent swarm (`swarm.launch.Swarm`: each worker's processes started once per "
            "team size and reused for every episode; their logs in `swarm-logs/`)"),
    True: ("fresh processes: new world, netem and robot processes for every episode (`--fresh-processes`)",
           "each with new processes (`swarm.launch.run`, `--fresh-processes`; their logs in the episode's "
           "`logs/`)"),
    "mixed": ("persistent swarms in some shards, fresh processes in others (sweep.json's `shards`)",
              "played by persistent swarms in some shards and with new processes for every episode in "
              "others"),
}


def engine_lines(meta: dict | None) -> tuple[str, str]:
    """(header line, setup sentence) for ``meta["engine"]`` (and, for the runtime,
    ``meta["fresh_processes"]``: persistent swarms or fresh processes; absent in a sweep.json from before it
    was recorded)."""
    engine = (meta or {}).get("engine")
    plan = (meta or {}).get("plan") or {}
    rec = ("with" if plan.get("record") else "without") + " the Rerun recording (`record=" \
        + ("True" if plan.get("record") else "False") + "`; `--record` turns it on)"
    how = PROCESSES.get((meta or {}).get("fresh_processes"))
    played = how[1] if how else ("persistent swarms or fresh processes: not recorded in this sweep.json, "
                                 "from before it was")
    runtime = ("Every episode is a real multi-process run (world, netem and one process per robot, over "
               f"Zenoh, lockstep clock, `paper` radio profile), {played}, into `episodes/<episode key>/` "
               f"with its config.json, metrics.csv, trajectories.csv and summary.json; {rec}.")
    if engine is None:
        return ("Engine: not recorded in sweep.json (sweeps before the engine option ran the multi-process "
                "runtime)", runtime)
    if engine == "runtime":
        return ("Engine: `runtime` (the multi-process runtime over Zenoh)"
                + (f". Processes: {how[0]}" if how else ""), runtime)
    if engine == "sim":
        return ("Engine: `sim` (the in-process simulator)",
                "Every episode ran in the in-process simulator (`swarm.sim`), which runs the same pure cores "
                "as the multi-process runtime and equals it bit for bit (tests/test_runtime.py).")
    if str(engine).startswith("dask"):
        return (f"Engine: `{engine}` (episodes distributed by Dask)",
                f"Episodes were distributed by Dask (`{engine}`, see sweep.json); each runs the same pure "
                "cores as the multi-process runtime.")
    return f"Engine: `{engine}`", f"Engine `{engine}` (see sweep.json)."


def robots_text(rows: list[dict]) -> str:
    """``4 robots at the corners`` (or the team sizes, and the team when there is one)."""
    sizes = sorted({r["robots"] for r in rows})
    teams = sorted({r["team"] for r in rows if r.get("team")})
    text = f"{', '.join(map(str, sizes))} robots"
    if teams:
        return text + f", team {', '.join(f'`{t}`' for t in teams)} (`--team`, docs/teams.md)"
    return text + (" at the corners" if max(sizes) <= 4 else
                   " at the corners, then at farthest points (swarm.grid.start_cells)")


def setup_lines(frame: Frame, rows: list[dict], meta: dict | None, complete_check: bool = True) -> list[str]:
    sweep, param = frame.sweep, frame.param
    strategies = ordered(r["strategy"] for r in rows)
    mazes, seeds = sorted({r["maze"] for r in rows}), sorted({r["seed"] for r in rows})
    horizons = frame.horizons
    seed_text = ", ".join(map(str, seeds)) if len(seeds) <= 12 else f"{seeds[0]}..{seeds[-1]}"
    ends = {"coverage": "an episode ends at 99% coverage of the reachable cells (or at max_ticks)",
            "fixed": "every episode runs all max_ticks ticks (fixed horizon)"}
    def n_of(k: int, word: str) -> str:
        return f"{k} {word}" if k == 1 else f"{k} {word[:-1]}ies" if word.endswith("y") else f"{k} {word}s"

    lines = [f"- {len(rows)} episodes: {n_of(len(mazes), 'maze')} x {n_of(len(strategies), 'strategy')}"
             + (f" x {n_of(len(frame.levels()), param + ' level')}" if param else "")
             + f" x {n_of(len(seeds), 'seed')} ({seed_text}); {robots_text(rows)}; max "
             f"{rows[0]['max_ticks']} ticks; "
             + "; ".join(f"{ends[h]}" + (f" ({sum(horizon_of(r) == h for r in rows)} episodes)"
                                         if len(horizons) > 1 else "") for h in horizons) + ".",
             "- " + engine_lines(meta)[1]]
    expected = (meta or {}).get("episodes")
    if complete_check and expected is not None and expected != len(rows):
        lines.append(f"- **Incomplete:** {len(rows)} of the grid's {expected} episodes are in this table.")
    if sweep == "loss":
        lines.append(f"- Loss levels {', '.join(frame.level_text(v)[5:] for v in frame.levels())} (per "
                     f"receiver, per packet) at range "
                     f"{', '.join(f'{v:g}' for v in sorted({r['range'] for r in rows}))} px.")
    elif sweep == "range":
        losses = ", ".join(f"{100 * v:g}%" for v in sorted({r["loss"] for r in rows}))
        lines.append(f"- Ranges {', '.join(f'{v:g}' for v in frame.levels())} px (CORE canvas pixels; cells "
                     f"are 72 x 48 px) at loss {losses}. The paper states no loss for this ablation; our "
                     f"default is 0, the error of the reference CORE scenario (maze.xml) and CORE's default.")
    else:
        conds = sorted({(r["loss"], r["range"]) for r in rows})
        lines.append("- Radio: " + "; ".join(f"loss {100 * lo:g}%, range {rg:g} px" for lo, rg in conds)
                     + ". The paper states no loss for its main results; our default is 0, the error of the "
                       "reference CORE scenario (maze.xml) and CORE's default.")
    extra = [s for s in strategies if is_extra(s)]
    lines.append(f"- Strategies: {', '.join(strategies)}."
                 + (f" {', '.join(extra)}: not the paper's strategies (an extra baseline or a variant with "
                    f"non-default parameters; dashed or dotted in the figures, '(extra)' in the tables); no "
                    f"claim is about them." if extra else ""))
    if "fixed" not in horizons:
        lines.append("- Claims about coverage at 100 or 400 iterations and coverage falling with loss or "
                     "range need episodes that run to the horizon: they are *not testable with this table: "
                     "rerun with --fixed-horizon*.")
    return lines


def method_lines(frame: Frame) -> list[str]:
    how = (
        "- How to read: the paper's numbers are averages over its 17 mazes (one CORE run each). Ours are "
        "means over every (maze, seed) pair of a strategy (and level); `n` gives mazes x seeds beside every "
        "mean. Times to a coverage level are censored at the horizon: an episode that never reaches the level "
        "is counted (`never`) and enters the restricted mean time to the horizon (RMST, the area under the "
        "Kaplan-Meier survival curve up to max_ticks: expected ticks spent below the level within the horizon, "
        "not a mean time to the level) and the Kaplan-Meier median (`> H` when fewer than half reach it); "
        "bytes and messages to 99% leave such episodes out (and say so). The paper does not say what its \"average coverage / overlap "
        "percentage\" averages over: we read it as each episode's final value and, second, as the value "
        "averaged over ticks 0..max_ticks (`coverage_avg`, `overlap_avg`), and give the second verdict where "
        "it differs.")
    interval = {
        "cluster": "(mazes resampled with replacement, every episode of a drawn maze kept, 10 000 resamples, "
                   "fixed seed: the interval is for other mazes like these and other seeds)",
        "t": "(Student's t over the (maze, seed) values as if independent: mean +- t(0.975, n-1) sd / "
             "sqrt(n). **Mazes fixed**: the interval is for these mazes and other seeds only)",
        "bootstrap": "(within each maze its seeds are resampled with replacement, 10 000 resamples, fixed "
                     "seed. **Mazes fixed**: the interval is for these mazes and other seeds only; one seed "
                     "per maze gives a point)"}[frame.ci]
    over = ("on the per-maze mean differences (the unit that generalises)" if frame.ci not in MAZES_FIXED
            else "on the (maze, seed) pairs")
    statistics = (
        f"- Statistics: 95% confidence intervals, {METHOD_NAMES[frame.ci]} {interval}. Strategies are "
        "compared on the same mazes and seeds (and level): the paired difference's mean with its CI, and a "
        f"two-sided Wilcoxon signed-rank test (scipy, Pratt's treatment of zero differences) {over}. "
        "Multiplicity: every finding of the claims table (a check that says yes, direction or no) carries the "
        "p-value of its test (the Wilcoxon test; for levels, equivalence and non-inferiority the one-sided "
        "tests against the tolerance bounds), Holm-adjusted across all the report's checks; a finding whose "
        "adjusted p is not below 0.05 counts as unclear (the text says what it was before).")
    verdicts = (
        "- Verdicts, per check of a claim (experiments/verdicts.py): *yes* = the CI of the paired difference "
        "lies on the paper's side of zero (beyond a stated margin) and, where the paper gives a number, the "
        "mean is within the stated tolerance of it; *direction* = only the direction; *unclear* = the CI "
        "straddles zero, or the finding does not survive Holm; *no* = the CI lies on the other side, or "
        "excludes the whole tolerance band of the paper's number. A level (\"covers 83%\") is *yes* when its "
        "CI lies within the tolerance and *no* when the whole CI is outside it; \"comparable\" is *yes* when "
        "the CI of the difference lies within the tolerance (an equivalence test); \"the least impact\" and "
        "\"at least as much\" are non-inferiority checks (*yes* unless the CI reaches beyond the margin on the "
        "wrong side; a tie counts). A claim **holds** when every check is yes after the correction; *partly "
        "holds* when some check is yes and none is no; *direction only* when none is yes or no and some are "
        "direction (the sign agrees, the size does not); **does not hold** when any check is no; "
        "*inconclusive* when all are unclear; *not testable* when the table cannot answer (the reason is "
        "given). The claims, tolerances and conditions are data: experiments/claims.toml.")
    return [how, statistics, verdicts]


def claim_lines(frame: Frame, sweep: str) -> list[str]:
    judged = judge_all(claims_for(sweep), frame)
    kinds = (HOLDS, PARTLY, DIRECTION_ONLY, NOT, INCONCLUSIVE, UNTESTABLE)
    counts = {v: sum(j.verdict == v for j in judged) for v in kinds}
    summary = ", ".join(f"{counts[v]} {label}" for v, label in (
        (HOLDS, "hold"), (PARTLY, "partly hold"), (DIRECTION_ONLY, "agree in direction only"),
        (NOT, "do not hold"), (INCONCLUSIVE, "inconclusive"), (UNTESTABLE, "not testable"))
        if counts[v] or v in (HOLDS, PARTLY, NOT))
    lines = [f"{len(judged)} claims: {summary}.", "",
             "| # | the paper says | condition | our numbers | verdict |", "|---|---|---|---|---|"]
    for i, j in enumerate(judged, 1):
        v = f"**{j.verdict}**" if j.verdict in (HOLDS, NOT) else j.verdict
        if j.alt_verdict:
            v += f" (time-averaged reading: {j.alt_verdict})"
        where = f"{j.claim.section}" + (f"; {j.condition}" if j.condition else "")
        note = f"<br>*reading: {j.claim.note}*" if j.claim.note else ""
        lines.append(f"| {i} | \"{j.claim.quote}\"{note} | {where} | {j.text} | {v} |")
    return lines


def timing_lines(rows: list[dict], meta: dict | None) -> list[str]:
    eps = [r["episode_s"] for r in rows if r.get("episode_s") is not None]
    walls = [r["wall_s"] for r in rows if r.get("wall_s") is not None and r.get("episode_s") is not None]
    lines = []
    if eps and walls:
        over = sum(e - w for e, w in zip(eps, walls)) / len(walls)
        lines.append(f"- Per episode (timing columns `episode_s`, `wall_s`): {sum(eps) / len(eps):.2f} s on "
                     f"average from process start to exit, of which the tick loop (`wall_s`, tick 0 to the "
                     f"end) {sum(walls) / len(walls):.2f} s and start-up, join and shutdown {over:.2f} s; "
                     f"{sum(eps) / 60:.1f} episode-minutes in all.")
    runs_of = []
    if meta:
        if meta.get("runs"):
            runs_of.append(("", meta["runs"]))
        for sh in meta.get("shards", []):
            if sh.get("runs"):
                runs_of.append((f"shard {sh.get('shard')} ({sh.get('dir')}): ", sh["runs"]))
    total_ran = total_wall = 0.0
    for prefix, runs in runs_of:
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
    if len(runs_of) > 1 and total_ran and total_wall:
        lines.append(f"- All shards: {int(total_ran)} episodes in {fmt_duration(total_wall)} of sweep time, "
                     f"{60 * total_ran / total_wall:.1f} episodes/min.")
    return lines


# ------------------------------------------------------------------------------------------- team sweep

def by_maze_size(rows: list[dict]) -> list[tuple[str, list[dict]]]:
    """(maze size, rows) per maze size, smallest first (16x16, then 32x32)."""
    sizes = sorted({r.get("maze_size") or "?" for r in rows}, key=side)
    return [(z, [r for r in rows if (r.get("maze_size") or "?") == z]) for z in sizes]


def team_lines(rows: list[dict], meta: dict | None) -> list[str]:
    """What the team was: the default uniform team, or a file's (its rule and each size's team id)."""
    plan = (meta or {}).get("plan") or {}
    if not any(r.get("team") for r in rows):
        return ["- Team: the default uniform team (every robot moves every tick, senses its own cell and has the "
                "run's range), robots 0..3 at the corners, more at farthest points (swarm.grid.start_cells)."]
    ids = sorted({r["team"] for r in rows if r.get("team")})
    where = f"`{plan['team_file']}`" if plan.get("team_file") else "a team file (sweep.json not found)"
    if plan.get("team_rule") == "file":
        rule = "used as it is, its starts included"
    else:
        rule = ("robot i of a team of n takes the capabilities of the file's robot i mod m (speed, "
                "sensing, depth, range; `known` as the file says) and its default start among n: the file's "
                "starts are for its own size and are not used (experiments.teams)")
    sizes = ", ".join(f"{n}: `{t}`" for n, t in zip(plan.get("robots", []), plan.get("team_ids", [])))
    return [f"- Team: {where}, {rule}. Team ids" + (f" per team size: {sizes}." if sizes else
                                                    f": {', '.join(f'`{t}`' for t in ids)}."),
            f"- `blocked_speed` (moves asked on ticks a robot's speed period does not allow, summed over the "
            f"episode): {sum(r.get('blocked_speed') or 0 for r in rows)} in all (the built-in strategies "
            f"never ask; a plug-in may)."]


def render_team_report(frame: Frame, rows: list[dict], meta: dict | None, figures: list[Path]) -> str:
    """report.md of a team-size sweep: numbers only (the paper runs four robots and makes no claim about team
    size), per maze size, strategy and team size."""
    primary = [r for r in frame.rows if horizon_of(r) == frame.primary_horizon()]
    lines = [f"# {SWEEP_TITLES['team']}: ticks to 99% coverage against team size", "",
             engine_lines(meta)[0] + ".", ""]
    if meta and meta.get("command"):
        merged = " (merged from shards)" if meta.get("shards") else ""
        lines += [f"Sweep command: `{meta['command']}`{merged}", ""]
    lines += ["Regenerate figures and this report: `python -m experiments.report --table TABLE` "
              "(`table.parquet` or `table.csv`; `--ci t` or `--ci bootstrap` for the mazes-fixed intervals).", ""]
    mazes = {(r["maze_id"], r.get("maze_size") or "?") for r in rows}
    per_size = ", ".join(f"{sum(z == size for _, z in mazes)} {size}" for size, _ in by_maze_size(rows))
    strategies = ordered(r["strategy"] for r in rows)
    seeds = sorted({r["seed"] for r in rows})
    sizes = sorted({r["robots"] for r in rows})
    conds = sorted({(r["loss"], r["range"]) for r in rows})
    expected = (meta or {}).get("episodes")
    extra = [s for s in strategies if is_extra(s)]
    lines += ["## Setup", "",
              f"- {len(rows)} episodes: {len(mazes)} mazes ({per_size}) x {len(strategies)} strategies x "
              f"{len(sizes)} team sizes ({', '.join(map(str, sizes))} robots) x {len(seeds)} seeds "
              f"({', '.join(map(str, seeds)) if len(seeds) <= 12 else f'{seeds[0]}..{seeds[-1]}'}); max "
              f"{rows[0]['max_ticks']} ticks; "
              + ("an episode ends at 99% coverage of the reachable cells (or at max_ticks)."
                 if frame.primary_horizon() == "coverage" else "every episode runs all max_ticks ticks."),
              "- " + engine_lines(meta)[1]]
    if expected is not None and expected != len(rows):
        lines.append(f"- **Incomplete:** {len(rows)} of the grid's {expected} episodes are in this table.")
    lines += team_lines(rows, meta)
    lines += ["- Radio: " + "; ".join(f"loss {100 * lo:g}%, range {rg:g} px" for lo, rg in conds) + ".",
              f"- Strategies: {', '.join(strategies)}."
              + (f" {', '.join(extra)}: not the paper's strategies (an extra baseline or a variant)."
                 if extra else ""),
              "- No claims: the paper runs four robots and says nothing about team size, so this report "
              "states numbers only, without verdicts.",
              f"- Statistics: mean over the (maze, seed) pairs of each maze size, strategy and team size, "
              f"with its 95% confidence interval ({METHOD_NAMES[frame.ci]}); `n` = mazes x seeds. An episode "
              f"that never reaches a level within max_ticks is censored there: times are restricted means to "
              f"max_ticks (RMST) with the Kaplan-Meier median, and the censored are counted (`never`, "
              f"`not 99%`).", ""]
    never = [r for r in primary if r.get("ticks_to_99") is None]
    where = [f"{len(rs)} on {z} mazes" for z, rs in by_maze_size(never)]
    lines += ["## Ticks to 99% against team size", "",
              f"{len(never)} of {len(primary)} episodes never reached 99% coverage within max_ticks "
              f"({rows[0]['max_ticks']}) and are censored there" + (f": {', '.join(where)}" if never else "")
              + ".", ""]
    for f in figures:
        lines += [f"![{f.stem}](figures/{f.name})", ""]
    for size, at in by_maze_size(primary):
        lines += [f"### {size} mazes", "",
                  "Ticks to 33, 66 and 99% coverage: restricted mean to max_ticks [95% CI]; `med` the "
                  "Kaplan-Meier median; `never` / `not 99%` = episodes that never reached it (censored).", ""]
        lines += table(frame, at, TIME_COLUMNS,
                       ("not 99%", lambda rs: str(sum(r.get("ticks_to_99") is None for r in rs)))) + [""]
    lines += ["## Communication", "",
              "Payload bytes and messages put on the air per robot per tick, and in all until the tick that "
              "reached 99% coverage (episodes that never did are left out); dropped % = (message, receiver) "
              "pairs lost to range or loss / all pairs. Mean [95% CI].", ""]
    for size, at in by_maze_size(primary):
        lines += [f"### {size} mazes", ""] + table(frame, at, COMM_COLUMNS) + [""]
    lines += ["## Coverage and overlap", "",
              "Coverage and overlap (%): final values, averaged over ticks 0..max_ticks, and at 100 and 400 "
              "ticks (after an episode's end: its final state).", ""]
    for size, at in by_maze_size(frame.rows):
        lines += [f"### {size} mazes", ""] + table(frame, at, MAP_COLUMNS) + [""]
    tl = timing_lines(rows, meta)
    if tl:
        lines += ["## Run time", ""] + tl + [""]
    return "\n".join(lines)


def gap_lines(frame: Frame, rows: list[dict], plans: dict) -> list[str]:
    """The section "Optimality gap": each strategy's ticks to 99% over the plan's and over the bound
    (experiments.optimum.gap, censoring-aware, the report's interval method), per level, and per maze at the
    weak end of the sweep (or the one level)."""
    robots = rows[0]["robots"] if rows else None
    rows = [r for r in rows if not r.get("team")]
    level = frame.param or "loss"
    groups_ = [(sid, rs[0][level], [r.get("ticks_to_99") for r in rs], [r["maze"] for r in rs],
                [r["max_ticks"] for r in rs]) for sid, _, _, rs in groups(frame, rows)]
    method = "" if frame.ci == "cluster" else f" This report's intervals: {METHOD_NAMES[frame.ci]}."
    lines = ["## Optimality gap", "", GAP_NOTE + method + f" Plans for {robots} robots at the default starts.", ""]
    lines += gap_table(groups_, plans, robots, frame.ci, level) + [""]
    weak_end = frame.end("weak") if frame.param else None
    weak = [g for g in groups_ if not frame.param or g[1] == weak_end]
    lines += ["Per maze: t99 RMST / plan over the seeds" + (
        f", at {frame.level_text(weak_end)}" if frame.param else "") + ".", ""]
    lines += gap_per_maze_table([(sid, t, m, h) for sid, _, t, m, h in weak], plans, robots) + [""]
    return lines


def render_report(rows: list[dict], curves: list[dict] | None, meta: dict | None, figures: list[Path],
                  ci: str = DEFAULT_METHOD, note: str | None = None, plans: dict | None = None) -> str:
    """report.md's text. ``note``: a setup line on the rows left out (:func:`one_team_size`); ``plans``: a
    checked plans.json (experiments.optimum.plans), for the section "Optimality gap"."""
    frame = Frame(rows, curves, ci)
    sweep = frame.sweep
    if sweep == "team":
        return render_team_report(frame, rows, meta, figures)
    primary = [r for r in frame.rows if horizon_of(r) == frame.primary_horizon()]
    lines = [f"# {SWEEP_TITLES[sweep]}: our numbers against the paper", "", engine_lines(meta)[0] + ".",
             ""]
    if meta and meta.get("command"):
        merged = " (merged from shards)" if meta.get("shards") else ""
        lines += [f"Sweep command: `{meta['command']}`{merged}", ""]
    lines += ["Regenerate figures and this report: `python -m experiments.report --table TABLE` "
              "(`table.parquet` or `table.csv`; `--ci t` or `--ci bootstrap` for the mazes-fixed intervals).", ""]
    setup = setup_lines(frame, rows, meta, complete_check=note is None) + ([note] if note else [])
    lines += ["## Setup", ""] + setup + method_lines(frame) + [""]
    lines += [f"## Claims of the paper's {SECTIONS[sweep]}", ""] + claim_lines(frame, sweep) + [""]
    lines += ["## Communication", "",
              "Payload bytes and messages the robots put on the air (a broadcast counts once), per robot per "
              "tick (`bytes_tx`, `msgs_tx` / (ticks x robots)) and in all until the tick that reached 99% "
              "coverage (`bytes_to_99`, `msgs_to_99`; episodes that never reached it are left out, `n=` says "
              "how many remain); dropped % = (message, receiver) pairs lost to range or loss / all pairs. "
              "Mean [95% CI]; `n/s` = not scored (the table has no such column: an older sweep).", ""]
    lines += table(frame, primary, COMM_COLUMNS) + [""]
    lines += paired_table(frame, primary, "bytes_to_99")
    lines += ["## Numbers", "",
              "Mean [95% CI] over the (maze, seed) pairs; `n` = mazes x seeds. `tNN` = ticks to NN% coverage, "
              "censored at the horizon: the restricted mean to max_ticks (RMST) [95% CI]; `med` the "
              "Kaplan-Meier median (`> H`: fewer than half reached it); `never` episodes that never reached "
              "it; `not 99%` = episodes that never reached 99%.", ""]
    lines += table(frame, frame.rows, TIME_COLUMNS,
                   ("not 99%", lambda rs: str(sum(r.get("ticks_to_99") is None for r in rs)))) + [""]
    lines += ["Coverage and overlap (%): final values (at 99% coverage or max_ticks); `cov avg` / `ovl avg` "
              "averaged over ticks 0..max_ticks (the final state carried past the end); `cov@`/`ovl@` at "
              "100 and 400 ticks" + ("" if "fixed" in frame.horizons else
                                     " (episodes stop at 99%: later checkpoints carry the final state)")
              + ".", ""]
    lines += table(frame, frame.rows, MAP_COLUMNS) + [""]
    lines += ["## Paired differences", "",
              f"Each strategy minus {frame.ids['commrl'] or 'commrl'} (the proposed method) on the same "
              f"mazes and seeds" + (f", at each {frame.param} level" if frame.param else "") + ".", ""]
    for metric in PAIRED_METRICS:
        rows_m = [r for r in frame.rows if horizon_of(r) == "fixed"] if metric == "coverage" else primary
        if metric == "coverage" and not rows_m:
            lines += ["**final coverage (%)**: needs fixed-horizon episodes (with a stop at 99% every "
                      "finished episode ends at about 99%): rerun with --fixed-horizon.", ""]
            continue
        lines += paired_table(frame, rows_m, metric)
    lines += ["## Per maze", "",
              "Ticks to 99% per maze: restricted mean to max_ticks over the seeds [95% t-CI over the seeds: "
              "one maze, so mazes fixed], `never` = seeds that never reached 99% (censored)"
              + (f", at {frame.level_text(frame.end('weak'))}" if frame.param else "") + ".", ""]
    weak_end = frame.end("weak") if frame.param else None
    weak = [r for r in primary if not frame.param or r[frame.param] == weak_end]
    lines += per_maze_table(frame, weak) + [""]
    if plans is not None:
        lines += gap_lines(frame, primary, plans)
    lines += ["## Figures", ""]
    for f in figures:
        lines += [f"![{f.stem}](figures/{f.name})", ""]
    tl = timing_lines(rows, meta)
    if tl:
        lines += ["## Run time", ""] + tl + [""]
    return "\n".join(lines)


def build_report(rows: list[dict], curves: list[dict] | None, out: Path, meta: dict | None,
                 ci: str = DEFAULT_METHOD, plans: dict | None = None) -> Path:
    """Figures into ``out``/figures and ``out``/report.md; returns the report's path.

    Args:
        rows: the table (one dict per episode, experiments.tables' columns; the newer ``horizon``,
            ``bytes_to_99``, ``msgs_to_99`` may be absent).
        curves: coverage and overlap per episode per tick (curves.parquet), or None.
        out: the folder.
        meta: sweep.json (command, plan, engine, runs, shards), or None.
        ci: ``cluster`` (over mazes, the default), ``t`` or ``bootstrap`` (mazes fixed; experiments/stats.py).
        plans: a checked plans.json (experiments.optimum.plans.read_plans) for the optimality gap, or None.
    """
    if ci not in METHODS:
        raise ValueError(f"ci = {ci!r} (expected one of {', '.join(METHODS)})")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.md"
    if not rows:
        path.write_text("# No finished episodes\n\nThe table is empty: nothing to report.\n")
        return path
    sweeps = {r["sweep"] for r in rows}
    if len(sweeps) != 1:
        raise ValueError(f"the table mixes sweeps {', '.join(sorted(sweeps))}")
    rows, note = one_team_size(rows)
    figures = make_figures(rows, curves, out / "figures", ci)
    path.write_text(render_report(rows, curves, meta, figures, ci, note, plans) + "\n")
    return path


def one_team_size(rows: list[dict]) -> tuple[list[dict], str | None]:
    """The rows a report of one of the paper's sweeps covers, and a setup line saying so when that is not all.

    The paper's claims are about its four robots, and the report pairs and pools episodes over mazes and seeds
    only, so a loss, range or coverage table with several team sizes (``--robots 2,4``) is reported at one
    size: 4 when the table has it, else the smallest. A team-size table keeps every row.
    """
    sizes = sorted({r["robots"] for r in rows})
    if rows[0]["sweep"] == "team" or len(sizes) == 1:
        return rows, None
    pick = 4 if 4 in sizes else sizes[0]
    kept = [r for r in rows if r["robots"] == pick]
    why = "the paper's team" if pick == 4 else "the paper runs 4 robots, which this table does not have"
    return kept, (f"- **One team size:** the table holds team sizes {', '.join(map(str, sizes))}; this "
                  f"report and its figures cover the {pick}-robot episodes ({len(kept)} of {len(rows)}; "
                  f"{why}). `python -m experiments.team_sweep` reports against team size.")


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.report", description=__doc__.strip().splitlines()[0])
    p.add_argument("--table", required=True, help="table.parquet or table.csv of a sweep or merge")
    p.add_argument("--out", default=None, help="where figures/ and report.md go (default: beside the table)")
    p.add_argument("--ci", choices=METHODS, default=DEFAULT_METHOD,
                   help="confidence intervals: cluster (bootstrap over mazes: generalises over mazes; default), "
                        "t (Student t over episodes) or bootstrap (stratified by maze); t and bootstrap are for "
                        "these mazes only")
    add_list(p, "--mazes", metavar="MAZE",
             help="report only these mazes: names or sets (paper, train, eval, 32x32: world.mazesets), comma- "
                  "or space-separated (default: every maze of the table)")
    add_plans_flag(p)
    args = p.parse_args(argv)
    table_path = Path(args.table)
    if not table_path.is_file():
        p.error(f"--table: {table_path} is not a file")
    try:
        rows = read_table(table_path)
    except Exception as e:  # noqa: BLE001 - any unreadable table is a usage error here
        p.error(f"--table: cannot read {table_path}: {' '.join(str(e).split())}")
    sweeps = {r["sweep"] for r in rows}
    if len(sweeps) > 1 or not sweeps <= set(FIGURES):
        p.error(f"--table: {table_path} has sweep values {sorted(sweeps)}; expected one of {sorted(FIGURES)}")
    try:
        curves = read_curves(table_path.with_name("curves.parquet"))
    except Exception:  # noqa: BLE001 - curves are optional
        curves = None
    if args.mazes:
        try:
            keep = set(expand(args.mazes))
        except ValueError as e:
            p.error(f"--mazes: {e}")
        rows = [r for r in rows if r["maze"] in keep]
        if not rows:
            p.error(f"--mazes: no episode of {table_path} is on those mazes")
    meta = read_json(table_path.with_name("sweep.json"))
    if args.mazes and meta:  # a chosen part of the grid is not an incomplete grid
        meta = {k: v for k, v in meta.items() if k != "episodes"}
    out = Path(args.out) if args.out else table_path.parent
    path = build_report(rows, curves, out, meta, args.ci, args.plans)
    print(f"wrote {path} and {out / 'figures'}/ from {len(rows)} episodes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
