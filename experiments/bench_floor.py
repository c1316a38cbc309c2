"""Benchmark: the two lockstep floors (experiments.floor), their rates and each process's CPU, in one run.

    python -m experiments.bench_floor                   # 4, 16 and 64 robots
    python -m experiments.bench_floor --robots 4,16 --ticks 2000 --repeat 3

The same-topology floor (``floor``: the runtime's processes, links, Zenoh config and messages, no work) and
the relay floor (``relay``: a router and a relay hop), measured back to back over the same window of ticks.
``python -m experiments.bench_tick`` shows both beside the runtime.
"""

from __future__ import annotations

import statistics
import sys

from experiments.bench_tick import add_window_flags, cpu_table, default_ticks
from experiments.floor.driver import Measured, run_floor
from swarm.flag_types import Parser

PROG = "python -m experiments.bench_floor"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    add_window_flags(p, "measure each floor this many times, interleaved; medians are shown (default 1)")
    p.add_argument("--no-auth", dest="auth", action="store_false",
                   help="the same-topology floor without Zenoh authentication and access control")
    args = p.parse_args(argv)
    print(f"lockstep floors: {args.warmup} warm-up ticks, then the window; "
          f"auth {'on' if args.auth else 'off'} (same-topology floor); {args.repeat} repetition(s), medians")
    print(f"{'robots':>6} {'ticks':>6} {'floor t/s':>10} {'relay t/s':>10}")
    cpu_rows: list[tuple[int, Measured]] = []
    for n in args.robots:
        ticks = args.ticks or default_ticks(n)
        got: dict[str, list[Measured]] = {"direct": [], "relay": []}
        for _ in range(args.repeat):
            got["direct"].append(run_floor("direct", n, warmup=args.warmup, ticks=ticks, auth=args.auth))
            got["relay"].append(run_floor("relay", n, warmup=args.warmup, ticks=ticks))
        rate = {k: statistics.median(m.ticks_per_s for m in v) for k, v in got.items()}
        print(f"{n:>6} {ticks:>6} {rate['direct']:>10,.0f} {rate['relay']:>10,.0f}", flush=True)
        for v in got.values():
            cpu_rows.append((n, sorted(v, key=lambda m: m.ticks_per_s)[len(v) // 2]))
    print()
    print("CPU of each process over the window (getrusage, measured by each process): ms per tick (share of "
          "wall time; 1.00 = one core busy)")
    print("\n".join(cpu_table(cpu_rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
