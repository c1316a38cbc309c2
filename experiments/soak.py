"""Load and soak: a big lockstep run, and many consecutive episodes through one persistent swarm with no growth.

    python -m experiments.soak --load               # 64 robots on a shipped 32x32 maze, lockstep, to the end
    python -m experiments.soak --episodes 200       # 200 episodes through one persistent swarm (swarm.launch.Swarm)
    python -m experiments.soak --episodes 30 --fresh-processes   # the old way: new processes every episode

The soak samples, after every episode, each process of the swarm (world, netem, the robots) and the launcher
itself: resident memory, open file descriptors, threads and sockets (each Zenoh link is one TCP socket, so a
leaked session or link shows here). It prints a line every ``--every`` episodes and, at the end, each
measure's growth from the first tenth of the episodes (the very first left out: it imports and allocates what
every later one reuses) and from the middle tenth to the last tenth. It exits 1 if any count grew over the
whole soak (descriptors, threads, sockets: they must return to exactly their level), if resident memory grew by
more than ``--rss-slack`` MiB in any process over the second half (a leak grows to the end; a warm-up
levels off, and the first-tenth figure shows it), or if the swarm had to restart.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from swarm.config import ConfigError, resolve_run
from swarm.flag_types import Parser, add_record, int_range, non_negative, team_size
from swarm.launch import RunFailed, Swarm, run, spec_of


def proc_sample(pid: int) -> dict[str, float]:
    """RSS (MiB), open descriptors, threads and sockets of one process (Linux /proc)."""
    out = {"rss": float("nan"), "fds": 0, "threads": 0, "sockets": 0}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    out["rss"] = int(line.split()[1]) / 1024
                elif line.startswith("Threads:"):
                    out["threads"] = int(line.split()[1])
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return out
    out["fds"] = len(fds)
    for fd in fds:
        try:
            out["sockets"] += os.readlink(f"/proc/{pid}/fd/{fd}").startswith("socket:")
        except OSError:
            continue
    return out


MEASURES = ("rss", "fds", "threads", "sockets")


def load(maze: str, robots: int, strategy: str) -> int:
    with tempfile.TemporaryDirectory(prefix="mazeswarm-load-") as out:
        s = run(spec_of(out, maze=maze, strategy=strategy, robots=robots, loss=0.05, max_ticks=1000,
                        timeout=1800, tick_timeout=60))
    print(f"load: {robots} robots, {strategy}, {maze}: {s['ticks']} ticks ({s['end']}), coverage "
          f"{s['coverage']:.3f}, {s['ticks_per_s']} ticks/s, tick latency p95 {s['tick_latency_ms']['p95']} ms, "
          f"world dropped {s['world_dropped']}, netem dropped {s.get('netem_dropped')}")
    return 0 if s["end"] in ("coverage", "max-ticks") else 1


def soak(episodes: int, maze: str, strategy: str, record: bool, every: int, rss_slack: float,
         fresh: bool) -> int:
    """Play the episodes; return the exit status (see the module docstring)."""
    samples: list[dict[str, dict[str, float]]] = []
    restarts = 0
    with tempfile.TemporaryDirectory(prefix="mazeswarm-soak-") as tmp:
        swarm = None if fresh else Swarm(4, Path(tmp) / "logs")
        try:
            for i in range(episodes):
                cfg = resolve_run(maze, strategy, robots=4, loss=0.05, seed=i + 1)
                out = Path(tmp) / "episodes" / str(i)
                if swarm is None:
                    s = run(spec_of(out, maze=maze, strategy=strategy, robots=4, loss=0.05, seed=i + 1,
                                    record=record))
                    procs = {}
                else:
                    s = swarm.run(cfg, out, record=record)
                    procs = {c.name: c.proc.pid for c in swarm.children}
                    restarts = swarm.starts - 1
                row = {name: proc_sample(pid) for name, pid in procs.items()}
                row["launcher"] = proc_sample(os.getpid())
                samples.append(row)
                if (i + 1) % every == 0 or i + 1 == episodes:
                    parts = [f"{n} {v['rss']:.0f} MiB/{v['fds']:.0f} fds/{v['threads']:.0f} thr/"
                             f"{v['sockets']:.0f} sock" for n, v in row.items() if n in ("world", "netem",
                                                                                     "robot 0", "launcher")]
                    print(f"episode {i + 1:4d}: ticks {s['ticks']:4d}; " + "; ".join(parts), flush=True)
        except RunFailed as e:
            print(f"python -m experiments.soak: episode {len(samples) + 1} failed: {e}", file=sys.stderr)
            return 1
        finally:
            if swarm is not None:
                swarm.stop()
    return report_growth(samples, rss_slack, restarts)


def report_growth(samples: list[dict[str, dict[str, float]]], rss_slack: float, restarts: int) -> int:
    """Print each process's growth, first tenth -> last tenth of the episodes and middle tenth -> last tenth;
    1 if anything grew. Descriptors, threads and sockets are judged over the whole soak; resident memory over
    its second half, because an allocator warms up over the first dozens of episodes (world's arenas and
    Rerun's buffers reach their size and stay there) while a leak keeps growing to the end."""
    tenth = max(1, len(samples) // 10)
    first, last = samples[1:1 + tenth] or samples[:1], samples[-tenth:]
    mid_at = max(1, len(samples) // 2 - tenth // 2)
    middle = samples[mid_at:mid_at + tenth]
    bad = []
    print(f"growth, episodes 2..{1 + len(first)} (first) and {mid_at + 1}..{mid_at + len(middle)} (middle) -> "
          f"the last {len(last)} (mean RSS, max counts):")

    def mean_rss(rows: list[dict[str, dict[str, float]]], name: str) -> float:
        return sum(r[name]["rss"] for r in rows) / len(rows)

    for name in samples[-1]:
        rss1 = mean_rss(last, name)
        whole, second_half = rss1 - mean_rss(first, name), rss1 - mean_rss(middle, name)
        counts = {m: max(r[name][m] for r in last) - max(r[name][m] for r in first) for m in MEASURES[1:]}
        print(f"  {name:9s} RSS {whole:+6.1f} MiB from the first, {second_half:+6.1f} from the middle "
              f"({rss1:.0f} MiB)  " + "  ".join(f"{m} {counts[m]:+.0f}" for m in MEASURES[1:]))
        if second_half > rss_slack or any(v > 0 for v in counts.values()):
            bad.append(name)
    if restarts:
        print(f"the swarm restarted {restarts} times")
    print("no growth" if not bad and not restarts else f"growth in: {', '.join(bad) or 'restarts'}")
    return 1 if bad or restarts else 0


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.soak", description=__doc__.split("\n")[0])
    p.add_argument("--load", action="store_true", help="one big run instead of a soak")
    p.add_argument("--robots", type=team_size, default=64, help="team size of --load (default 64)")
    p.add_argument("--maze", default=None,
                   help="maze name or file (default: japan2019hef, 32x32, for --load; 2013japan for the soak)")
    p.add_argument("--strategy", default="dfs", help="strategy, any --strategy form (default dfs)")
    p.add_argument("--episodes", type=int_range(2, 100_000), default=200,
                   help="episodes of the soak (default 200)")
    p.add_argument("--every", type=int_range(1, 100_000), default=10, help="print a line every N episodes")
    p.add_argument("--rss-slack", type=non_negative, default=5.0,
                   help="resident memory growth (MiB per process) still counted as none (default 5)")
    p.add_argument("--fresh-processes", action="store_true",
                   help="new processes for every episode (the launcher's own counts only)")
    add_record(p, True)
    args = p.parse_args(argv)
    try:
        resolve_run(args.maze or "2013japan", args.strategy)
    except ConfigError as e:
        p.error(str(e))
    if args.load:
        return load(args.maze or "japan2019hef", args.robots, args.strategy)
    return soak(args.episodes, args.maze or "2013japan", args.strategy, args.record, args.every,
                args.rss_slack, args.fresh_processes)


if __name__ == "__main__":
    sys.exit(main())
