"""The sweep command: its flags, the plan they make, and the life of one invocation.

The sweeps (``loss_sweep``, ``range_sweep``, ``coverage``, ``team_sweep``) are thin front ends of
:func:`sweep_main`: each adds its grid's flags (``experiments.grids`` holds their defaults). One invocation
parses (bad input: one line, exit 2), plans, runs the episodes that are not finished
(``experiments.execute`` over a local pool or a Dask cluster, with the engine ``--engine``), then rebuilds
the table, curves, figures and report from the episode folders. Outputs in ``--out``: ``table.parquet`` and
``table.csv`` (one row per episode), ``curves.parquet`` (per episode per tick), ``figures/*.png``,
``report.md`` (``experiments.report``) and ``sweep.json`` (the grid, the engine and each invocation's
timing). See docs/experiments.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from experiments.cluster import CONNECT_TIMEOUT
from experiments.engines import DEFAULT_EPISODE_TIMEOUT, ENGINES, EngineSpec
from experiments.episodes import Episode, Plan, is_finished, read_json, shard_of, write_json
from experiments.execute import DiskFailed, Outcome, Terminated, execute, fmt_duration
from experiments.grids import (
    DEFAULT_OUT,
    DEFAULT_STRATEGIES,
    SWEEP_MODULES,
    SWEEP_TITLES,
    default_max_ticks,
    default_robots,
    maze_sets,
    team_rule,
)
from experiments.optimum.plans import add_plans_flag
from experiments.tables import CURVE_COLUMNS, gather, write_csv, write_parquet
from experiments.workers import Pool, PoolFailed
from swarm.flag_types import (
    Parser,
    add_list,
    add_record,
    int_range,
    non_negative,
    output_dir,
    seed_list,
    team_size,
)
from world.artifacts import disk_error
from world.mazesets import SET_TEXT as MAZE_SET_TEXT
from world.mazesets import expand

#: Exit statuses: a sweep with failed episodes or a lost cluster, Ctrl-C, and SIGTERM.
EXIT_FAILED, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 130, 143


class UsageError(Exception):
    """A bad flag or input: one line on stderr, exit status 2."""


def parse_shard(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r} is not I/N (e.g. 0/4)")
    i, n = int(m.group(1)), int(m.group(2))
    if n < 1 or not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"{text!r}: need N >= 1 and 0 <= I < N")
    return i, n


def scheduler_address(text: str) -> str:
    """A Dask scheduler address: ``tcp://HOST:PORT`` (or ``tls://``), or ``HOST:PORT`` for tcp."""
    t = text.strip()
    m = re.fullmatch(r"(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", t)
    if not m or not 0 < int(m.group(3)) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r} is not tcp://HOST:PORT")
    return t if m.group(1) else f"tcp://{t}"


def make_parser(prog: str, description: str, default_out: str, *, default_engine: str = "runtime",
                robots: tuple[int, ...] = (4,), max_ticks: int = 1000,
                mazes: tuple[str, ...] = ("paper",), teams: str = "file") -> Parser:
    """The flags every sweep takes (the sweep adds its grid's flags); ``robots``, ``max_ticks`` and ``mazes``
    (maze sets, :func:`default_mazes`) are the sweep's defaults, ``teams`` its team rule
    (experiments.teams)."""
    p = Parser(prog=prog, description=description)
    add_list(p, "--mazes", metavar="MAZE",
             help="maze names, files or sets (paper, train, eval, 32x32: world.mazesets), comma- or "
                  "space-separated (default: "
                  f"{' and '.join(MAZE_SET_TEXT[m] for m in mazes)})")
    p.set_defaults(maze_sets=tuple(mazes))
    add_list(p, "--strategies", metavar="STRATEGY",
             help="comma- or space-separated, each in any --strategy form: a built-in name (dfs, "
                  "memory-greedy, commrl, frontier, nearest, utility, minpos, auction), "
                  "package.module:Class, path/to/file.py:Class or an entry point (default: dfs,"
                  "memory-greedy,commrl, then the extra baselines frontier,nearest,utility,minpos,auction)")
    add_plans_flag(p)
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="a strategy parameter (repeatable), applied to every strategy of the sweep that "
                        "declares it; a KEY no strategy declares is an error (docs/strategies.md lists them)")
    add_list(p, "--seeds", int, parse=seed_list, default=[1], metavar="SEEDS",
             help="seeds: S (that seed), A-B (a range) or A,B,C, comma- or space-separated (default 1)")
    sizes = ",".join(map(str, robots))
    add_list(p, "--robots", team_size, default=list(robots), metavar="N",
             help=f"team sizes, comma- or space-separated: an axis of the grid (default {sizes})")
    p.add_argument("--team", default=None, metavar="FILE",
                   help="a heterogeneous team for every episode (TOML or JSON, docs/teams.md): "
                        + ("robot i of a team of n takes the capabilities of the file's robot i mod m and "
                           "its default start" if teams == "cycle" else
                           "used as it is, so it must hold --robots robots")
                        + "; default: the default uniform team")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=max_ticks,
                   help=f"horizon in ticks: an episode ends at 99%% coverage or here (default {max_ticks})")
    p.add_argument("--fixed-horizon", action="store_true",
                   help="run every episode to --max-ticks even after 99%% coverage (the horizon column says "
                        "fixed)")
    p.add_argument("--out", type=output_dir, default=default_out,
                   help=f"output folder, made if missing (default {default_out})")
    p.add_argument("--jobs", type=int_range(1, 256), default=None,
                   help="episodes run at once on this machine (default 2; not with --scheduler, where the "
                        "workers' threads decide)")
    p.add_argument("--shard", type=parse_shard, default=None, metavar="I/N",
                   help="run only shard I of N (0-based) of the key-sorted episode list")
    add_record(p, False)
    p.add_argument("--episode-timeout", type=non_negative, default=DEFAULT_EPISODE_TIMEOUT, metavar="S",
                   help=f"bound on one runtime episode, seconds (default {DEFAULT_EPISODE_TIMEOUT:g})")
    p.add_argument("--list", action="store_true", help="print the episodes (key and done/todo) and exit")
    p.add_argument("--engine", choices=sorted(ENGINES), default=default_engine,
                   help="runtime: real processes over Zenoh, started once per worker and team size and "
                        "reused (a persistent swarm); sim: the in-process simulator; both give the same "
                        f"results in every deterministic column (default {default_engine})")
    p.add_argument("--fresh-processes", action="store_true",
                   help="runtime: start new processes for every episode (the way before persistent swarms; "
                        "for comparison: same results, slower)")
    p.add_argument("--oversubscribe", action="store_true",
                   help="runtime: start the episodes even if --jobs teams of the largest --robots need more "
                        "processes or memory than this machine has (swarm.launch.capacity, as swarm.run's "
                        "--oversubscribe)")
    p.add_argument("--scheduler", type=scheduler_address, default=None, metavar="tcp://HOST:PORT",
                   help="run the episodes on this Dask scheduler's workers "
                        f"(pip install 'mazeswarm[cluster]'; docs/experiments.md); one that does not answer "
                        f"within {CONNECT_TIMEOUT:g} s fails the sweep (one line, exit 1)")
    return p


def sweep_parser(sweep: str, doc: str) -> Parser:
    return make_parser(f"python -m {SWEEP_MODULES[sweep]}", doc.strip().splitlines()[0], DEFAULT_OUT[sweep],
                       robots=default_robots(sweep), max_ticks=default_max_ticks(sweep),
                       mazes=maze_sets(sweep), teams=team_rule(sweep))


def default_mazes(sets: tuple[str, ...]) -> list[str]:
    """The maze names of maze sets (world.mazesets: ``paper``, ``train``, ``eval``, ``32x32``)."""
    return expand(sets)


def build_plan(sweep: str, args: argparse.Namespace, losses: list[float], ranges: list[float]) -> Plan:
    """Resolve names into a plan.

    Raises:
        UsageError: An unknown maze or strategy, a parameter no strategy declares or a bad value, robots that
            do not fit, a team file that does not make a run on every maze and team size, an option the
            engine does not have.
    """
    from experiments.teams import TeamError, TeamSource
    from swarm.config import ConfigError, resolve_run
    from swarm.robot.strategies import StrategyError, load
    from swarm.robot.strategy import check_params, parse_param_args
    from world.maze import MazeError, load_maze

    if args.record and not ENGINES[args.engine].records:
        raise UsageError(f"--record: the {args.engine} engine writes no recording (use --engine runtime)")
    if args.fresh_processes and args.engine != "runtime":
        raise UsageError("--fresh-processes: only the runtime engine starts processes")
    if args.scheduler and args.jobs is not None:
        raise UsageError("--jobs: with --scheduler the workers' threads decide (dask worker --nthreads)")
    try:
        params = parse_param_args(args.param)
    except StrategyError as e:
        raise UsageError(str(e)) from None
    classes = {}
    for s in args.strategies or DEFAULT_STRATEGIES:
        try:
            classes[s] = load(s)
        except StrategyError as e:
            raise UsageError(f"--strategies: {e}") from None
    declared = {k for cls in classes.values() for k in cls.PARAMS}
    if unknown := sorted(set(params) - declared):
        known = ", ".join(sorted(declared)) or "none"
        raise UsageError(f"--param {unknown[0]}: no strategy of the sweep declares it (declared: {known})")
    robots = tuple(dict.fromkeys(args.robots))
    source = None
    if args.team:
        try:
            source = TeamSource.read(args.team, team_rule(sweep))
            source.check_sizes(robots)
        except TeamError as e:
            raise UsageError(f"--team: {e}") from None
    mazes, ids, loaded = [], [], []
    for m in default_mazes(tuple(args.mazes or args.maze_sets)):
        try:
            maze = load_maze(m)
        except MazeError as e:
            raise UsageError(f"--mazes: {e}") from None
        if max(robots) > maze.width * maze.height:
            raise UsageError(f"--robots: {max(robots)} robots do not fit in the {maze.width}x{maze.height} "
                             f"maze {maze.name}")
        if maze.maze_id not in ids:
            shipped = maze.source.startswith("package:")
            mazes.append(maze.name if shipped else str(Path(maze.source).resolve()))
            ids.append(maze.maze_id)
            loaded.append(maze)
    specs, labels = [], []
    for s, cls in classes.items():
        own = {k: v for k, v in params.items() if k in cls.PARAMS}
        try:
            check_params(cls, own)
            cfg = resolve_run(loaded[0], s, params=own, robots=robots[0], max_ticks=args.max_ticks)
        except (StrategyError, ConfigError) as e:
            raise UsageError(f"--param: {e}") from None
        if cfg.strategy not in labels:  # dfs and dfs-v1 are one strategy
            specs.append(cfg.strategy_spec)
            labels.append(cfg.strategy)
    if source is not None:  # a team that does not make a run fails now, naming the maze, not in episode 1000
        for maze in loaded:
            for n in robots:
                team, name = source.for_size(n)
                try:
                    resolve_run(maze, specs[0], robots=n, team=team, team_name=name)
                except ConfigError as e:
                    raise UsageError(f"--team: on {maze.name} with {n} robots: {e}") from None
    return Plan(sweep=sweep, mazes=tuple(mazes), maze_ids=tuple(ids), strategies=tuple(specs),
                labels=tuple(labels), params=tuple(sorted(params.items())),
                losses=tuple(dict.fromkeys(float(x) for x in losses)),
                ranges=tuple(dict.fromkeys(float(x) for x in ranges)), seeds=tuple(args.seeds),
                robots=robots, max_ticks=args.max_ticks, fixed_horizon=args.fixed_horizon,
                record=args.record, team_file=source.path if source else None,
                team_rule=source.rule if source else "file",
                team_ids=tuple(source.planned_id(n) for n in robots) if source else ())


def write_outputs(out: Path, rows: list[dict], curves: list[dict] | None, meta: dict,
                  plans: dict | None = None) -> None:
    """Table (Parquet + CSV), curves, figures and report into ``out``; ``plans`` (a checked plans.json,
    ``--plans``): the report gets the optimality gap."""
    from experiments.report import build_report

    out.mkdir(parents=True, exist_ok=True)
    write_parquet(out / "table.parquet", rows)
    write_csv(out / "table.csv", rows)
    if curves is not None:
        write_parquet(out / "curves.parquet", curves, CURVE_COLUMNS)
    build_report(rows, curves, out, meta, plans=plans)


def open_pool(args: argparse.Namespace) -> Pool:
    """The pool the flags ask for: a Dask cluster (``--scheduler``) or this machine's threads or processes.

    Raises:
        experiments.cluster.ClusterUnavailable: Dask is missing or the scheduler cannot be reached.
    """
    spec = EngineSpec(args.engine, record=args.record, episode_timeout=args.episode_timeout,
                      log_dir=None if args.scheduler else str(Path(args.out).resolve() / "swarm-logs"),
                      fresh_processes=args.fresh_processes)
    if args.scheduler:
        from experiments.cluster import ClusterPool

        return ClusterPool(args.scheduler, spec)
    from experiments.workers import local_pool

    return local_pool(spec, args.jobs or 2)


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def check_capacity(args: argparse.Namespace, plan: Plan) -> None:
    """Refuse a runtime sweep whose ``--jobs`` teams of its largest size this machine cannot hold
    (swarm.launch.capacity, the rule of ``swarm.run``); not for the simulator, nor on a cluster (whose
    workers' machines are not this one).

    Raises:
        UsageError: One line; ``--oversubscribe`` skips the check.
    """
    if args.engine != "runtime" or args.scheduler or args.oversubscribe:
        return
    from swarm.launch.capacity import CapacityError, check_team

    try:
        check_team(max(plan.robots), concurrent=args.jobs or 2)
    except CapacityError as e:
        raise UsageError(f"--robots: {e}") from None


def plan_from_args(p: Parser, sweep: str, argv: list[str] | None,
                   grid: Callable) -> tuple[argparse.Namespace, Plan, list[Episode]]:
    """Parse, plan and pick this shard's episodes; bad input exits 2 (one line).

    ``grid(parser)`` adds the sweep's grid flags and returns ``resolve(args) -> (losses, ranges)``.
    """
    from swarm.config import ConfigError

    resolve_grid = grid(p)
    args = p.parse_args(argv)
    try:
        losses, ranges = resolve_grid(args)
        plan = build_plan(sweep, args, losses, ranges)
        if args.scheduler:
            from experiments.cluster import ClusterUnavailable, require_dask

            try:
                require_dask()
            except ClusterUnavailable as e:
                raise UsageError(str(e)) from None
        everything = plan.episodes()
        if not args.list:
            check_capacity(args, plan)
    except (UsageError, ConfigError) as e:
        p.error(str(e))
    mine = shard_of(everything, *args.shard) if args.shard else everything
    return args, plan, mine


def sweep_main(sweep: str, doc: str, argv: list[str] | None, grid: Callable) -> int:
    """The whole life of one sweep command. ``grid(parser) -> callable(args) -> (losses, ranges)``."""
    p = sweep_parser(sweep, doc)
    args, plan, mine = plan_from_args(p, sweep, argv, grid)
    out = Path(args.out)
    if args.list:
        for ep in mine:
            print(f"{'done' if is_finished(out, ep, args.engine) else 'todo'} {ep.key}")
        return 0
    command = f"{p.prog} " + " ".join(sys.argv[1:] if argv is None else argv)
    # SIGTERM stops the sweep as Ctrl-C does: every process it started ends by pid, nothing is left behind.
    # (Only the main thread may set a handler; a sweep run from another thread keeps the process's own.)
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if main else None
    try:
        status, rows, curves, meta = run_sweep(p.prog, args, plan, mine, out, command)
        if status in (0, EXIT_FAILED) and meta is not None:
            write_outputs(out, rows, curves, meta, args.plans)
            print(f"wrote {out}/table.parquet, table.csv, report.md, figures/ ({len(rows)} rows)")
        return status
    except KeyboardInterrupt as e:  # outside the episode loop (which handles its own): nothing is half-written
        if isinstance(e, Terminated):
            print(f"{p.prog}: terminated (SIGTERM); processes stopped; run the same command again to resume",
                  file=sys.stderr)
            return EXIT_TERMINATED
        print(f"{p.prog}: interrupted; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout closed (e.g. piped into head): what finished is on disk
        sys.stdout = open(os.devnull, "w")
        print(f"{p.prog}: stdout was closed; run the same command again to resume", file=sys.stderr)
        return EXIT_FAILED
    except OSError as e:  # the disk (full, read-only) while writing sweep.json, the table or the report
        if (why := disk_error(e, out)) is None:
            raise
        print(f"{p.prog}: {why}; make room and run the same command again to resume", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)


def _terminated(signum, frame) -> None:  # noqa: ARG001
    raise Terminated()


def run_sweep(prog: str, args: argparse.Namespace, plan: Plan, mine: list[Episode], out: Path,
              command: str) -> tuple[int, list[dict], list[dict], dict | None]:
    """Run the episodes of ``mine`` not yet finished, record the invocation in ``sweep.json`` and gather the
    table. Returns (exit status, rows, curves, meta); meta is None when nothing should be written."""
    from experiments.cluster import ClusterUnavailable

    # By team size first: a worker's persistent swarm restarts only when the size changes.
    todo = sorted((ep for ep in mine if not is_finished(out, ep, args.engine)),
                  key=lambda e: (e.config.robots, e.key))
    try:
        pool = open_pool(args) if todo else None
    except ClusterUnavailable as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return EXIT_FAILED, [], [], None
    try:
        return _run(prog, args, plan, mine, todo, out, command, pool)
    finally:
        if pool is not None:
            pool.close()


def normalised_plan(plan_json: dict | None) -> dict | None:
    """A sweep.json's plan as this version writes it (an older one's single ``robots`` becomes a list), or
    None when it is not a plan this version reads."""
    if not isinstance(plan_json, dict):
        return None
    try:
        return json.loads(json.dumps(Plan.from_json(plan_json).to_json()))
    except (KeyError, TypeError, ValueError):
        return None


def _run(prog, args, plan: Plan, mine: list[Episode], todo: list[Episode], out: Path, command: str,
         pool: Pool | None) -> tuple[int, list[dict], list[dict], dict | None]:
    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / "sweep.json"
    old = read_json(meta_path) or {}
    meta = {"plan": plan.to_json(), "shard": list(args.shard) if args.shard else None, "episodes": len(mine),
            "engine": args.engine, "fresh_processes": bool(args.fresh_processes), "scheduler": args.scheduler,
            "command": command, "runs": []}
    # History of invocations of this sweep (and shard) in this folder; compared as JSON (tuples -> lists),
    # an older sweep.json's plan read as this version reads it.
    if json.loads(json.dumps([meta["plan"], meta["shard"]])) == [normalised_plan(old.get("plan")),
                                                                old.get("shard")]:
        meta["runs"] = old.get("runs", [])
    where = pool.where if pool is not None else f"{args.jobs or 2} jobs"
    shard_txt = f", shard {args.shard[0]}/{args.shard[1]}: {len(mine)}" if args.shard else ""
    print(f"{SWEEP_TITLES[plan.sweep].lower()}: {plan.describe()}{shard_txt}; {len(mine) - len(todo)} "
          f"finished, running {len(todo)} with {where} (engine {args.engine}) into {out}/", flush=True)
    write_json(meta_path, meta)
    load0 = _load()
    lost = None
    try:
        res = execute(out, todo, pool, args.engine, desc=plan.sweep) if todo else Outcome()
    except PoolFailed as e:
        res, lost = Outcome(), str(e)
    except DiskFailed as e:  # sweep.json cannot be written either: one line, what finished stays finished
        done = sum(is_finished(out, ep, args.engine) for ep in mine)
        print(f"{prog}: {e}; {done} of {len(mine)} episodes finished; make room and run the same command "
              f"again to resume", file=sys.stderr)
        return EXIT_FAILED, [], [], None
    res.skipped = len(mine) - len(todo)
    started = time.localtime(time.time() - res.wall_s)
    meta["runs"].append({"started": time.strftime("%Y-%m-%dT%H:%M:%S%z", started), "engine": args.engine,
                         "fresh_processes": bool(args.fresh_processes), "scheduler": args.scheduler,
                         "where": where, "ran": res.ran, "skipped": res.skipped,
                         "failed": len(res.failed), "interrupted": res.interrupted, "jobs": args.jobs or 2,
                         "wall_s": round(res.wall_s, 2), "cpus": os.cpu_count(), "load_before": load0,
                         "load_after": _load()})
    write_json(meta_path, meta)
    if lost is not None:
        unfinished = [ep.key for ep in mine if not is_finished(out, ep, args.engine)]
        print(f"{prog}: {lost}; {not_run_line(unfinished, len(mine), 0)}; run the same command again to resume",
              file=sys.stderr)
        return EXIT_FAILED, [], [], None
    if res.interrupted:
        done = sum(is_finished(out, ep, args.engine) for ep in mine)
        how = "terminated (SIGTERM)" if res.terminated else "interrupted"
        print(f"{prog}: {how}: {done} of {len(mine)} episodes finished, every process stopped; run the same "
              f"command again to resume", file=sys.stderr)
        return (EXIT_TERMINATED if res.terminated else EXIT_INTERRUPTED), [], [], None
    rows, curves = gather(out, plan.sweep, mine, args.engine)
    rate = f" ({60 * res.ran / res.wall_s:.1f} episodes/min)" if res.ran and res.wall_s > 0 else ""
    print(f"ran {res.ran} episodes in {fmt_duration(res.wall_s)}{rate}")
    # Counted from the folders, not from what the pool reported: an attempt a lost cluster never resolved
    # (or resolved as cancelled) is not run, and the sweep must not end as if it were.
    unfinished = [ep.key for ep in mine if not is_finished(out, ep, args.engine)]
    if res.failed or unfinished:
        print(f"{prog}: {not_run_line(unfinished, len(mine), len(res.failed))}; run the same command again "
              f"to run them", file=sys.stderr)
        return EXIT_FAILED, rows, curves, meta
    return 0, rows, curves, meta


def not_run_line(unfinished: list[str], total: int, failed: int, show: int = 5) -> str:
    """``N of M episodes not run (K failed, see failed.txt in their folders): key, key, ... and J more``."""
    keys = ", ".join(unfinished[:show]) + (f" and {len(unfinished) - show} more" if len(unfinished) > show else "")
    why = f" ({failed} failed, see failed.txt in their folders)" if failed else ""
    return f"{max(len(unfinished), failed)} of {total} episodes not run{why}: {keys or '-'}"
