"""The grid searches' C kernels against their fallback on the calls real episodes make.

    python -m experiments.bench_search               # dfs-v3, utility, minpos, frontier; 64 robots, 32x32
    python -m experiments.bench_search --robots 16 --ticks 60

One episode per strategy (5% loss, the coverage stop off) is played with the kernels on, and every call the
strategies make to a search (``bfs_flat``, ``bfs``, ``nearest_unvisited``, ``closer_count``, ``GoalField``'s
build) is recorded with its arguments. The calls are then replayed in their order through the public function,
with the kernels off (the fallback: the pure-Python reference, or csgraph from 1,000 sensed cells) and on (C,
the ctypes call and the conversions included: a tick's lists are converted once and reused, as in the
episode), and the thread's CPU time per call is printed (median and mean) with the ratio of the totals. The
two answers are compared call by call (they must be equal).
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from swarm.config import ConfigError
from swarm.flag_types import Parser, add_list, int_range
from swarm.robot import kernels, search

CASES = ["dfs-v3", "utility-v1", "minpos-v1", "frontier-v1"]


def _record(sid: str, robots: int, ticks: int, maze: str) -> dict[str, list]:
    """Every search call of one episode: name -> [(args, kwargs)]."""
    from swarm.robot.strategies import dfs_v3, frontier, frontier_walker, minpos
    from swarm.sim import simulate

    calls: dict[str, list] = {"bfs_flat": [], "bfs": [], "nearest_unvisited": [], "closer_count": [],
                              "GoalField": []}
    patches = []

    def spy(module, name, key):
        real = getattr(module, name)

        def wrapped(*args, **kwargs):  # arrays copied: they are views of a map that goes on changing
            kept = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
            calls[key].append((kept, dict(kwargs)))
            return real(*args, **kwargs)
        patches.append((module, name, real))
        setattr(module, name, wrapped)

    spy(frontier_walker, "bfs_flat", "bfs_flat")
    spy(dfs_v3, "bfs_flat", "bfs_flat")
    spy(dfs_v3, "nearest_unvisited", "nearest_unvisited")
    spy(minpos, "closer_count", "closer_count")
    spy(frontier, "bfs", "bfs")
    real_field = dfs_v3.GoalField

    class Field(real_field):
        def __init__(self, *args):
            calls["GoalField"].append((args, {}))
            super().__init__(*args)
    patches.append((dfs_v3, "GoalField", real_field))
    dfs_v3.GoalField = Field
    try:
        simulate(maze, sid, robots=robots, loss=0.05, seed=1, max_ticks=ticks, stop_on_coverage=False)
    finally:
        for module, name, real in patches:
            setattr(module, name, real)
    return calls


def _field(*args):
    f = search.GoalField(*args)
    return f.dist, f.limit


def _bfs(*args):
    dist, first = search.bfs(*args)
    return dist.tolist(), first.tolist()


FUNCS = {"bfs_flat": search.bfs_flat, "bfs": _bfs, "nearest_unvisited": search.nearest_unvisited,
         "closer_count": search.closer_count, "GoalField": _field}


def _time(fn, calls, name: str) -> tuple[list[float], list]:
    clock = time.thread_time_ns
    costs, answers = [], []
    for i, (args, kwargs) in enumerate(calls):
        if name == "closer_count":  # a stamp its scratch list has never held (the episode wrote its own)
            args = (*args[:10], -1 - i)
        t0 = clock()
        got = fn(*args, **kwargs)
        costs.append((clock() - t0) / 1000)
        answers.append(got)
    return costs, answers


def main(argv: list[str] | None = None) -> None:
    p = Parser(prog="python -m experiments.bench_search", description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int_range(1, 256), default=64, help="team size (default 64)")
    p.add_argument("--ticks", type=int_range(1, 100_000), default=100,
                   help="ticks of each episode (default 100)")
    p.add_argument("--maze", default="japan2016hef", help="maze (default japan2016hef)")
    add_list(p, "--strategy", default=CASES, help=f"strategies (default {', '.join(CASES)})")
    args = p.parse_args(argv)
    kernels.set_enabled(True)
    if kernels.load() is None:
        p.error(f"no compiled kernels: {kernels.reason}")
    print(f"search calls of {args.robots} robots, {args.maze}, 5% loss, {args.ticks} ticks; "
          f"load average {os.getloadavg()[0]:.2f}; CPU us per call, C kernel vs fallback")
    for sid in args.strategy:
        try:
            calls = _record(sid, args.robots, args.ticks, args.maze)
        except ConfigError as e:  # an unknown maze or strategy: said as the flags' errors are
            p.error(str(e))
        for name, got in calls.items():
            if not got:
                continue
            kernels.set_enabled(False)  # the fallback: the Python reference, csgraph from 1000 sensed cells
            ref_costs, ref = _time(FUNCS[name], got, name)
            kernels.set_enabled(True)
            c_costs, c = _time(FUNCS[name], got, name)
            assert c == ref, f"{sid} {name}: the kernel's answers differ from the reference's"
            print(f"  {sid:11s} {name:18s} {len(got):7d} calls  C median {statistics.median(c_costs):7.1f} "
                  f"mean {statistics.fmean(c_costs):7.1f}   fallback median "
                  f"{statistics.median(ref_costs):7.1f} "
                  f"mean {statistics.fmean(ref_costs):7.1f}   {sum(ref_costs) / sum(c_costs):5.1f}x")


if __name__ == "__main__":
    main()
