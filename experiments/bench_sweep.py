"""Benchmark: the paper's 510-episode loss grid on the simulator engine, timed.

    python -m experiments.bench_sweep                 # --engine sim --jobs 2 into a fresh temporary folder

Runs ``python -m experiments.loss_sweep --strategies dfs,memory-greedy,commrl --seeds 1 --engine sim
--jobs 2`` (17 paper mazes x 3 strategies x 10 loss levels = 510 episodes) into an empty ``--out`` (a
temporary folder, removed afterwards, unless ``--out`` is given), then prints the wall time of the whole
command (episodes, table, figures and report) and of its episodes alone, with the 1-minute load average
before and after, and the CPU time the sweep used (its own and its worker processes'): the machine is
shared, so the wall time means something only beside the load, and CPU time / cores is the floor an idle
machine would give. Target on an idle 2-core machine: under 45 s.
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
from experiments.engines import ENGINES
from experiments.episodes import read_json
from swarm.cli import Parser, int_range

TARGET_S = 45.0
STRATEGIES = "dfs,memory-greedy,commrl"


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the sweep's worker processes are joined)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.bench_sweep", description=__doc__.strip().splitlines()[0])
    p.add_argument("--engine", choices=sorted(ENGINES), default="sim",
                   help="the sweep's engine (default sim)")
    p.add_argument("--jobs", type=int_range(1, 256), default=2, help="episodes at once (default 2)")
    p.add_argument("--out", default=None,
                   help="where the sweep goes (default: a temporary folder, removed afterwards); it must not "
                        "hold finished episodes, or they are skipped and the time means nothing")
    args = p.parse_args(argv)
    if args.out and Path(args.out, "episodes").exists():
        p.error(f"--out: {args.out} already holds episodes (they would be skipped); give an empty folder")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mazeswarm-bench-sweep-"))
    sweep = ["--strategies", STRATEGIES, "--seeds", "1", "--engine", args.engine, "--jobs", str(args.jobs),
             "--out", str(out)]
    try:
        load0 = _load()
        cpu0 = _cpu()
        t0 = time.monotonic()
        status = loss_sweep.main(sweep)
        total = time.monotonic() - t0
        cpu = _cpu() - cpu0
        load1 = _load()
        meta = read_json(out / "sweep.json") or {}
        run = (meta.get("runs") or [{}])[-1]
    finally:
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)
    ran, episodes = run.get("ran", 0), meta.get("episodes", 0)
    met = "met" if total < TARGET_S else "NOT met"
    command = "python -m experiments.loss_sweep " + " ".join(sweep[:-2])
    print(f"bench_sweep: {ran} of {episodes} episodes ({command}) in {total:.1f} s "
          f"({run.get('wall_s', float('nan')):.1f} s of episodes, the rest table, figures and report); "
          f"{os.cpu_count()} CPUs, 1-min load average {load0} before, {load1} after; {cpu:.1f} CPU s in all "
          f"(on {args.jobs} idle cores at least {cpu / args.jobs:.1f} s); target < {TARGET_S:g} s on an idle "
          f"2-core machine: {met}")
    return status if status else (0 if ran == episodes == 510 else 1)


if __name__ == "__main__":
    sys.exit(main())
