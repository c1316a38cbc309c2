"""Benchmark: lockstep ticks per second of the real runtime beside the bare Zenoh floor, in one run.

    python -m experiments.bench_tick                 # 4, 16 and 64 robots
    python -m experiments.bench_tick --robots 4 --ticks 2000

For each team size it measures, back to back on this machine:

* **floor**: ``experiments.bench_floor`` (a bare barrier: one publisher, N repliers, one relay hop; no work);
* **runtime**: a real ``swarm.run`` episode (world + netem + N robot processes, ``dfs`` strategy, 5% loss,
  Rerun recording and all artifacts on) on a paper maze, run to ``--ticks`` ticks (the coverage stop is off so
  every team size runs the same number of ticks); the rate is world's ticks from tick 0 to the end, without
  process start-up.

Targets (issue #2): runtime >= 50% of the floor at 4 robots, >= 40% at 16 and 64, and >= 25 ticks/s at 64.
Round trips vary ~3x between runs on 2 cores (shared/ZENOH_RERUN_NOTES.md): compare within one run only.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

from experiments.bench_floor import measure_floor
from swarm.launch import run, spec_of

TARGETS = {4: 0.5, 16: 0.4, 64: 0.4}


def _cpu_seconds(log_dir: Path) -> dict[str, float]:
    """CPU time each process reported in its last log line ("cpu X s"), by role."""
    out: dict[str, float] = {}
    for log in log_dir.glob("*.log"):
        m = re.search(r"cpu ([0-9.]+) s", log.read_text(errors="replace"))
        if m:
            role = "robot" if log.stem.startswith("robot") else log.stem
            out[role] = out.get(role, 0.0) + float(m.group(1))
    return out


def measure_runtime(robots: int, ticks: int, maze: str = "2013japan", strategy: str = "dfs",
                    loss: float = 0.05, record: bool = True, auth: bool = True, tls: bool = False) -> dict:
    """One real episode; the summary plus ``cpu`` (seconds per role, start-up included)."""
    with tempfile.TemporaryDirectory(prefix="mazeswarm-bench-") as out:
        s = run(spec_of(out, maze=maze, strategy=strategy, robots=robots, loss=loss, seed=1, max_ticks=ticks,
                        record=record, stop_on_coverage=False, timeout=600, auth=auth, tls=tls))
        s["cpu"] = _cpu_seconds(Path(out) / "logs")
    return s


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench_tick", description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64])
    p.add_argument("--ticks", type=int, default=None, help="ticks per runtime episode (default: ~3 s worth)")
    p.add_argument("--seconds", type=float, default=3.0, help="floor measuring time")
    p.add_argument("--maze", default="2013japan")
    p.add_argument("--strategy", default="dfs")
    p.add_argument("--no-record", dest="record", action="store_false")
    p.add_argument("--losses", type=float, nargs="+", default=[0.05],
                   help="netem loss rates to run the runtime at (e.g. 0 0.1 for netem's cost)")
    p.add_argument("--no-auth", dest="auth", action="store_false",
                   help="run without Zenoh authentication and access control (to measure their cost)")
    p.add_argument("--tls", action="store_true", help="links over mutual TLS (swarm.run --tls)")
    args = p.parse_args(argv)
    print(f"lockstep tick rate, runtime ({args.strategy}, recording {'on' if args.record else 'off'}, "
          f"auth {'on' if args.auth else 'off'}, tls {'on' if args.tls else 'off'}, "
          f"maze {args.maze}) vs bare Zenoh floor (1 publisher, N repliers, 1 relay hop)")
    print(f"{'robots':>6} {'floor t/s':>10} {'loss':>5} {'runtime t/s':>12} {'ratio':>6} {'target':>7} "
          f"{'netem cpu':>10}  verdict")
    ok = True
    for n in args.robots:
        floor = measure_floor(n, seconds=args.seconds)
        ticks = args.ticks or max(300, int(floor * args.seconds * 0.5))
        for loss in args.losses:
            s = measure_runtime(n, ticks, maze=args.maze, strategy=args.strategy, record=args.record, loss=loss,
                                 auth=args.auth, tls=args.tls)
            rate = s["ticks_per_s"]
            ratio = rate / floor
            target = TARGETS.get(n, 0.4)
            good = ratio >= target and (n != 64 or rate >= 25)
            ok &= good
            share = s["cpu"].get("netem", 0.0) / max(sum(s["cpu"].values()), 1e-9)
            print(f"{n:>6} {floor:>10,.0f} {loss:>5.0%} {rate:>12,.0f} {ratio:>6.0%} {target:>7.0%} {share:>10.0%}  "
                  f"{'meets target' if good else 'BELOW target'} ({s['ticks']} ticks)", flush=True)
    print("netem cpu: netem's share of all the run's processes' CPU time (start-up included)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
