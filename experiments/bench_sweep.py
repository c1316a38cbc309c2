"""Benchmark: the paper's 510-episode loss grid, timed on each engine in one run.

    python -m experiments.bench_sweep                                  # persistent swarms, fresh processes, sim
    python -m experiments.bench_sweep --variants persistent,sim        # leave out the slow one

Each variant runs ``python -m experiments.loss_sweep --strategies dfs,memory-greedy,commrl --seeds 1 --jobs 2``
(17 paper mazes x 3 strategies x 10 loss levels = 510 episodes) into its own empty folder (temporary, removed
afterwards, unless ``--out`` is given):

* ``persistent``: the runtime engine as it runs by default: real processes over Zenoh, started once per
  worker and team size and reused (swarm.launch.Swarm). Target: under 3 minutes on the idle 2-core machine.
* ``fresh``: the runtime engine with ``--fresh-processes`` (new processes for every episode, the way before).
* ``sim``: the in-process simulator engine (``--engine sim``). Target: under 45 s.

For each it prints the wall time of the whole command (episodes, table, figures and report) and of its
episodes, the CPU time it used (its own and its workers'), and for the runtime variants the **per-episode
overhead beyond the ticks**: the mean over episodes of the episode's time as the sweep saw it (``episode_s``)
minus world's tick loop (``wall_s``, tick 0 to the end), i.e. what starting (or resetting) and ending the
processes of an episode costs (target for persistent swarms: under 0.2 s). The 1-minute load average before
and after each variant is printed beside it: on a shared machine a wall time means something only beside the
load. All variants must give the same table in every deterministic column (``--check``, on by default).
"""

from __future__ import annotations

import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from experiments import loss_sweep
from experiments.episodes import read_json
from experiments.tables import TIMING_COLUMNS, read_table
from swarm.flag_types import Parser, add_list, int_range

STRATEGIES = "dfs,memory-greedy,commrl"
#: variant -> (extra loss_sweep flags, target seconds for the whole command or None)
VARIANTS = {"persistent": (["--engine", "runtime"], 180.0),
            "fresh": (["--engine", "runtime", "--fresh-processes"], None),
            "sim": (["--engine", "sim"], 45.0)}
OVERHEAD_TARGET_S = 0.2


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the sweep's worker processes are joined)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _variant(name: str) -> str:
    if name not in VARIANTS:
        raise ValueError(f"unknown variant {name!r} (choose from {', '.join(VARIANTS)})")
    return name


def run_variant(name: str, out: Path, jobs: int, mazes: list[str] | None = None,
                strategies: str = STRATEGIES) -> dict:
    """One timed sweep; what it measured."""
    flags, target = VARIANTS[name]
    grid = ["--mazes", ",".join(mazes)] if mazes else []
    sweep = ["--strategies", strategies, *grid, "--seeds", "1", "--jobs", str(jobs), *flags, "--out", str(out)]
    load0, cpu0, t0 = _load(), _cpu(), time.monotonic()
    status = loss_sweep.main(sweep)
    total, cpu, load1 = time.monotonic() - t0, _cpu() - cpu0, _load()
    meta = read_json(out / "sweep.json") or {}
    run = (meta.get("runs") or [{}])[-1]
    rows = read_table(out / "table.parquet") if (out / "table.parquet").exists() else []
    overheads = [r["episode_s"] - r["wall_s"] for r in rows if r.get("episode_s") is not None
                 and r.get("wall_s") is not None]
    return {"name": name, "status": status, "total_s": total, "episodes_s": run.get("wall_s"), "cpu_s": cpu,
            "load": (load0, load1), "ran": run.get("ran", 0), "episodes": meta.get("episodes", 0),
            "target_s": target, "rows": rows, "command": "python -m experiments.loss_sweep " + " ".join(sweep[:-2]),
            "overhead_s": sum(overheads) / len(overheads) if overheads and name != "sim" else None,
            "ticks_s": (sum(r["wall_s"] for r in rows) / len(rows)) if rows else None}


def _untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.bench_sweep", description=__doc__.strip().splitlines()[0])
    add_list(p, "--variants", _variant, default=list(VARIANTS),
             help=f"which to time, in order: {', '.join(VARIANTS)} (default all)")
    p.add_argument("--jobs", type=int_range(1, 256), default=2, help="episodes at once (default 2)")
    add_list(p, "--mazes", default=None,
             help="a smaller grid for a quick look (default: the 17 paper mazes, 510 episodes; targets apply "
                  "to those only)")
    p.add_argument("--strategies", default=STRATEGIES,
                   help=f"the grid's strategies (default {STRATEGIES}, the newest versions; the targets were set "
                        f"when those names meant dfs-v1,memory-greedy-v1,commrl-v1)")
    p.add_argument("--out", default=None,
                   help="keep each variant's sweep in OUT/VARIANT (default: temporary folders, removed); they "
                        "must not hold finished episodes, or those are skipped and the time means nothing")
    p.add_argument("--no-check", dest="check", action="store_false",
                   help="skip comparing the variants' tables (deterministic columns)")
    args = p.parse_args(argv)
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mazeswarm-bench-sweep-"))
    for v in args.variants:
        if (base / v / "episodes").exists():
            p.error(f"--out: {base / v} already holds episodes (they would be skipped); give an empty folder")
    results = []
    try:
        for v in args.variants:
            results.append(run_variant(v, base / v, args.jobs, args.mazes, args.strategies))
            r = results[-1]
            met = "" if r["target_s"] is None or args.mazes else \
                f"; target < {r['target_s']:g} s: {'met' if r['total_s'] < r['target_s'] else 'NOT met'}"
            over = "" if r["overhead_s"] is None else \
                (f"; per-episode overhead beyond the ticks {r['overhead_s']:.3f} s"
                 + (f" (target < {OVERHEAD_TARGET_S:g} s: "
                    f"{'met' if r['overhead_s'] < OVERHEAD_TARGET_S else 'NOT met'})" if v == "persistent" else ""))
            print(f"bench_sweep {v}: {r['ran']} of {r['episodes']} episodes ({r['command']}) in {r['total_s']:.1f} s "
                  f"({r['episodes_s'] or float('nan'):.1f} s of episodes; ticks {r['ticks_s'] or 0:.3f} s an "
                  f"episode); {r['cpu_s']:.1f} CPU s; {os.cpu_count()} CPUs, 1-min load {r['load'][0]} before, "
                  f"{r['load'][1]} after{met}{over}", flush=True)
    finally:
        if not args.out:
            shutil.rmtree(base, ignore_errors=True)
    ok = all(r["status"] == 0 and r["ran"] == r["episodes"] for r in results)
    # A variant cut short (Ctrl-C, a failure) has a partial table: comparing it would only say "different".
    complete = [r for r in results if r["ran"] == r["episodes"]]
    left_out = [v for v, r in zip(args.variants, results) if r["ran"] != r["episodes"]]
    if args.check and len(complete) > 1:
        first = _untimed(complete[0]["rows"])
        same = all(_untimed(r["rows"]) == first for r in complete[1:])
        print(f"bench_sweep: the variants' tables are {'identical' if same else 'DIFFERENT'} in every "
              f"deterministic column" + (f" (not compared, incomplete: {', '.join(left_out)})" if left_out else ""))
        ok = ok and same
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
