"""What merging one tick's delivered messages costs a robot, replayed from a real episode.

    python -m experiments.bench_merge                                  # commrl, frontier, dfs, memory-greedy
    python -m experiments.bench_merge --strategy frontier --param comm=event --param repeat=4

One episode per strategy is played as ``experiments.bench_steps`` plays it (64 robots, japan2016hef, 5% loss,
the simulator's own functions step by step), three times: with the merge kernels
(``swarm.robot.batch_merge``: ``merge_messages``, ``merge_marks_xyw``; commrl's ``kernels.commrl_receive``),
without them (every other kernel on), and with every kernel off. The runs give the same trajectories, so
each robot merges the same batches on the same maps. Each robot-tick's ``Strategy.receive_packed`` call
(the whole vectorised merge: reading and checking every message, the map, the teammates, the targets,
commrl's Q-vectors; not the comm wrappers, which the agent takes apart before) is timed alone, thread CPU
time, and the median and 90th percentile per batch are printed with the median batch size.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from experiments import bench_steps
from swarm.flag_types import Parser, add_list, int_range
from swarm.robot import batch_merge, kernels

PROG = "python -m experiments.bench_merge"


def _timed_episode(strategy: str, params: dict[str, str], robots: int, ticks: int, maze: str
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(thread CPU seconds, batch size) of every robot-tick's receive_packed with at least one message."""
    took: list[float] = []
    sizes: list[int] = []
    build = bench_steps.agent_from_setup

    def agent(*args, **kwargs):
        a = build(*args, **kwargs)
        s = a.strategy
        inner = s.receive_packed

        def receive_packed(msgs):
            c0 = time.thread_time()
            out = inner(msgs)
            if msgs:
                took.append(time.thread_time() - c0)
                sizes.append(len(msgs))
            return out

        s.receive_packed = receive_packed
        return a

    resolve = bench_steps.resolve_run
    bench_steps.agent_from_setup = agent
    bench_steps.resolve_run = functools.partial(resolve, params=params) if params else resolve
    try:
        bench_steps.replay(robots, ticks, False, maze=maze, strategy=strategy)
    finally:
        bench_steps.agent_from_setup, bench_steps.resolve_run = build, resolve
    return np.asarray(took), np.asarray(sizes)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    add_list(p, "--strategy", default=["commrl", "frontier", "dfs", "memory-greedy"], help="strategies")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="a strategy parameter")
    p.add_argument("--robots", type=int_range(2, 256), default=64, help="team size (default 64)")
    p.add_argument("--ticks", type=int_range(10, 100_000), default=150, help="ticks (default 150)")
    p.add_argument("--maze", default="japan2016hef", help="maze (default japan2016hef)")
    args = p.parse_args(argv)
    params = {}
    for item in args.param:
        key, eq, value = item.partition("=")
        if not eq or not key:
            p.error(f"--param {item!r}: expected KEY=VALUE")
        params[key.strip()] = value.strip()
    if kernels.load() is None:
        p.error(f"the compiled kernels are off ({kernels.reason}): nothing to compare")
    print(f"receive_packed per batch (thread CPU, us), {args.robots} robots, {args.maze}, 5% loss, "
          f"{args.ticks} ticks, params {params or 'none'}; load average {open('/proc/loadavg').read().split()[0]}")
    for name in args.strategy:
        row = []
        for label, merge, on in (("merge kernels", True, True), ("without them", False, True),
                                 ("all kernels off", True, False)):
            kernels.set_enabled(on)
            batch_merge.merge_on = merge
            try:
                took, sizes = _timed_episode(name, params, args.robots, args.ticks, args.maze)
            finally:
                kernels.set_enabled(True)
                batch_merge.merge_on = True
            us = took * 1e6
            row.append(f"{label}: median {np.median(us):6.1f} p90 {np.percentile(us, 90):6.1f}")
            batch = int(np.median(sizes))
        print(f"  {name:<14} (median batch {batch:2d} messages, {len(sizes)} batches)  " + "  |  ".join(row),
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
