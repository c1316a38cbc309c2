"""Load and soak: big lockstep runs, and many consecutive episodes with no growth in memory or open files.

    python -m experiments.soak --load          # 64 robots on a 32x32 half-size maze, lockstep, to the end
    python -m experiments.soak --episodes 30   # 30 consecutive episodes; prints memory and open files

The soak prints, after each episode, this (launcher) process's resident memory and open file descriptors and
the number of its live child processes, then the growth between the first and last third of the episodes.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
from pathlib import Path

from swarm.launch import run, spec_of

HALFSIZE = Path(__file__).resolve().parents[2] / "shared" / "mazes" / "mazefiles" / "halfsize" / "chubu-42-2025-hs.txt"


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def live_children() -> int:
    me = os.getpid()
    n = 0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == me:
                n += 1
        except (OSError, ValueError, IndexError):
            continue
    return n


def load(maze: str, robots: int, strategy: str) -> int:
    with tempfile.TemporaryDirectory(prefix="mazeswarm-load-") as out:
        s = run(spec_of(out, maze=maze, strategy=strategy, robots=robots, loss=0.05, max_ticks=1000,
                        timeout=1800, tick_timeout=60))
    print(f"load: {robots} robots, {strategy}, {Path(maze).name}: {s['ticks']} ticks ({s['end']}), coverage "
          f"{s['coverage']:.3f}, {s['ticks_per_s']} ticks/s, tick latency p95 {s['tick_latency_ms']['p95']} ms, "
          f"world dropped {s['world_dropped']}, netem dropped {s.get('netem_dropped')}")
    return 0 if s["end"] in ("coverage", "max-ticks") else 1


def soak(episodes: int, maze: str, strategy: str) -> int:
    rows = []
    with tempfile.TemporaryDirectory(prefix="mazeswarm-soak-") as out:
        for i in range(episodes):
            s = run(spec_of(f"{out}/{i}", maze=maze, strategy=strategy, robots=4, loss=0.05, seed=i + 1,
                            record=True))
            rows.append((rss_mib(), open_fds(), live_children()))
            print(f"episode {i + 1:3d}: ticks {s['ticks']:4d}, launcher RSS {rows[-1][0]:6.1f} MiB, open fds "
                  f"{rows[-1][1]:3d}, live children {rows[-1][2]}", flush=True)
    third = max(1, episodes // 3)
    first = [r for r in rows[:third]]
    last = [r for r in rows[-third:]]
    d_rss = sum(r[0] for r in last) / len(last) - sum(r[0] for r in first) / len(first)
    d_fds = max(r[1] for r in last) - max(r[1] for r in first)
    print(f"growth first third -> last third: RSS {d_rss:+.1f} MiB, open fds {d_fds:+d}; children's peak RSS "
          f"{resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024:.0f} MiB")
    return 0 if d_fds <= 0 and all(r[2] == 0 for r in rows) else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.soak", description=__doc__.split("\n")[0])
    p.add_argument("--load", action="store_true", help="one big run instead of a soak")
    p.add_argument("--robots", type=int, default=64)
    p.add_argument("--maze", default=None, help="default: a 32x32 half-size maze (load) or 2013japan (soak)")
    p.add_argument("--strategy", default="dfs")
    p.add_argument("--episodes", type=int, default=30)
    args = p.parse_args(argv)
    if args.load:
        return load(args.maze or str(HALFSIZE), args.robots, args.strategy)
    return soak(args.episodes, args.maze or "2013japan", args.strategy)


if __name__ == "__main__":
    sys.exit(main())
