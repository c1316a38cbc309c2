"""Team-size sweep (issue 15): ticks to 99% coverage against team size per strategy, 16x16 and 32x32 mazes.

    python -m experiments.team_sweep                                    # robots 2,4,8,16; 17 + 4 mazes
    python -m experiments.team_sweep --robots 2,4,8 --mazes 2013japan,japan2019hef --seeds 1-3 --jobs 2
    python -m experiments.team_sweep --team examples/teams/mixed.toml    # mixed teams of every size
    python -m experiments.team_sweep --engine sim --out runs/team_sim   # in-process, the same results

Every maze x strategy x team size x seed is one episode. With ``--engine runtime`` (the default) it is a real
multi-process run (world + netem + one process per robot over Zenoh), played through a persistent swarm
(``swarm.launch.Swarm``, one per job, restarted when the team size changes); with ``--engine sim`` it is the
in-process simulator, which gives the same files (``tests/test_team_runtime.py``). ``--team FILE`` makes
every team heterogeneous: robot i of a team of n gets the capabilities of the file's robot ``i mod m`` (speed,
sensing, depth, range; ``known`` as the file says) and its default start for n robots, since the file's starts
are for its own size; without it every team is today's uniform team.

Writes into ``--out``: ``episodes/<key>/`` (each run's files), ``table.parquet`` and ``table.csv`` (one row
per episode), ``stats.csv`` (per maze size, strategy and team size: episodes, mean ticks to 99% and its 95%
confidence interval over mazes and seeds), ``figures/ticks_to_99_vs_robots.png`` and ``report.md``. Running
the same command again skips finished episodes. An episode that does not reach 99% coverage within
``--max-ticks`` counts as ``--max-ticks`` (the mean is then a lower bound) and the figure and report say how
many did not.

Self-contained on purpose: the sweep machinery of ``experiments.common`` is being rewritten, and what the
other sweeps need to take ``--team`` is listed in docs/teams.md ("Sweeps").
"""

from __future__ import annotations

import csv
import json
import math
import os
import queue
import re
import sys
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm.cli import Parser, add_list, int_range, non_negative, probability, seed_list
from swarm.config import ConfigError, RunConfig, resolve_run
from swarm.team import RobotSpec, Team, TeamError, read_team_file, team_id

PROG = "python -m experiments.team_sweep"
DEFAULT_ROBOTS = (2, 4, 8, 16)
DEFAULT_STRATEGIES = ("dfs", "memory-greedy", "commrl", "frontier")
DEFAULT_MAX_TICKS = 4000
FIGURE = "ticks_to_99_vs_robots.png"
ENGINES = ("runtime", "sim")
#: (column, type) of table.csv / table.parquet: "i" int, "f" float, "s" string; ticks_to_* may be empty.
TABLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("sweep", "s"), ("episode", "s"), ("engine", "s"), ("maze", "s"), ("maze_id", "s"), ("size", "s"),
    ("strategy", "s"), ("team", "s"), ("team_id", "s"), ("robots", "i"), ("loss", "f"), ("range", "f"),
    ("seed", "i"), ("max_ticks", "i"), ("ticks", "i"), ("end", "s"), ("reachable", "i"), ("covered", "i"),
    ("ticks_to_33", "i"), ("ticks_to_66", "i"), ("ticks_to_99", "i"), ("coverage", "f"), ("overlap", "f"),
    ("msgs_tx", "i"), ("bytes_tx", "i"), ("blocked_speed", "i"), ("wall_s", "f"),
)
STATS_COLUMNS = ("size", "strategy", "team", "robots", "episodes", "never", "mean", "ci_low", "ci_high")
_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]")


class UsageError(Exception):
    """A bad flag or input: one line, exit status 2."""


# ------------------------------------------------------------------------------------------------- episodes

def sized_team(template: Team, n: int) -> Team:
    """A team of ``n`` robots from a template: robot i has the capabilities of template robot ``i mod m`` and
    no start of its own (its default start among n), ``known`` as the template."""
    m = len(template)
    return Team(tuple(RobotSpec(speed=r.speed, sensing=r.sensing, depth=r.depth, range_px=r.range_px)
                      for r in (template.robots[i % m] for i in range(n))), known=template.known)


@dataclass(frozen=True)
class TeamEpisode:
    """One episode of the grid. ``maze`` is what resolve_run gets (a shipped name or an absolute path);
    ``team`` is the template's id (``default`` for today's team), ``team_file`` its path."""

    maze: str
    maze_name: str
    maze_id: str
    size: str
    strategy: str
    robots: int
    seed: int
    loss: float
    range: float
    max_ticks: int
    team: str = "default"
    team_file: str | None = None

    @property
    def key(self) -> str:
        """The folder name: every setting that changes the result (floats by repr)."""
        return (f"{_UNSAFE.sub('_', self.maze_id)}__{self.strategy}__{_UNSAFE.sub('_', self.team)}"
                f"__loss{float(self.loss)!r}__range{float(self.range)!r}__seed{self.seed}__n{self.robots}"
                f"__t{self.max_ticks}")

    def config(self, template: Team | None) -> RunConfig:
        """The episode's run configuration (``template``: the team file's team, read once by the plan)."""
        team = None if template is None else sized_team(template, self.robots)
        return resolve_run(self.maze, self.strategy, robots=self.robots, seed=self.seed, loss=self.loss,
                           range_px=self.range, max_ticks=self.max_ticks, team=team)


def expected(cfg: RunConfig) -> dict[str, Any]:
    """What a summary.json of the configuration must say (world writes ``team_id`` only with a team)."""
    return {"maze_id": cfg.maze_id, "strategy": cfg.strategy, "robots": cfg.robots, "seed": cfg.seed,
            "loss": cfg.loss, "range": cfg.range, "max_ticks": cfg.max_ticks, "team_id": cfg.team_id}


def matches(summary: dict | None, cfg: RunConfig) -> bool:
    if not isinstance(summary, dict) or "error" in summary or summary.get("end") in (None, "error"):
        return False
    return all(summary.get(k) == v for k, v in expected(cfg).items())


def read_json(path: Path) -> dict | None:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


@dataclass
class Plan:
    episodes: list[TeamEpisode]
    template: Team | None
    engine: str

    def config(self, ep: TeamEpisode) -> RunConfig:
        return ep.config(self.template)

    def finished(self, out: Path, ep: TeamEpisode) -> bool:
        d = out / "episodes" / ep.key
        if (d / "failed.txt").exists():
            return False
        record = read_json(d / "episode.json")
        return (record is not None and record.get("engine") == self.engine
                and matches(read_json(d / "summary.json"), self.config(ep)))


def build_plan(args) -> Plan:
    """The grid from the flags; UsageError for anything that makes no run."""
    from swarm.robot.strategies import resolve
    from world.maze import MAZES_32X32, PAPER_MAZES, MazeError, load_maze

    template, tname, tfile = None, "default", None
    if args.team:
        try:
            template, digest = read_team_file(args.team)
        except TeamError as e:
            raise UsageError(str(e)) from None
        tname, tfile = team_id(Path(args.team).stem, digest), str(args.team)
    strategies = []
    for s in args.strategies:
        try:
            strategies.append(resolve(s))
        except ValueError as e:
            raise UsageError(f"--strategies: {e}") from None
    mazes = []
    for m in args.mazes or [*PAPER_MAZES, *MAZES_32X32]:
        try:
            maze = load_maze(m)
        except MazeError as e:
            raise UsageError(f"--mazes: {e}") from None
        too_many = [n for n in args.robots if n > maze.width * maze.height]
        if too_many:
            raise UsageError(f"--robots: {too_many[0]} robots do not fit in the {maze.width}x{maze.height} "
                             f"maze {maze.name}")
        spec = maze.name if maze.source.startswith("package:") else str(Path(maze.source).resolve())
        if maze.maze_id not in {x[2] for x in mazes}:
            mazes.append((spec, maze.name, maze.maze_id, f"{maze.width}x{maze.height}"))
    eps = [TeamEpisode(spec, name, mid, size, s, n, seed, float(args.loss), float(args.range), args.max_ticks,
                       tname, tfile)
           for spec, name, mid, size in mazes for s in dict.fromkeys(strategies) for n in args.robots
           for seed in args.seeds]
    plan = Plan(sorted(eps, key=lambda e: (e.robots, e.key)), template, args.engine)
    try:
        for n in args.robots:  # a team that does not make a run fails now, not in episode 1000
            plan.config(eps[[e.robots for e in eps].index(n)])
    except ConfigError as e:
        raise UsageError(str(e)) from None
    return plan


# ------------------------------------------------------------------------------------------------ execution

def _sim_episode(cfg_json: dict, folder: str) -> float:
    """One episode in the simulator, its files written as world writes them (a process-pool task)."""
    from swarm.sim import run_config
    from world.artifacts import RunFiles
    from world.metrics import metric_columns

    cfg = RunConfig.from_json(cfg_json)
    t0 = time.perf_counter()
    res = run_config(cfg)
    wall = time.perf_counter() - t0
    out = Path(folder)
    files = RunFiles(out, metric_columns(cfg.periods))
    try:
        files.config(cfg.to_json())
        by_tick: dict[int, dict[int, tuple[int, int]]] = {}
        for t, k, x, y in res.trajectories:
            by_tick.setdefault(t, {})[k] = (x, y)
        for row in res.rows:
            files.tick(row, by_tick.get(row["tick"], {}))
        complete = res.summary["covered"] * 100 >= 99 * res.summary["reachable"]
        summary = {**res.summary, "strategy": cfg.strategy, "strategy_id": cfg.strategy_id, "maze": cfg.maze,
                   "maze_id": cfg.maze_id, "robots": cfg.robots, "loss": cfg.loss, "range": cfg.range,
                   "seed": cfg.seed, "max_ticks": cfg.max_ticks, "profile": cfg.profile,
                   "wall_s": round(wall, 3),
                   "end": "coverage" if complete and cfg.stop_on_coverage else "max-ticks", "engine": "sim"}
        if cfg.team_id is not None:
            summary["team_id"] = cfg.team_id
        files.summary(summary)
    finally:
        files.close()
    return wall


def _prepare(out: Path, ep: TeamEpisode) -> Path:
    d = out / "episodes" / ep.key
    d.mkdir(parents=True, exist_ok=True)
    for name in ("failed.txt", "episode.json", "summary.json"):
        (d / name).unlink(missing_ok=True)
    return d


def execute(out: Path, plan: Plan, todo: list[TeamEpisode], jobs: int, timeout: float
            ) -> tuple[int, list[str]]:
    """Run ``todo``; (episodes run, one line per failed episode). Ctrl-C stops scheduling, lets the running
    episodes end, and leaves every finished one on disk (a rerun resumes)."""
    failed: list[str] = []
    done = [0]
    lock = threading.Lock()
    total = len(todo)

    def finish(ep: TeamEpisode, d: Path, t0: float, error: BaseException | None) -> None:
        with lock:
            if error is None:
                write_json(d / "episode.json", {"episode": ep.key, "engine": plan.engine,
                                                "episode_s": round(time.monotonic() - t0, 3)})
                done[0] += 1
            else:
                reason = " ".join(str(error).split()) or type(error).__name__
                (d / "failed.txt").write_text(reason + "\n")
                failed.append(f"{ep.key}: {reason}")
            n = done[0] + len(failed)
            if n == total or n % max(1, total // 20) == 0:
                print(f"team sweep: {n}/{total} episodes ({len(failed)} failed)", flush=True)

    if plan.engine == "sim":
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures: list[tuple[Future, TeamEpisode, Path, float]] = []
            for ep in todo:
                d = _prepare(out, ep)
                futures.append((pool.submit(_sim_episode, plan.config(ep).to_json(), str(d)), ep, d,
                                time.monotonic()))
            try:
                for f, ep, d, t0 in futures:
                    finish(ep, d, t0, f.exception())
            except KeyboardInterrupt:
                for f, *_ in futures:
                    f.cancel()
                raise
        return done[0], failed

    from swarm.launch import RunFailed, Swarm

    work: queue.SimpleQueue[TeamEpisode] = queue.SimpleQueue()
    for ep in todo:  # sorted by team size: each job's swarm restarts only when the size changes
        work.put(ep)
    stop = threading.Event()

    def worker(i: int) -> None:
        swarm = None
        try:
            while not stop.is_set():
                try:
                    ep = work.get_nowait()
                except queue.Empty:
                    return
                if swarm is None:
                    swarm = Swarm(ep.robots, out / "swarm-logs" / f"job{i}")
                d, t0, cfg = _prepare(out, ep), time.monotonic(), plan.config(ep)
                try:
                    summary = swarm.run(cfg, d, record=False, timeout=timeout)
                    if not matches(summary, cfg):
                        raise RunFailed(f"summary.json does not match the episode ({summary.get('error')})")
                    finish(ep, d, t0, None)
                except RunFailed as e:
                    finish(ep, d, t0, e)
        finally:
            if swarm is not None:
                swarm.stop()

    with ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="team-sweep") as pool:
        futures = [pool.submit(worker, i) for i in range(jobs)]
        try:
            while not all(f.done() for f in futures):
                time.sleep(0.2)
        except KeyboardInterrupt:
            stop.set()
            raise
        for f in futures:
            f.result()
    return done[0], failed


# --------------------------------------------------------------------------------------------------- tables

def table_rows(out: Path, plan: Plan) -> list[dict]:
    """One row per finished episode of the plan (sorted by key)."""
    rows = []
    for ep in sorted(plan.episodes, key=lambda e: e.key):
        if not plan.finished(out, ep):
            continue
        d = out / "episodes" / ep.key
        s = read_json(d / "summary.json")
        comm = s.get("comm", {})
        with open(d / "metrics.csv", newline="") as f:
            blocked = sum(int(r.get("blocked_speed") or 0) for r in csv.DictReader(f))
        row = {"sweep": "team", "episode": ep.key, "engine": plan.engine, "maze": ep.maze_name,
               "maze_id": ep.maze_id, "size": ep.size, "strategy": ep.strategy, "team": ep.team,
               "team_id": s.get("team_id"), "robots": ep.robots, "loss": ep.loss, "range": ep.range,
               "seed": ep.seed, "max_ticks": ep.max_ticks, "msgs_tx": comm.get("msgs_tx"),
               "bytes_tx": comm.get("bytes_tx"), "blocked_speed": blocked}
        for k in ("ticks", "end", "reachable", "covered", "ticks_to_33", "ticks_to_66", "ticks_to_99",
                  "coverage", "overlap", "wall_s"):
            row[k] = s.get(k)
        rows.append(_typed(row))
    return rows


def _typed(row: dict) -> dict:
    out = {}
    for c, t in TABLE_COLUMNS:
        v = row.get(c)
        if v is not None:
            v = int(v) if t == "i" else float(v) if t == "f" else str(v)
        out[c] = v
    return out


def write_table(out: Path, rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    kinds = {"i": pa.int64(), "f": pa.float64(), "s": pa.string()}
    schema = pa.schema([(c, kinds[t]) for c, t in TABLE_COLUMNS])
    pq.write_table(pa.Table.from_pylist(rows, schema=schema), out / "table.parquet")
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([c for c, _ in TABLE_COLUMNS])
        for r in rows:
            w.writerow(["" if r[c] is None else repr(r[c]) if t == "f" else r[c] for c, t in TABLE_COLUMNS])


def mean_ci(values: list[float]) -> tuple[float, float, float]:
    """(mean, low, high): the report's Student t interval of the mean (experiments.stats.t_interval, 95%):
    NaN bounds for a single value, the mean itself when every value is equal."""
    from experiments.stats import t_interval

    e = t_interval(values)
    return e.mean, e.lo, e.hi


def statistics(rows: list[dict]) -> list[dict]:
    """Per (maze size, strategy, team, team size): episodes, how many never reached 99% (counted at
    max_ticks), and the mean ticks to 99% with its 95% CI over the mazes and seeds of the group."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["size"], r["strategy"], r["team"], r["robots"]), []).append(r)
    out = []
    for (size, strategy, team, robots), rs in sorted(groups.items(),
                                                    key=lambda kv: (_side(kv[0][0]), kv[0][1:])):
        values = [r["ticks_to_99"] if r["ticks_to_99"] is not None else r["max_ticks"] for r in rs]
        m, lo, hi = mean_ci(values)
        out.append({"size": size, "strategy": strategy, "team": team, "robots": robots, "episodes": len(rs),
                    "never": sum(r["ticks_to_99"] is None for r in rs), "mean": m, "ci_low": lo,
                    "ci_high": hi})
    return out


def _side(size: str) -> int:
    return int(size.split("x")[0])


def write_stats(out: Path, stats: list[dict]) -> None:
    with open(out / "stats.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(STATS_COLUMNS)
        for s in stats:
            w.writerow([repr(s[c]) if isinstance(s[c], float) else s[c] for c in STATS_COLUMNS])


STYLE = {"dfs": ("tab:blue", "o"), "memory-greedy": ("tab:orange", "s"), "commrl": ("tab:green", "^"),
         "frontier": ("tab:gray", "D")}


def figure(stats: list[dict], path: Path) -> None:
    """Ticks to 99% against team size, one panel per maze size, one line per strategy, 95% CI bars; a hollow
    marker where some episodes never reached 99% (their mean is a lower bound)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted({s["size"] for s in stats}, key=_side)
    strategies = sorted({s["strategy"] for s in stats})
    fig, axes = plt.subplots(1, len(sizes), figsize=(5.5 * len(sizes), 4.2), squeeze=False)
    for ax, size in zip(axes[0], sizes):
        for k, sid in enumerate(strategies):
            pts = sorted((s for s in stats if s["size"] == size and s["strategy"] == sid),
                         key=lambda s: s["robots"])
            if not pts:
                continue
            colour, marker = STYLE.get(sid.rsplit("-v", 1)[0], (f"C{k}", "x"))
            shift = 2 ** ((k - (len(strategies) - 1) / 2) * 0.04)  # side by side on the log axis
            x = np.array([p["robots"] for p in pts]) * shift
            y = np.array([p["mean"] for p in pts])
            err = np.array([[p["mean"] - p["ci_low"], p["ci_high"] - p["mean"]] for p in pts]).T
            ax.errorbar(x, y, yerr=np.nan_to_num(err), color=colour, capsize=3, lw=1.4, label=sid)
            for xi, yi, p in zip(x, y, pts):
                ax.plot(xi, yi, marker=marker, color=colour, ms=6,
                        mfc="white" if p["never"] else colour, ls="none")
        robots = sorted({s["robots"] for s in stats if s["size"] == size})
        ax.set_xscale("log", base=2)
        ax.set_xticks(robots, [str(n) for n in robots])
        ax.set_xlabel("robots in the team")
        ax.set_ylabel("ticks to 99% coverage (mean, 95% CI)")
        n_mazes = max((s["episodes"] for s in stats if s["size"] == size), default=0)
        ax.set_title(f"{size} mazes ({n_mazes} episodes per point)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    team = sorted({s["team"] for s in stats})
    fig.suptitle(f"Team size sweep, team {', '.join(team)} (hollow: some episodes never reached 99%)",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(out: Path, stats: list[dict], rows: list[dict], meta: dict) -> Path:
    lines = ["# Team size sweep", "", f"Command: `{meta['command']}`", "",
             f"Engine: {meta['engine']}; {len(rows)} finished episodes; team: {meta['team']}; "
             f"loss {meta['loss']:g}, range {meta['range']:g} px, max ticks {meta['max_ticks']}.", "",
             f"![ticks to 99% against team size](figures/{FIGURE})", "",
             "Ticks to 99% coverage, mean over the mazes and seeds of each group with its 95% confidence "
             "interval (Student's t). An episode that never reached 99% counts as max ticks (column `never`; "
             "the mean is then a lower bound).", "",
             "| maze size | strategy | robots | episodes | never | mean | 95% CI |",
             "|---|---|---:|---:|---:|---:|---|"]
    for s in stats:
        ci = "-" if math.isnan(s["ci_low"]) else f"{s['ci_low']:.0f} .. {s['ci_high']:.0f}"
        lines.append(f"| {s['size']} | {s['strategy']} | {s['robots']} | {s['episodes']} | {s['never']} | "
                     f"{s['mean']:.0f} | {ci} |")
    load = meta.get("load")
    lines += ["", f"Machine: {os.cpu_count()} cpus, load average before/after {load}. Timings are not "
                  f"results here; ticks are."]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------------------------- command line

def parser() -> Parser:
    p = Parser(prog=PROG, description=__doc__.strip().splitlines()[0])
    add_list(p, "--robots", int_range(1, 4096), default=list(DEFAULT_ROBOTS),
             help="team sizes, comma- or space-separated (default 2,4,8,16)")
    add_list(p, "--mazes", default=None, metavar="MAZE",
             help="maze names or files (default: the 17 paper 16x16 mazes and the 4 shipped 32x32 mazes)")
    add_list(p, "--strategies", default=list(DEFAULT_STRATEGIES), metavar="STRATEGY",
             help="strategies (default dfs,memory-greedy,commrl,frontier)")
    add_list(p, "--seeds", default=[1], parse=seed_list, help="S, A-B or A,B,C (default 1)")
    p.add_argument("--team", default=None, metavar="FILE",
                   help="a team file whose robots' capabilities are cycled over every team size (starts: the "
                        "default ones); default: today's uniform team")
    p.add_argument("--loss", type=probability, default=0.0, help="per-receiver loss probability (default 0)")
    p.add_argument("--range", type=non_negative, default=1500.0, help="radio range, px (default 1500)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=DEFAULT_MAX_TICKS,
                   help=f"horizon of every episode (default {DEFAULT_MAX_TICKS})")
    p.add_argument("--engine", choices=ENGINES, default="runtime",
                   help="runtime: real processes over Zenoh (default); sim: the in-process simulator")
    p.add_argument("--jobs", type=int_range(1, 256), default=2, help="episodes at once (default 2)")
    p.add_argument("--episode-timeout", type=non_negative, default=600.0,
                   help="bound on one episode, seconds (default 600)")
    p.add_argument("--out", default="runs/team_sweep", help="output folder (default runs/team_sweep)")
    p.add_argument("--list", action="store_true", help="print the episodes (status and key) and exit")
    return p


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    try:
        plan = build_plan(args)
    except UsageError as e:
        p.error(str(e))
    out = Path(args.out)
    if args.list:
        for ep in plan.episodes:
            print(f"{'done' if plan.finished(out, ep) else 'todo'} {ep.key}")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    todo = [ep for ep in plan.episodes if not plan.finished(out, ep)]
    print(f"team sweep: {len(plan.episodes)} episodes, {len(plan.episodes) - len(todo)} finished, running "
          f"{len(todo)} with {args.jobs} job{'s' if args.jobs != 1 else ''} ({args.engine}) into {out}/",
          flush=True)
    load0, t0 = _load(), time.monotonic()
    try:
        ran, failed = execute(out, plan, todo, args.jobs, args.episode_timeout)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    rows = table_rows(out, plan)
    stats = statistics(rows)
    command = f"{PROG} " + " ".join(sys.argv[1:] if argv is None else argv)
    team = plan.episodes[0].team if plan.episodes else "-"
    meta = {"command": command, "engine": args.engine, "team": team,
            "team_file": args.team, "loss": args.loss, "range": args.range, "max_ticks": args.max_ticks,
            "robots": list(args.robots), "seeds": list(args.seeds), "load": [load0, _load()],
            "wall_s": round(time.monotonic() - t0, 2), "ran": ran, "failed": len(failed),
            "episodes": len(plan.episodes)}
    write_json(out / "sweep.json", meta)
    write_table(out, rows)
    write_stats(out, stats)
    if stats:
        figure(stats, out / "figures" / FIGURE)
    report(out, stats, rows, meta)
    print(f"ran {ran} episodes in {time.monotonic() - t0:.1f} s; wrote {out}/table.parquet, table.csv, "
          f"stats.csv, report.md, figures/{FIGURE} ({len(rows)} rows)")
    for line in failed:
        print(f"{PROG}: episode failed: {line}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
