"""Benchmark: how the three engines scale with the team size: ticks/s, CPU per tick per process kind, RSS.

    python -m experiments.bench_scale                          # N = 4..128, every engine, short windows
    python -m experiments.bench_scale --sizes 4,16,64 --engines sim,floor --ticks 200
    python -m experiments.bench_scale --large                  # 256 robots on a 64x64 maze, every built-in

For each N on a 32x32 maze (``japan2016hef``, dfs, 5% loss, the coverage stop off):

* **runtime**: a real run (experiments.floor.driver.measure_runtime: world + netem + N robot processes, no
  recording unless ``--record``), ``--warmup`` ticks, then a window of ``--ticks``;
* **floor**: the same-topology floor (experiments.floor, ``direct``: the runtime's processes, links and
  messages with no work) over the same window;
* **sim**: the in-process simulator (swarm.sim), all N robots in this process.

Each process measures its own CPU over the window (swarm.transport.probe); RSS is sampled from ``/proc``
while the run lasts (the peak per process). A team the machine cannot hold (swarm.launch.capacity) is refused
with the reason, unless ``--oversubscribe``. The figure (``--plot``) is seconds per tick against N, log-log,
with ideal O(N) and O(N^2) lines through the smallest N; the fitted exponent of each engine (the slope of
log seconds-per-tick on log N) is printed.
"""

from __future__ import annotations

import gc
import json
import math
import os
import resource
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from swarm.flag_types import Parser, add_list, int_range

PROG = "python -m experiments.bench_scale"
ENGINES = ("runtime", "floor", "sim")
KINDS = ("world", "netem", "robot")


@dataclass
class Point:
    """One engine at one team size."""

    engine: str
    robots: int
    ticks_per_s: float
    cpu_ms: dict[str, float] = field(default_factory=dict)  # per tick, by process kind (robots summed)
    rss_mb: dict[str, float] = field(default_factory=dict)  # peak, by kind (robots: the largest one)
    load: float | None = None  # 1-minute load average just before the measurement


class RssSampler:
    """Peak RSS of this process's children, by kind, sampled from /proc every ``period`` s in a thread."""

    def __init__(self, period: float = 0.5) -> None:
        self.period = period
        self.peak: dict[int, tuple[str, int]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> RssSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        me = str(os.getpid())
        while not self._stop.is_set():
            for pid in os.listdir("/proc"):
                if not pid.isdigit():
                    continue
                try:
                    with open(f"/proc/{pid}/stat", "rb") as f:
                        ppid = f.read().rsplit(b")", 1)[1].split()[1].decode()
                    if ppid != me:
                        continue
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        args = f.read().decode(errors="replace").split("\0")
                    with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as f:
                        rss = next((int(line.split()[1]) for line in f if line.startswith("VmRSS:")), 0)
                except (OSError, IndexError, ValueError):
                    continue
                kind = _kind(args)
                old = self.peak.get(int(pid), (kind, 0))[1]
                self.peak[int(pid)] = (kind, max(old, rss << 10))
            self._stop.wait(self.period)

    def by_kind(self) -> dict[str, float]:
        """MB: world's and netem's peak, and the largest robot's."""
        out: dict[str, float] = {}
        for kind, rss in self.peak.values():
            out[kind] = max(out.get(kind, 0.0), rss / 1e6)
        return out


def _kind(args: list[str]) -> str:
    """world, netem or robot, from a child's command line (``-m MODULE`` or the floor's ``-m roles ROLE``)."""
    if "-m" not in args:
        return "other"
    i = args.index("-m")
    name = args[i + 2] if args[i + 1] == "experiments.floor.roles" and len(args) > i + 2 else args[i + 1]
    return "robot" if "robot" in name else "world" if "world" in name else "netem"


def _capacity(n: int, oversubscribe: bool) -> str | None:
    """The reason this machine cannot hold n robots (None: it can, or --oversubscribe)."""
    if oversubscribe:
        return None
    from swarm.launch.capacity import CapacityError, check_team

    try:
        check_team(n)
    except CapacityError as e:
        return str(e)
    return None


def measure_process_engine(engine: str, n: int, warmup: int, ticks: int, maze: str, strategy: str,
                           record: bool) -> Point:
    from experiments.floor.driver import measure_runtime, run_floor

    with RssSampler() as rss:
        if engine == "runtime":
            m, _ = measure_runtime(n, warmup=warmup, ticks=ticks, maze=maze, strategy=strategy, loss=0.05,
                                   record=record)
        else:
            m = run_floor("direct", n, warmup=warmup, ticks=ticks, maze=maze, loss=0.05)
    return Point(engine, n, m.ticks_per_s, {k: m.cpu(k)[0] * 1e3 for k in KINDS}, rss.by_kind())


def measure_sim(n: int, warmup: int, ticks: int, maze, strategy: str) -> Point:
    """The simulator: one episode of ``warmup + ticks`` ticks; its rate over the whole episode, setup included
    (a lower bound: the difference of two episodes is too noisy on a shared machine)."""
    from swarm.sim import simulate

    w0, c0 = time.perf_counter(), time.process_time()
    simulate(maze, strategy, robots=n, loss=0.05, max_ticks=warmup + ticks, stop_on_coverage=False)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3  # kB -> MB: this process's peak so far
    return Point("sim", n, (warmup + ticks) / wall, {"robot": cpu / (warmup + ticks) * 1e3}, {"sim": peak})


def save_points(points: list[Point], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([asdict(q) for q in points], indent=1) + "\n")


def load_points(path: Path) -> list[Point]:
    """Points a run saved with ``--save``.

    Raises:
        ValueError: The file is missing or not such a list (one line naming it).
    """
    try:
        raw = json.loads(path.read_text())
        points = [Point(**q) for q in raw]
    except (OSError, ValueError, TypeError) as e:
        raise ValueError(f"--add {path}: not points saved by --save ({type(e).__name__}: {e})") from None
    if not all(q.engine in ENGINES and isinstance(q.robots, int) and q.ticks_per_s > 0 for q in points):
        raise ValueError(f"--add {path}: not points saved by --save (bad engine, N or rate)")
    return points


def exponent(points: list[Point]) -> float:
    """Slope of log(seconds per tick) on log(N)."""
    xs = np.log([p.robots for p in points])
    ys = np.log([1.0 / p.ticks_per_s for p in points])
    return float(np.polyfit(xs, ys, 1)[0]) if len(points) > 1 else math.nan


def plot(results: dict[str, list[Point]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for engine, pts in results.items():
        if not pts:
            continue
        ns = np.array([p.robots for p in pts], dtype=float)
        label = f"{engine} (exponent {exponent(pts):.2f})"
        ax.loglog(ns, [1e3 / p.ticks_per_s for p in pts], "o-", label=label)
    every = sorted({p.robots for pts in results.values() for p in pts})
    first = [min(pts, key=lambda p: p.robots) for pts in results.values() if pts]
    if every and first:
        base = min(first, key=lambda p: 1.0 / p.ticks_per_s)
        ns = np.array(every, dtype=float)
        t0 = 1e3 / base.ticks_per_s
        ax.loglog(ns, t0 * ns / base.robots, "k--", lw=0.8, label="ideal O(N)")
        ax.loglog(ns, t0 * (ns / base.robots) ** 2, "k:", lw=0.8, label="ideal O(N^2)")
    ax.set_xlabel("robots N")
    ax.set_ylabel("ms per tick")
    ax.set_title("mazeswarm: time per tick against team size (32x32, dfs, 5% loss)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


class TimedRobots:
    """Mixed into swarm.sim.Robots by :func:`timed_robots`: the robots' own time (every agent's sense and
    act, and the simulator's loop over them), wall and this process's CPU, and when the episode's first
    sensing began (the end of its set-up)."""

    wall = cpu = 0.0
    started: tuple[float, float] | None = None  # (wall, CPU) clocks at tick 0's sensing
    instance: TimedRobots | None = None  # the one episode's robots (a class is made per episode)

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        type(self).instance = self

    def sense(self, observations, inbox, final: bool) -> None:
        w0, c0 = time.perf_counter(), time.process_time()
        if self.started is None:
            self.started = (w0, c0)
        super().sense(observations, inbox, final)
        self.wall += time.perf_counter() - w0
        self.cpu += time.process_time() - c0

    def decide(self, t, cells):
        w0, c0 = time.perf_counter(), time.process_time()
        out = super().decide(t, cells)
        self.wall += time.perf_counter() - w0
        self.cpu += time.process_time() - c0
        return out


def timed_robots() -> type:
    """A new swarm.sim.Robots class with :class:`TimedRobots`' clocks, for one episode."""
    from swarm.sim import Robots

    return type("TimedSimRobots", (TimedRobots, Robots), {})


@dataclass
class LargeRow:
    """One strategy's 256-robot episode: rates over the whole episode (set-up included, a lower bound) by the
    wall clock and by this process's CPU time, and a tick's CPU split into the robots' steps and the rest."""

    strategy: str
    load: float  # 1-minute load average just before it
    ticks: int
    wall_s: float
    cpu_s: float
    setup_cpu_s: float  # before tick 0's sensing: config, world, radio, the 256 agents
    robots_cpu_s: float  # the agents' sense and act (and the simulator's loop over them)

    @property
    def wall_rate(self) -> float:
        return self.ticks / self.wall_s

    @property
    def cpu_rate(self) -> float:
        return self.ticks / self.cpu_s

    @property
    def rest_cpu_s(self) -> float:
        """The simulator's own work while it plays: radio, deliveries, arbitration, metrics, observations."""
        return self.cpu_s - self.setup_cpu_s - self.robots_cpu_s


def measure_large(maze, sid: str, ticks: int, robots: int = 256) -> LargeRow:
    """One episode of ``sid`` (5% loss, no coverage stop), timed whole and split (:class:`LargeRow`)."""
    from swarm.sim import simulate

    kind = timed_robots()
    gc.collect()  # the earlier episodes' cyclic garbage, which a collection inside this one would trace
    load = os.getloadavg()[0]
    w0, c0 = time.perf_counter(), time.process_time()
    simulate(maze, sid, robots=robots, loss=0.05, max_ticks=ticks, stop_on_coverage=False, robots_type=kind)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    timer = kind.instance
    return LargeRow(sid, load, ticks, wall, cpu, timer.started[1] - c0, timer.cpu)


def large(ticks: int, robots: int = 256, strategies: list[str] | None = None, size: int = 64) -> None:
    """256 robots on a generated 64x64 maze in the simulator, every built-in but idle, marl and reference
    (or ``strategies``): ticks/s against the targets, by the wall clock and by CPU time, and where a tick's
    CPU goes. A loaded machine slows the wall clock; CPU time shows what one free core would do."""
    from swarm.robot.strategies import names
    from world.generate import generate_maze

    maze = generate_maze(size, seed=1, loops=0.1)
    # A process's first agent on a map this large imports scipy for its searches (swarm.robot.search): a
    # one-time cost of the process, not of an episode, so it is taken here, timed, and left out of the rows.
    from swarm.robot import search

    w0, c0 = time.perf_counter(), time.process_time()
    search.load_csgraph()
    print(f"\none-time import of scipy for the agents' searches (search.load_csgraph): "
          f"{time.process_time() - c0:.2f} s CPU, {time.perf_counter() - w0:.2f} s wall (0 when this process "
          f"had it already); not in the rows below")
    print(f"simulator, {robots} robots, {maze.name}, 5% loss, {ticks} ticks (setup included), no coverage "
          f"stop; wall and CPU (this process's time.process_time) ticks/s; CPU ms per tick: robots' steps "
          f"(agents' sense + act) / the rest (radio, deliveries, arbitration, metrics, observations); set-up "
          f"CPU s")
    print(f"  {'strategy':<22} {'load':>5} {'wall/s':>7} {'CPU/s':>7} {'robots':>7} {'rest':>6} "
          f"{'setup':>6}  target: wall, CPU")
    for sid in strategies or names():
        # marl-v1 needs a policy file (and is for 16x16 mazes); reference-v1 replays a plan that
        # experiments.reference computes for a given maze and team (a proof device, not a planner)
        if strategies is None and sid.startswith(("idle", "marl", "reference")):
            continue
        target = 20.0 if sid.startswith(("dfs", "nearest")) else 5.0
        r = measure_large(maze, sid, ticks, robots)
        verdict = ", ".join("met" if rate >= target else "MISSED" for rate in (r.wall_rate, r.cpu_rate))
        per_tick = f"{r.robots_cpu_s / ticks * 1e3:>7.1f} {r.rest_cpu_s / ticks * 1e3:>6.1f}"
        print(f"  {sid:<22} {r.load:>5.1f} {r.wall_rate:>7.1f} {r.cpu_rate:>7.1f} {per_tick} "
              f"{r.setup_cpu_s:>6.2f}  >= {target:g}: {verdict}", flush=True)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    add_list(p, "--sizes", int_range(1, 1024), default=[4, 8, 16, 32, 64, 128],
             help="team sizes (default 4,8,16,32,64,128; 256 where memory allows)")
    add_list(p, "--engines", str, default=list(ENGINES), help="runtime, floor, sim (default all)")
    p.add_argument("--ticks", type=int_range(10, 1_000_000), default=None,
                   help="measured ticks per run (default max(60, 3000 / N))")
    p.add_argument("--warmup", type=int_range(1, 100_000), default=30, help="ticks before the window (30)")
    p.add_argument("--maze", default="japan2016hef", help="maze (default japan2016hef, 32x32)")
    p.add_argument("--strategy", default="dfs", help="strategy (default dfs)")
    p.add_argument("--record", action="store_true", help="the runtime records its Rerun file too")
    p.add_argument("--oversubscribe", action="store_true",
                   help="start teams swarm.launch.capacity would refuse on this machine")
    p.add_argument("--plot", type=Path, default=Path("bench_scale.png"),
                   help="figure (default bench_scale.png)")
    p.add_argument("--save", type=Path, default=None,
                   help="also write the points measured to this JSON file (for --add)")
    p.add_argument("--add", type=Path, action="append", default=[],
                   help="points an earlier run saved (--save): kept where this run did not measure the same "
                        "engine and N, and drawn and fitted with this run's (re-measure one size on a shared "
                        "machine); repeatable")
    p.add_argument("--large", action="store_true",
                   help="also the simulator with 256 robots on a 64x64 maze, every built-in")
    p.add_argument("--large-ticks", type=int_range(5, 100_000), default=30, help="ticks of --large (30)")
    args = p.parse_args(argv)
    bad = sorted(set(args.engines) - set(ENGINES))
    if bad:
        p.error(f"--engines: unknown {', '.join(bad)} (known: {', '.join(ENGINES)})")
    print(f"{PROG}: {args.maze}, {args.strategy}, 5% loss; {args.warmup} warm-up ticks, then the window; "
          f"load average {os.getloadavg()[0]:.2f} (2 shared cores: figures vary between runs)")
    print(f"{'engine':<8} {'N':>4} {'load':>5} {'ticks':>6} {'ticks/s':>9} {'ms/tick':>8}  CPU ms per tick "
          f"(world / netem / robots summed)   peak RSS MB (world / netem / largest robot)")
    try:
        earlier = [pt for path in args.add for pt in load_points(path)]
    except ValueError as e:
        p.error(str(e))
    results: dict[str, list[Point]] = {e: [] for e in args.engines}
    from swarm.launch import RunFailed

    for n in args.sizes:
        ticks = args.ticks or max(60, 3000 // n)
        for engine in args.engines:
            if engine != "sim":
                why = _capacity(n, args.oversubscribe)
                if why:
                    print(f"{engine:<8} {n:>4}  refused: {why}", flush=True)
                    continue
            load = os.getloadavg()[0]  # before this measurement: the machine is shared
            try:
                if engine == "sim":
                    pt = measure_sim(n, args.warmup, ticks, args.maze, args.strategy)
                else:
                    pt = measure_process_engine(engine, n, args.warmup, ticks, args.maze, args.strategy,
                                                args.record)
            except (RunFailed, RuntimeError) as e:
                print(f"{engine:<8} {n:>4} {load:>5.1f}  failed: {' '.join(str(e).split())[:300]}", flush=True)
                continue
            pt.load = load
            results[engine].append(pt)
            cpu = " / ".join(f"{pt.cpu_ms.get(k, 0.0):.2f}" for k in KINDS) if engine != "sim" else \
                f"{pt.cpu_ms['robot']:.2f} (one process)"
            rss = " / ".join(f"{pt.rss_mb.get(k, 0.0):.0f}" for k in KINDS) if engine != "sim" else \
                f"{pt.rss_mb['sim']:.0f} (this process)"
            print(f"{engine:<8} {n:>4} {load:>5.1f} {ticks:>6} {pt.ticks_per_s:>9,.1f} {1e3 / pt.ticks_per_s:>8.2f}  "
                  f"{cpu:<34} {rss}", flush=True)
    if args.save is not None:
        save_points([q for pts in results.values() for q in pts], args.save)
    measured = {(q.engine, q.robots) for pts in results.values() for q in pts}
    for q in earlier:
        if (q.engine, q.robots) not in measured:
            print(f"{q.engine:<8} {q.robots:>4}  from {', '.join(map(str, args.add))}: {q.ticks_per_s:,.1f} "
                  f"ticks/s (load {q.load if q.load is not None else '?'} before it)")
            results.setdefault(q.engine, []).append(q)
    for pts in results.values():
        pts.sort(key=lambda q: q.robots)
    print("\nfitted exponent of seconds per tick against N (1: linear, 2: quadratic):")
    for engine, pts in results.items():
        if pts:
            print(f"  {engine:<8} {exponent(pts):.2f}  over N = {', '.join(str(q.robots) for q in pts)}")
    if any(results.values()):
        plot(results, args.plot)
        print(f"figure: {args.plot}")
    if args.large:
        large(args.large_ticks)
    return 0


if __name__ == "__main__":
    sys.exit(main())
