"""Benchmark: lockstep ticks per second of the runtime beside two floors, and each process's CPU, in one run.

    python -m experiments.bench_tick                      # 4, 16 and 64 robots
    python -m experiments.bench_tick --robots 4 --ticks 2000 --repeat 3 --no-record

For each team size, back to back on this machine and over the same window of ticks (``--warmup`` ticks first,
then ``--ticks`` measured; every process reports its own CPU over the window, swarm.transport.probe):

* **runtime**: a real ``swarm.run`` episode (world + netem + N robot processes, ``dfs``, 5% loss,
  authentication on, Rerun recording and all artifacts on unless ``--no-record``) on a paper maze, the
  coverage stop off so every team size plays the same ticks;
* **same-topology floor**: the runtime's processes, links, Zenoh config and messages with no work
  (experiments.floor, ``direct``): what the runtime is measured against;
* **relay floor**: a bare barrier through a Zenoh router and a relay hop (experiments.floor, ``relay``), the
  floor of earlier versions: another topology, shown for comparison.

Below the CPU table, the mean robot's callback thread split into its steps (copying the payload out of Zenoh,
``decode_obs``, the strategy's ``Agent.step``, ``encode_batch``, the ``put``), each robot timing them with its
thread's CPU clock over the window, for the runtime and the floor.

Targets: runtime >= 50% of the same-topology floor at 4 robots, >= 40% at 16, and at 64 robots >= 60% of
the floor and >= 60 ticks/s. Exit status 0 when every target is met, 1 otherwise. Round trips vary several-fold between runs
on 2 shared cores (shared/ZENOH_RERUN_NOTES.md): compare within one run, and use ``--repeat`` (each
measurement repeated, interleaved; the medians are compared).
"""

from __future__ import annotations

import statistics
import sys

from experiments.floor.driver import Measured, measure_runtime, run_floor
from swarm.flag_types import Parser, add_list, add_record, int_range, probability
from swarm.launch import RunFailed

PROG = "python -m experiments.bench_tick"
#: The targets: runtime / same-topology floor, by team size; and the rate 64 robots must reach.
TARGETS = {4: 0.5, 16: 0.4, 64: 0.6}
DEFAULT_TARGET = 0.4
MIN_RATE_64 = 60.0
ROLES = ("world", "netem", "robot")
LABELS = {"runtime": "runtime", "direct": "floor", "relay": "relay"}


def default_ticks(robots: int) -> int:
    """Measured ticks for a team size: about 2-4 s of the runtime on this machine."""
    return max(300, 8000 // robots)


def target_of(robots: int) -> float:
    return TARGETS.get(robots, DEFAULT_TARGET)


def meets(robots: int, runtime_rate: float, floor_rate: float) -> bool:
    ok = runtime_rate >= target_of(robots) * floor_rate
    return ok and (robots != 64 or runtime_rate >= MIN_RATE_64)


def cpu_table(rows: list[tuple[int, Measured]]) -> list[str]:
    """Per role: CPU ms per tick (share of wall time, 1.00 = one core); robots summed, and the mean robot."""
    head = (f"{'robots':>6} {'run':<8} {'world':>14} {'netem':>14} {'robots (sum)':>15} {'robot (mean)':>15} "
            f"{'all':>14}")
    out = [head]
    for n, m in rows:
        cells = []
        total_s = total_share = 0.0
        for role in ROLES:
            s, share = m.cpu(role)
            total_s, total_share = total_s + s, total_share + share
            cells.append(f"{s * 1e3:>7.3f} ({share:.2f})")
        rs, rshare = m.cpu("robot")
        k = max(1, len(m.role("robot")))
        mean = f"{rs / k * 1e3:>7.3f} ({rshare / k:.2f})"
        out.append(f"{n:>6} {LABELS.get(m.what, m.what):<8} {cells[0]:>14} {cells[1]:>14} {cells[2]:>15} "
                   f"{mean:>15} {total_s * 1e3:>7.3f} ({total_share:.2f})")
    return out


PHASES = ("payload", "decode", "step", "encode", "put")


def phase_table(rows: list[tuple[int, Measured]]) -> list[str]:
    """A robot's callback thread split into its steps (swarm.robot.process, experiments.floor.roles: each
    robot times them over the window with its thread's CPU clock): us per tick, the mean robot. ``rest`` is
    the callback's CPU outside those steps (lock, checks, the probe); Zenoh's own threads are not in it."""
    out = [f"{'run':<8} {'robots':>6} " + " ".join(f"{k:>8}" for k in (*PHASES, "rest", "callback"))]
    for n, m in rows:
        robots = [s for s in m.role("robot") if s.phases]
        if not robots:
            continue
        mean = {k: sum(s.phases.get(k, 0.0) for s in robots) / len(robots) * 1e6 for k in (*PHASES, "callback")}
        rest = mean["callback"] - sum(mean[k] for k in PHASES)
        cells = [f"{mean[k]:>8.1f}" if any(k in s.phases for s in robots) else f"{'-':>8}" for k in PHASES]
        out.append(f"{LABELS.get(m.what, m.what):<8} {n:>6} " + " ".join(cells)
                   + f" {rest:>8.1f} {mean['callback']:>8.1f}")
    return out


def add_window_flags(p: Parser, repeat_help: str) -> None:
    """The flags every tick benchmark shares: team sizes, the measured window, repetitions."""
    add_list(p, "--robots", int_range(1, 256), default=[4, 16, 64], help="team sizes (default 4,16,64)")
    p.add_argument("--ticks", type=int_range(10, 10_000_000), default=None,
                   help="measured ticks per run (default: max(300, 8000 / robots))")
    p.add_argument("--warmup", type=int_range(1, 100_000), default=100,
                   help="ticks before the window (default 100)")
    p.add_argument("--repeat", type=int_range(1, 100), default=1, help=repeat_help)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    add_window_flags(p, "measure each run this many times, interleaved; medians are compared (default 1)")
    p.add_argument("--maze", default="2013japan", help="maze of the runtime (and of the floor's messages)")
    p.add_argument("--strategy", default="dfs", help="strategy of the runtime (default dfs)")
    add_list(p, "--losses", probability, default=[0.05],
             help="netem loss rates to run the runtime at, e.g. 0,0.1 for netem's cost (default 0.05)")
    add_record(p, True)
    p.add_argument("--no-auth", dest="auth", action="store_false",
                   help="run the runtime and the same-topology floor without Zenoh authentication and access "
                        "control")
    p.add_argument("--tls", action="store_true", help="the runtime's links over mutual TLS (swarm.run --tls)")
    p.add_argument("--no-relay", dest="relay", action="store_false", help="skip the relay floor")
    args = p.parse_args(argv)
    on = {True: "on", False: "off"}
    print(f"lockstep ticks/s: runtime ({args.strategy}, maze {args.maze}, recording {on[args.record]}, "
          f"auth {on[args.auth]}, tls {on[args.tls]}) vs the same-topology floor "
          f"(the runtime's processes, links and messages, no work) and the relay floor (router + relay hop); "
          f"{args.warmup} warm-up ticks, then the window; {args.repeat} repetition(s), medians")
    print(f"{'robots':>6} {'loss':>5} {'ticks':>6} {'runtime':>9} {'floor':>9} {'relay':>9} {'rt/floor':>9} "
          f"{'target':>7}  verdict")
    ok = True
    cpu_rows: list[tuple[int, Measured]] = []
    for n in args.robots:
        ticks = args.ticks or default_ticks(n)
        for loss in args.losses:
            got: dict[str, list[Measured]] = {"runtime": [], "direct": [], "relay": []}
            runs = {"direct": lambda: run_floor("direct", n, warmup=args.warmup, ticks=ticks, maze=args.maze,
                                                loss=loss, auth=args.auth),
                    "relay": lambda: run_floor("relay", n, warmup=args.warmup, ticks=ticks),
                    "runtime": lambda: measure_runtime(n, warmup=args.warmup, ticks=ticks, maze=args.maze,
                                                       strategy=args.strategy, loss=loss, record=args.record,
                                                       auth=args.auth, tls=args.tls)[0]}
            if not args.relay:
                del runs["relay"]
            for _ in range(args.repeat):
                for kind, measure in runs.items():
                    try:
                        got[kind].append(measure())
                    except (RunFailed, RuntimeError) as e:  # one failed run is reported, the others go on
                        print(f"  {n} robots, {LABELS[kind]}: failed: {' '.join(str(e).split())}", flush=True)
            if not got["runtime"] or not got["direct"]:
                ok = False
                alone = ""
                if got["runtime"] or got["direct"]:  # what was measured still counts (and shows its CPU)
                    kind = "runtime" if got["runtime"] else "direct"
                    m = sorted(got[kind], key=lambda q: q.ticks_per_s)[len(got[kind]) // 2]
                    cpu_rows.append((n, m))
                    alone = f": {LABELS[kind]} alone {m.ticks_per_s:,.0f} ticks/s, no ratio"
                print(f"{n:>6} {loss:>5.0%} {ticks:>6}  no comparison (see the failures above){alone}",
                      flush=True)
                continue
            rate = {k: statistics.median(m.ticks_per_s for m in v) if v else float("nan")
                    for k, v in got.items()}
            ratio = rate["runtime"] / rate["direct"]
            good = meets(n, rate["runtime"], rate["direct"])
            ok &= good
            spread = ""
            if args.repeat > 1:
                spread = "  ranges: " + ", ".join(
                    f"{k} {min(m.ticks_per_s for m in v):,.0f}-{max(m.ticks_per_s for m in v):,.0f}"
                    for k, v in got.items() if v)
            relay = f"{rate['relay']:>9,.0f}" if got["relay"] else f"{'-':>9}"
            print(f"{n:>6} {loss:>5.0%} {ticks:>6} {rate['runtime']:>9,.0f} {rate['direct']:>9,.0f} "
                  f"{relay} {ratio:>9.0%} {target_of(n):>7.0%}  "
                  f"{'meets target' if good else 'BELOW target'}"
                  f"{'' if n != 64 else f' (64 robots need >= {MIN_RATE_64:g} ticks/s)'}{spread}", flush=True)
            for kind in ("runtime", "direct", "relay"):
                if got[kind]:  # the repetition with the median rate
                    ms = sorted(got[kind], key=lambda m: m.ticks_per_s)
                    cpu_rows.append((n, ms[len(ms) // 2]))
    print()
    print("CPU of each process over the window, measured by the process itself (getrusage: user + system, "
          "all its threads): ms per tick (share of wall time; 1.00 = one core busy, this machine has 2)")
    print("\n".join(cpu_table(cpu_rows)))
    split = phase_table(cpu_rows)
    if len(split) > 1:
        print()
        print("One robot's callback thread (decode its observation, step its strategy, encode and put its batch), "
              "thread CPU us per tick, the mean robot; Zenoh's own threads (rx, tx, net) and the main thread "
              "are the rest of 'robot (mean)' above")
        print("\n".join(split))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
