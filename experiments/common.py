"""What the three sweeps share: the episode grid, resumable parallel execution, the tidy table, sharding.

A sweep is a list of episodes, each one real multi-process run (``swarm.launch.run``: world + netem + one
process per robot over Zenoh) into ``<out>/episodes/<episode key>/``. The episode key names every setting that
changes a result (maze id with its content hash, strategy id, loss, range, seed, robots, max ticks), so an
episode is *finished* when its ``summary.json`` exists, carries no ``error`` and matches that configuration;
running the same command again skips finished episodes and runs the rest. The table is always rebuilt from the
episode folders, so an interrupted, resumed or sharded sweep loses nothing.

Outputs of a sweep in ``--out``: ``table.parquet`` and ``table.csv`` (one row per episode, DESIGN section 6
names), ``curves.parquet`` (coverage and overlap per episode per tick, from each ``metrics.csv``),
``figures/*.png``, ``report.md`` (``experiments.report``) and ``sweep.json`` (the grid and each invocation's
timing).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

from swarm.cli import Parser, int_range, non_negative

# The paper's three strategies, then the extra baseline it does not compare with (marked in figures, report).
PAPER_STRATEGIES = ("dfs-v1", "memory-greedy-v1", "commrl-v1")
EXTRA_STRATEGIES = ("frontier-v1",)
DEFAULT_STRATEGIES = ("dfs", "memory-greedy", "commrl", "frontier")

# The paper's grids (Experimental Evaluation): loss "from 1 to 10%" at 1500 px; range "from 1500 to 500".
DEFAULT_LOSSES = tuple(k / 100 for k in range(1, 11))
DEFAULT_RANGES = (500.0, 750.0, 1000.0, 1250.0, 1500.0)
# The paper states no loss for its main results or the range ablation. Its setup lists range, delay and
# bandwidth and otherwise "standard CORE wireless network configurations"; the reference scenario
# (shared/core/maze.xml) sets error 0.0, which is also CORE's default. So 0 unless --loss says otherwise.
DEFAULT_LOSS = 0.0
DEFAULT_RANGE = 1500.0

SWEEP_TITLES = {"loss": "Packet loss sweep", "range": "Communication range sweep", "coverage": "Coverage"}
SWEEP_MODULES = {"loss": "experiments.loss_sweep", "range": "experiments.range_sweep",
                 "coverage": "experiments.coverage"}
DEFAULT_OUT = {"loss": "runs/loss_sweep", "range": "runs/range_sweep", "coverage": "runs/coverage"}

COMM_COLUMNS = ("msgs_tx", "bytes_tx", "msgs_sent", "msgs_delivered", "msgs_dropped_loss",
                "msgs_dropped_range", "bytes_sent", "bytes_delivered", "bytes_dropped_loss", "bytes_dropped_range")
# (column, type) of the tidy table, in order. "i" int, "f" float, "s" string; ticks_to_* may be null.
TABLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("sweep", "s"), ("episode", "s"),
    ("maze", "s"), ("maze_id", "s"), ("strategy", "s"), ("loss", "f"), ("range", "f"), ("seed", "i"),
    ("robots", "i"), ("max_ticks", "i"),
    ("ticks", "i"), ("end", "s"), ("reachable", "i"), ("covered", "i"),
    ("ticks_to_33", "i"), ("ticks_to_66", "i"), ("ticks_to_99", "i"),
    ("coverage_at_100", "f"), ("coverage_at_400", "f"), ("overlap_at_100", "f"), ("overlap_at_400", "f"),
    ("coverage", "f"), ("overlap", "f"),
    # coverage(t) and overlap(t) averaged over ticks 0..max_ticks, the final state carried past the episode's
    # end: one reading of the paper's "average coverage percentage" (docs/experiments.md)
    ("coverage_avg", "f"), ("overlap_avg", "f"),
    *((c, "i") for c in COMM_COLUMNS),
    ("failed_robots", "i"),
    ("wall_s", "f"),     # world's tick loop, tick 0 to the end (summary.json)
    ("episode_s", "f"),  # the whole episode as the sweep saw it: process start-up, join, ticks, shutdown
)
TIMING_COLUMNS = ("wall_s", "episode_s")  # the only columns that differ between two runs of one sweep
CURVE_COLUMNS: tuple[tuple[str, str], ...] = (("episode", "s"), ("strategy", "s"), ("tick", "i"),
                                             ("coverage", "f"), ("overlap", "f"))
# What must match between an episode's summary.json and its configuration for it to count as finished.
CONFIG_FIELDS = ("maze_id", "strategy", "loss", "range", "seed", "robots", "max_ticks", "profile")


class UsageError(Exception):
    """A bad flag or input: one line on stderr, exit status 2."""


# ------------------------------------------------------------------------------------------------ episodes

@dataclass(frozen=True)
class Episode:
    """One real run of the grid. ``maze`` is what the launcher gets (a shipped name or an absolute path)."""

    maze: str
    maze_name: str
    maze_id: str
    strategy: str
    loss: float
    range: float
    seed: int
    robots: int
    max_ticks: int
    profile: str = "paper"

    @property
    def key(self) -> str:
        """The folder name: every setting that changes the result, exactly (floats by repr)."""
        mid = re.sub(r"[^A-Za-z0-9._-]", "_", self.maze_id)
        return (f"{mid}__{self.strategy}__loss{float(self.loss)!r}__range{float(self.range)!r}"
                f"__seed{self.seed}__n{self.robots}__t{self.max_ticks}")

    def expected(self) -> dict[str, Any]:
        return {"maze_id": self.maze_id, "strategy": self.strategy, "loss": float(self.loss),
                "range": float(self.range), "seed": self.seed, "robots": self.robots,
                "max_ticks": self.max_ticks, "profile": self.profile}

    def matches(self, summary: dict) -> bool:
        """Whether ``summary`` is a completed run of exactly this configuration."""
        if "error" in summary or summary.get("end") in (None, "error"):
            return False
        return all(summary.get(k) == v for k, v in self.expected().items())


@dataclass(frozen=True)
class Plan:
    """The grid of one sweep (what ``sweep.json`` records; shards of one sweep share it)."""

    sweep: str
    mazes: tuple[str, ...]      # launcher strings
    maze_names: tuple[str, ...]
    maze_ids: tuple[str, ...]
    strategies: tuple[str, ...]
    losses: tuple[float, ...]
    ranges: tuple[float, ...]
    seeds: tuple[int, ...]
    robots: int
    max_ticks: int
    record: bool = False
    profile: str = "paper"

    def episodes(self) -> list[Episode]:
        """Every episode of the grid, sorted by key (the order sharding and the table use)."""
        eps = {Episode(m, n, i, s, loss, rng, seed, self.robots, self.max_ticks, self.profile)
               for m, n, i in zip(self.mazes, self.maze_names, self.maze_ids) for s in self.strategies
               for loss in self.losses for rng in self.ranges for seed in self.seeds}
        return sorted(eps, key=lambda e: e.key)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> "Plan":
        fields = {k: d[k] for k in cls.__dataclass_fields__}
        for k in ("mazes", "maze_names", "maze_ids", "strategies", "losses", "ranges", "seeds"):
            fields[k] = tuple(fields[k])
        return cls(**fields)

    def describe(self) -> str:
        n = len(self.episodes())
        def n_of(k: int, what: str) -> str:
            if k == 1:
                return f"{k} {what}"
            return f"{k} {what[:-1]}ies" if what.endswith("y") else f"{k} {what}s"

        parts = [n_of(len(self.mazes), "maze"), n_of(len(self.strategies), "strategy")]
        if self.sweep == "loss":
            parts.append(n_of(len(self.losses), "loss level"))
        elif self.sweep == "range":
            parts.append(n_of(len(self.ranges), "range"))
        parts.append(n_of(len(self.seeds), "seed"))
        return f"{n} episodes ({' x '.join(parts)})"


def shard_of(episodes: list[Episode], i: int, n: int) -> list[Episode]:
    """Shard ``i`` of ``n`` (0-based): every n-th episode of the key-sorted list, starting at index i."""
    return [e for k, e in enumerate(sorted(episodes, key=lambda e: e.key)) if k % n == i]


def episode_dir(out: Path, ep: Episode) -> Path:
    return out / "episodes" / ep.key


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def is_finished(out: Path, ep: Episode) -> bool:
    d = episode_dir(out, ep)
    if (d / "failed.txt").exists():
        return False
    s = read_json(d / "summary.json")
    return s is not None and ep.matches(s)


# -------------------------------------------------------------------------------------------- command line

def _split(values: Iterable[str]) -> list[str]:
    out: list[str] = []
    for v in values:
        out += [x for x in v.split(",") if x.strip()]
    return [x.strip() for x in out]


def _dedupe(xs: Iterable) -> list:
    seen, out = set(), []
    for x in xs:
        if x not in seen:
            seen.add(x)
            out.append(x)
    return out


def parse_list(kind):
    """An argparse type: a comma-separated list of ``kind`` values."""
    def parse(text: str) -> list:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError("empty list")
        return [kind(t) for t in items]

    parse.__name__ = f"comma-separated list of {getattr(kind, '__name__', 'values')}"
    return parse


def parse_seeds(text: str) -> list[int]:
    """``N`` = seeds 1..N; ``A-B`` = seeds A..B; ``A,B,C`` = those seeds."""
    try:
        if "," in text:
            seeds = [int(t) for t in text.split(",") if t.strip()]
        elif "-" in text.strip()[1:]:
            a, b = text.split("-", 1)
            seeds = list(range(int(a), int(b) + 1))
        else:
            n = int(text)
            if n < 1:
                raise argparse.ArgumentTypeError(f"{text} seeds: give at least 1")
            seeds = list(range(1, n + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not N, A-B or A,B,C") from None
    if not seeds or any(s < 0 or s >= 2**63 for s in seeds):
        raise argparse.ArgumentTypeError(f"{text!r} gives no valid seeds (each in [0, 2^63))")
    return _dedupe(seeds)


def parse_shard(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r} is not I/N (e.g. 0/4)")
    i, n = int(m.group(1)), int(m.group(2))
    if n < 1 or not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"{text!r}: need N >= 1 and 0 <= I < N")
    return i, n


def make_parser(sweep: str, doc: str) -> Parser:
    """The flags every sweep takes; each sweep adds its grid's flags."""
    p = Parser(prog=f"python -m {SWEEP_MODULES[sweep]}", description=doc.strip().splitlines()[0])
    p.add_argument("--mazes", nargs="+", default=None, metavar="MAZE",
                   help="maze names or files, comma- or space-separated (default: the 17 paper mazes)")
    p.add_argument("--strategies", nargs="+", default=None, metavar="STRATEGY",
                   help="comma- or space-separated (default: dfs,memory-greedy,commrl and frontier, the "
                        "extra baseline)")
    p.add_argument("--seeds", type=parse_seeds, default=[1],
                   help="N (seeds 1..N), A-B or A,B,C (default 1: seed 1)")
    p.add_argument("--robots", type=int_range(1, 4096), default=4)
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000)
    p.add_argument("--out", default=DEFAULT_OUT[sweep], help=f"output folder (default {DEFAULT_OUT[sweep]})")
    p.add_argument("--jobs", type=int_range(1, 256), default=2, help="episodes run at once (default 2)")
    p.add_argument("--shard", type=parse_shard, default=None, metavar="I/N",
                   help="run only shard I of N (0-based) of the key-sorted episode list")
    p.add_argument("--record", action="store_true", help="also write each episode's Rerun recording")
    p.add_argument("--timeout", type=non_negative, default=600.0, help="bound on one episode, seconds")
    p.add_argument("--list", action="store_true", help="print the episodes (key and status) and exit")
    return p


def build_plan(sweep: str, args: argparse.Namespace, losses: list[float], ranges: list[float]) -> Plan:
    """Resolve names into a plan; UsageError for anything unknown."""
    from swarm.robot.strategies import resolve
    from world.maze import PAPER_MAZES, MazeError, load_maze

    maze_args = _split(args.mazes) if args.mazes else list(PAPER_MAZES)
    strat_args = _split(args.strategies) if args.strategies else list(DEFAULT_STRATEGIES)
    if not maze_args:
        raise UsageError("--mazes: empty list")
    if not strat_args:
        raise UsageError("--strategies: empty list")
    strategies = []
    for s in strat_args:
        try:
            strategies.append(resolve(s))
        except ValueError as e:
            raise UsageError(f"--strategies: {e}") from None
    mazes, names, ids = [], [], []
    for m in maze_args:
        try:
            maze = load_maze(m)
        except MazeError as e:
            raise UsageError(f"--mazes: {e}") from None
        if args.robots > maze.width * maze.height:
            raise UsageError(f"--robots: {args.robots} robots do not fit in the {maze.width}x{maze.height} "
                             f"maze {maze.name}")
        if maze.maze_id in ids:
            continue
        spec = maze.name if maze.source.startswith("package:") else str(Path(maze.source).resolve())
        mazes.append(spec)
        names.append(maze.name)
        ids.append(maze.maze_id)
    return Plan(sweep=sweep, mazes=tuple(mazes), maze_names=tuple(names), maze_ids=tuple(ids),
                strategies=tuple(_dedupe(strategies)), losses=tuple(_dedupe(float(x) for x in losses)),
                ranges=tuple(_dedupe(float(x) for x in ranges)), seeds=tuple(args.seeds), robots=args.robots,
                max_ticks=args.max_ticks, record=args.record)


# ------------------------------------------------------------------------------------------------- execution

@dataclass
class Outcome:
    ran: int = 0
    skipped: int = 0
    failed: list[tuple[str, str]] = field(default_factory=list)  # (episode key, one-line reason)
    interrupted: bool = False
    wall_s: float = 0.0


class Progress:
    """A tqdm bar (episodes done, rate, ETA) on a terminal; elsewhere (CI, cluster logs) a plain line on
    stdout every 5% of the episodes, so logs stay readable and stderr keeps only errors."""

    def __init__(self, total: int, desc: str, enabled: bool = True) -> None:
        self.total, self.desc, self.enabled = total, desc, enabled
        self.n, self.t0, self.next_line = 0, time.monotonic(), 0
        self.tty = sys.stderr.isatty()
        self.bar = None
        if enabled and self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="ep", file=sys.stderr, dynamic_ncols=True,
                            smoothing=0.1)

    def update(self, k: int, failed: int) -> None:
        self.n += k
        if self.bar is not None:
            self.bar.update(k)
            if failed:
                self.bar.set_postfix_str(f"failed {failed}")
        elif self.enabled and k and (self.n >= self.next_line or self.n == self.total):
            self.next_line = self.n + max(1, self.total // 20)
            dt = time.monotonic() - self.t0
            rate = self.n / dt if dt > 0 else 0.0
            eta = (self.total - self.n) / rate if rate > 0 else 0.0
            try:
                print(f"{self.desc}: {self.n}/{self.total} episodes, {60 * rate:.1f}/min, elapsed "
                      f"{fmt_duration(dt)}, ETA {fmt_duration(eta)}"
                      + (f", {failed} failed" if failed else ""),
                      flush=True)
            except OSError:  # stdout closed (e.g. piped into head): keep running, stop printing progress
                self.enabled = False

    def write(self, line: str, file=sys.stderr) -> None:
        if self.bar is not None:
            self.bar.write(line, file=file)
        else:
            print(line, file=file, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_episode(out: Path, ep: Episode, record: bool, timeout: float) -> dict:
    """One real multi-process episode into its folder; returns its summary. Raises on failure."""
    from swarm.launch import RunFailed, run, spec_of

    d = episode_dir(out, ep)
    d.mkdir(parents=True, exist_ok=True)
    (d / "failed.txt").unlink(missing_ok=True)
    (d / "episode.json").unlink(missing_ok=True)
    spec = spec_of(d, maze=ep.maze, strategy=ep.strategy, robots=ep.robots, loss=ep.loss, range=ep.range,
                   seed=ep.seed, max_ticks=ep.max_ticks, profile=ep.profile, record=record, timeout=timeout)
    t0 = time.monotonic()
    try:
        summary = run(spec)
        if not ep.matches(summary):
            why = summary.get("error") or "config differs"
            raise RunFailed(f"summary.json does not match the episode ({why})")
    except BaseException as e:
        reason = " ".join(str(e).split()) or type(e).__name__
        (d / "failed.txt").write_text(reason + "\n")
        raise
    write_json(d / "episode.json", {"episode": ep.key, "episode_s": round(time.monotonic() - t0, 3),
                                    "run_id": spec.run_id, "config": ep.expected(), "record": record})
    return summary


def execute(out: Path, todo: list[Episode], jobs: int, record: bool, timeout: float, desc: str,
            progress: bool = True) -> Outcome:
    """Run ``todo`` with ``jobs`` episodes at a time, a progress bar, and a clean stop on Ctrl-C.

    Episodes are submitted one at a time as slots free up, so an interrupt stops scheduling at once; the
    episodes already running are then waited for (Ctrl-C in a terminal also reaches their processes, which end
    within a second; ``swarm.launch.run`` stops every child it started by pid in any case).
    """
    res = Outcome()
    t0 = time.monotonic()
    pending = iter(todo)
    running: dict[Future, Episode] = {}
    stop = threading.Event()
    bar = Progress(len(todo), desc, enabled=progress and bool(todo))

    def collect(done: Iterable[Future]) -> None:
        for f in done:
            ep = running.pop(f)
            exc = f.exception()
            if exc is None:
                res.ran += 1
            elif not stop.is_set():
                reason = " ".join(str(exc).split()) or type(exc).__name__
                res.failed.append((ep.key, reason))
                bar.write(f"episode {ep.key} failed: {reason}", file=sys.stderr)
            bar.update(1 if exc is None else 0, len(res.failed))

    pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="episode")
    try:
        while True:
            while len(running) < jobs and not stop.is_set():
                ep = next(pending, None)
                if ep is None:
                    break
                running[pool.submit(run_episode, out, ep, record, timeout)] = ep
            if not running:
                break
            done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
            collect(done)
    except KeyboardInterrupt:
        stop.set()
        res.interrupted = True
        while running:  # wait for the running episodes to end; a second Ctrl-C does not abandon them
            try:
                done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
                collect(done)
            except KeyboardInterrupt:
                continue
    finally:
        pool.shutdown(wait=True)
        bar.close()
    res.wall_s = time.monotonic() - t0
    return res


# --------------------------------------------------------------------------------------------------- tables

def time_average(curve: list[dict], max_ticks: int, metric: str) -> float | None:
    """Mean of ``metric`` over ticks 0..max_ticks, each tick's value carried until the next row (and past the
    episode's end)."""
    pts = sorted((c["tick"], c[metric]) for c in curve if c["tick"] <= max_ticks)
    if not pts:
        return None
    total = 0.0
    for (t, v), (t_next, _) in zip(pts, pts[1:] + [(max_ticks + 1, None)]):
        total += v * (t_next - t)
    return total / (max_ticks + 1 - pts[0][0])


def table_row(sweep: str, ep: Episode, summary: dict, meta: dict | None,
              curve: list[dict] | None = None) -> dict:
    comm = summary.get("comm", {})
    row: dict[str, Any] = {"sweep": sweep, "episode": ep.key, "maze": summary.get("maze", ep.maze_name),
                           "maze_id": ep.maze_id, "strategy": ep.strategy, "loss": float(ep.loss),
                           "range": float(ep.range), "seed": ep.seed, "robots": ep.robots,
                           "max_ticks": ep.max_ticks}
    for k in ("ticks", "end", "reachable", "covered", "ticks_to_33", "ticks_to_66", "ticks_to_99",
              "coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400", "coverage", "overlap",
              "wall_s"):
        row[k] = summary.get(k)
    for k in COMM_COLUMNS:
        row[k] = comm.get(k)
    for k in ("coverage", "overlap"):
        row[f"{k}_avg"] = time_average(curve, ep.max_ticks, k) if curve else None
    row["failed_robots"] = len(summary.get("failed") or {})
    row["episode_s"] = (meta or {}).get("episode_s")
    return _typed(row, TABLE_COLUMNS)


def _typed(row: dict, columns) -> dict:
    out = {}
    for c, t in columns:
        v = row.get(c)
        if v is not None:
            v = int(v) if t == "i" else float(v) if t == "f" else str(v)
        out[c] = v
    return out


def episode_curve(out: Path, ep: Episode) -> list[dict]:
    rows = []
    with open(episode_dir(out, ep) / "metrics.csv", newline="") as f:
        for r in csv.DictReader(f):
            rows.append({"episode": ep.key, "strategy": ep.strategy, "tick": int(r["tick"]),
                         "coverage": float(r["coverage"]), "overlap": float(r["overlap"])})
    return rows


def gather(out: Path, plan: Plan, episodes: list[Episode]) -> tuple[list[dict], list[dict]]:
    """Table rows and curve rows of the finished episodes among ``episodes`` (sorted by key)."""
    rows, curves = [], []
    for ep in sorted(episodes, key=lambda e: e.key):
        d = episode_dir(out, ep)
        s = read_json(d / "summary.json")
        if s is None or not ep.matches(s) or (d / "failed.txt").exists():
            continue
        try:
            curve = episode_curve(out, ep)
        except OSError:
            curve = []
        rows.append(table_row(plan.sweep, ep, s, read_json(d / "episode.json"), curve))
        curves += curve
    return rows, curves


def _arrow_schema(columns):
    import pyarrow as pa

    kinds = {"i": pa.int64(), "f": pa.float64(), "s": pa.string()}
    return pa.schema([(c, kinds[t]) for c, t in columns])


def write_parquet(path: Path, rows: list[dict], columns=TABLE_COLUMNS) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _arrow_schema(columns)
    table = pa.Table.from_pylist([{c: r.get(c) for c, _ in columns} for r in rows], schema=schema)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def write_csv(path: Path, rows: list[dict], columns=TABLE_COLUMNS) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([c for c, _ in columns])
        for r in rows:
            w.writerow(["" if r.get(c) is None else repr(r[c]) if t == "f" else r[c] for c, t in columns])
    os.replace(tmp, path)


def read_table(path: str | Path) -> list[dict]:
    """The rows of a table written by a sweep or merge (``.parquet`` or ``.csv``), typed."""
    path = Path(path)
    if path.suffix == ".csv":
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c, _ in TABLE_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ValueError(f"{path}: not a sweep table (missing columns {', '.join(missing)})")
            return [_typed({c: (r[c] if r[c] != "" else None) for c, _ in TABLE_COLUMNS}, TABLE_COLUMNS)
                    for r in reader]
    import pyarrow.parquet as pq

    rows = pq.read_table(path).to_pylist()
    if rows and any(c not in rows[0] for c, _ in TABLE_COLUMNS):
        missing = [c for c, _ in TABLE_COLUMNS if c not in rows[0]]
        raise ValueError(f"{path}: not a sweep table (missing columns {', '.join(missing)})")
    return [_typed(r, TABLE_COLUMNS) for r in rows]


def read_curves(path: Path) -> list[dict] | None:
    if not path.exists():
        return None
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def fmt_duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"
