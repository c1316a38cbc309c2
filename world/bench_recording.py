"""Benchmark: per-tick cost of :class:`world.recording.Recorder` (wall time and whole-process CPU time).

    python -m world.bench_recording                      # 4 robots 16x16 and 64 robots 32x32, 2000 ticks
    python -m world.bench_recording --ticks 5000 --grpc  # also attach a gRPC server sink
    python -m world.bench_recording --rate 0 1000 50     # pace the ticks like the runtime (ticks/s)
    python -m world.bench_recording --recorder-file OLD/recording.py  # compare another version

Every case runs in a fresh subprocess (so Rerun's threads and lazy initialisation of one case do not
leak into the next) and drives a Recorder with a random walk (positions clamped to the grid, the
visit mask, coverage and overlap fractions and four radio counters updated every tick, like the world
process does), writing a ``.rrd`` into a temporary folder.

Reported per tick, averaged over all ticks:

Teams of up to 16 robots also log their radio links every tick (``log_links`` before ``log_tick``, as
``world.process`` does).

* ``wall``: mean ``perf_counter`` time inside ``log_links`` + ``log_tick`` (also the p99 and the
  maximum, which show the batch emissions), plus the time of ``close()``;
* ``cpu``: ``time.process_time()`` delta of the whole process (it includes Rerun's background threads)
  from just before the Recorder is created to just after ``close()``, minus the CPU of the same loop
  without a Recorder (input generation), divided by the number of ticks. This is the number that lowers
  the tick rate on a loaded 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CASES = ((4, 16), (64, 32))
TARGETS_MS = {(4, 16): 0.25, (64, 32): 0.6}
COMM = ("sent", "delivered", "dropped_range", "dropped_loss")
LINK_VIEW_MAX = 16  # like world.process: links drawn (log_links every tick) for teams up to this size


def _inputs(n: int, size: int, ticks: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random-walk positions ``(T, N, 2)`` and the coverage / overlap fractions of every tick."""
    rng = np.random.default_rng(seed)
    steps = np.array([[0, 0], [0, -1], [1, 0], [0, 1], [-1, 0]], dtype=np.int64)
    pos = np.empty((ticks, n, 2), dtype=np.int64)
    p = rng.integers(0, size, size=(n, 2))
    visited = np.zeros((n, size, size), dtype=bool)
    cov = np.empty(ticks)
    ov = np.empty(ticks)
    idx = np.arange(n)
    for t in range(ticks):
        p = np.clip(p + steps[rng.integers(0, 5, size=n)], 0, size - 1)
        pos[t] = p
        visited[idx, p[:, 1], p[:, 0]] = True
        count = visited.sum(axis=0)
        cov[t] = float((count > 0).mean())
        ov[t] = float((count >= 2).mean())
    return pos, cov, ov


def _walls(size: int) -> np.ndarray:
    walls = np.zeros((size, size), dtype=np.uint8)
    walls[0, :] |= 1
    walls[-1, :] |= 4
    walls[:, 0] |= 8
    walls[:, -1] |= 2
    walls[size // 2, 1 : size - 1] |= 4
    return walls


def _recorder_class(recorder_file: str | None) -> type:
    """Returns ``world.recording.Recorder``, or the ``Recorder`` of another copy of that module."""
    if not recorder_file:
        from world.recording import Recorder

        return Recorder
    import importlib.util

    spec = importlib.util.spec_from_file_location("_bench_recording_alt", recorder_file)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.Recorder


def run_case(n: int, size: int, ticks: int, *, grpc: bool = False, seed: int = 1, rate: float = 0.0,
             recorder_file: str | None = None, **rec_kwargs: object) -> dict:
    """Runs one case in this process and returns its measurements (see the module docstring).

    ``rate`` paces the loop to that many ticks per second (``0``: as fast as possible); the sleeps
    cost no CPU, but they let Rerun's threads go idle between ticks, as in the real runtime.
    """
    Recorder = _recorder_class(recorder_file)  # noqa: N806

    pos, cov, ov = _inputs(n, size, ticks, seed)
    alive = np.ones(n, dtype=bool)
    idx = np.arange(n)
    links = n <= LINK_VIEW_MAX
    pair_i, pair_j = np.triu_indices(n, 1)

    def loop(rec: object | None) -> np.ndarray:
        visited = np.zeros((n, size, size), dtype=bool)
        walls_ms = np.zeros(ticks)
        start = time.perf_counter()
        for t in range(ticks):
            if rate > 0:
                delay = start + t / rate - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            p = pos[t]
            visited[idx, p[:, 1], p[:, 0]] = True
            if t == ticks // 2:
                alive[n - 1] = False
            comm = {k: (t * (j + 1)) for j, k in enumerate(COMM)}
            if links:  # like world.process: every pair of a small team, some lost
                centres = p.astype(float) + 0.5
                segments = np.stack([centres[pair_i], centres[pair_j]], axis=1)
                delivered = (pair_i + pair_j + t) % 7 != 0
            if rec is not None:
                t0 = time.perf_counter()
                if links:
                    rec.log_links(t, segments, delivered)
                rec.log_tick(t, p, alive, visited.copy(), float(cov[t]), float(ov[t]), comm)
                walls_ms[t] = (time.perf_counter() - t0) * 1e3
            else:
                visited.copy()
        return walls_ms

    # Warm up (lazy imports, first stream / sink set-up) outside the measured region.
    with tempfile.TemporaryDirectory(prefix="bench-rec-") as tmp:
        warm = Recorder(_walls(size), n, path=Path(tmp) / "warm.rrd", recording_id="warm")
        for t in range(5):
            warm.log_tick(t, pos[t], alive, np.zeros((n, size, size), dtype=bool), 0.0, 0.0, {"sent": t})
        warm.close()
    alive[:] = True

    c0 = time.process_time()
    loop(None)
    base_cpu = time.process_time() - c0
    alive[:] = True

    with tempfile.TemporaryDirectory(prefix="bench-rec-") as tmp:
        path = Path(tmp) / "run.rrd"
        kwargs = dict(rec_kwargs)
        if grpc:
            import socket

            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                kwargs["grpc_port"] = s.getsockname()[1]
        c0 = time.process_time()
        w0 = time.perf_counter()
        rec = Recorder(_walls(size), n, path=path, recording_id=f"bench-{n}-{size}", **kwargs)
        walls_ms = loop(rec)
        t_close = time.perf_counter()
        rec.close()
        close_ms = (time.perf_counter() - t_close) * 1e3
        total_wall = time.perf_counter() - w0
        cpu = time.process_time() - c0
        size_kib = path.stat().st_size / 1024
    return {
        "robots": n,
        "size": size,
        "ticks": ticks,
        "wall_mean_ms": float(walls_ms.mean()),
        "wall_p99_ms": float(np.percentile(walls_ms, 99)),
        "wall_max_ms": float(walls_ms.max()),
        "close_ms": close_ms,
        "total_wall_s": total_wall,
        "cpu_per_tick_ms": (cpu - base_cpu) / ticks * 1e3,
        "cpu_raw_s": cpu,
        "cpu_inputs_s": base_cpu,
        "file_kib": size_kib,
    }


def main(argv: list[str] | None = None) -> int:
    from swarm.flag_types import Parser, int_range

    p = Parser(prog="python -m world.bench_recording", description=__doc__.split("\n")[0])
    p.add_argument("--ticks", type=int_range(1, 10**7), default=2000, help="ticks recorded per case (default 2000)")
    p.add_argument("--grpc", action="store_true", help="also attach a gRPC server sink (no viewer connected)")
    p.add_argument("--repeat", type=int, default=1, help="runs per case (each in its own subprocess)")
    p.add_argument("--rate", type=float, nargs="+", default=[0.0],
                   help="tick rates to pace the loop at, ticks/s (0: as fast as possible)")
    p.add_argument("--recorder-file", help="benchmark the Recorder of another copy of world/recording.py")
    p.add_argument("--batch-ticks", type=int, default=None, help="Recorder(batch_ticks=...)")
    p.add_argument("--flush-interval-s", type=float, default=None, help="Recorder(flush_interval_s=...)")
    p.add_argument("--case", help=argparse.SUPPRESS)  # "N,SIZE": run one case here and print JSON
    args = p.parse_args(argv)
    if args.case:
        n, size = (int(v) for v in args.case.split(","))
        options = (("batch_ticks", args.batch_ticks), ("flush_interval_s", args.flush_interval_s))
        kwargs = {k: v for k, v in options if v is not None}
        print(json.dumps(run_case(n, size, args.ticks, grpc=args.grpc, rate=args.rate[0],
                                  recorder_file=args.recorder_file, **kwargs)))
        return 0
    src = args.recorder_file or "world/recording.py"
    print(f"Recorder ({src}) cost per tick, {args.ticks} ticks, random walk, trail 64"
          f"{', FileSink + GrpcServerSink' if args.grpc else ', FileSink'} (cpu = whole process incl. Rerun "
          "threads and close(), minus input generation)")
    print(f"{'robots':>6} {'grid':>6} {'rate':>6} {'wall mean':>10} {'p99':>7} {'max':>7} {'close':>7} "
          f"{'cpu/tick':>9} {'target':>7} {'file':>9}")
    ok = True
    for (n, size), rate in ((c, r) for c in CASES for r in args.rate):
        for _ in range(args.repeat):
            cmd = [sys.executable, "-m", "world.bench_recording", "--case", f"{n},{size}",
                   "--ticks", str(args.ticks), "--rate", str(rate)]
            if args.grpc:
                cmd.append("--grpc")
            if args.recorder_file:
                cmd += ["--recorder-file", str(Path(args.recorder_file).resolve())]
            if args.batch_ticks is not None:
                cmd += ["--batch-ticks", str(args.batch_ticks)]
            if args.flush_interval_s is not None:
                cmd += ["--flush-interval-s", str(args.flush_interval_s)]
            out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=dict(os.environ),
                                 cwd=Path(__file__).resolve().parents[1]).stdout
            r = json.loads(out.strip().splitlines()[-1])
            target = TARGETS_MS[(n, size)]
            ok &= r["cpu_per_tick_ms"] <= target
            rate_s = f"{rate:g}" if rate > 0 else "max"
            print(f"{n:>6} {size:>3}x{size:<2} {rate_s:>6} {r['wall_mean_ms']:>8.3f}ms "
                  f"{r['wall_p99_ms']:>5.2f}ms "
                  f"{r['wall_max_ms']:>5.1f}ms {r['close_ms']:>5.0f}ms {r['cpu_per_tick_ms']:>7.3f}ms "
                  f"{target:>5.2f}ms {r['file_kib']:>7.0f}KiB")
    print("all within target" if ok else "some case above target")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
