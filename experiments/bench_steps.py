"""What each step of a tick costs each process, replayed in one process with the runtime's own functions.

    python -m experiments.bench_steps                  # 4, 16 and 64 robots, recording on
    python -m experiments.bench_steps --robots 64 --no-record
    python -m experiments.bench_steps --planners      # median Agent.step, 64 robots, japan2016hef, 5% loss

``--planners`` times each robot's ``Agent.step`` (sense, the merge of every received message, decide) alone,
one robot-tick at a time, for every built-in strategy (or ``--strategy``), and prints the median and the 90th
percentile per robot-tick beside the target of docs/performance.md: the thread's CPU time (what the step
costs, whatever else runs on the machine; the target is checked on it) and the wall clock.

One episode (dfs, 5% loss, the coverage stop off) is played as the simulator plays it, but step by step as the
processes split the work, each step timed with the wall clock (no Zenoh, no other thread: the cost of the
Python work alone). Rows are per tick; a robot's rows are summed over the team (and shown per robot):

* world, on netem's flush: ``decode_flush``; the arbitration step (``World.step`` and the intents); the next
  tick's ``pos`` and every ``obs/K`` encoded (``live_cells``, ``encode_pos``, ``encode_obs_fields``); the row
  and copies handed to the writer (``metrics_row``); world's writer thread: files (``RunFiles.tick``) and
  Rerun (``link_segments``, ``Recorder.log_links``, ``Recorder.log_tick``);
* netem: ``decode_pos``, ``decode_batch`` of every robot, ``Radio.submit``, ``Radio.due`` and the deliveries'
  blobs (``pack_delivery``, ``join_deliveries``), ``encode_flush``;
* robots: ``decode_obs`` (with the deliveries), ``Agent.step`` (sense, merge every received message, decide),
  ``encode_batch``.

Beside experiments.profile_tick (each running process's threads, measured by the kernel) this says which part
of a Python thread's CPU is the work and which is Zenoh's put and callback overhead.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from netem.core import Radio
from swarm import protocol as P
from swarm import seeding
from swarm.config import load_config_maze, resolve_run
from swarm.flag_types import Parser, add_list, add_record, int_range
from swarm.robot import wire
from swarm.robot.agent import agent_from_setup
from swarm.robot.strategies import load
from world.artifacts import RunFiles
from world.core import World
from world.metrics import metrics_row
from world.process import LINK_VIEW_MAX, RECORDED_COMM, link_segments

PROG = "python -m experiments.bench_steps"


def replay(robots: int, ticks: int, record: bool, maze: str = "2013japan", strategy: str = "dfs",
           loss: float = 0.05, step_times: list[tuple[float, float]] | None = None) -> dict[str, float]:
    """Seconds per tick of each step, keyed ``process: step`` (and each robot-tick's Agent.step appended to
    ``step_times``, as wall-clock and thread CPU seconds)."""
    cfg = resolve_run(maze, strategy, robots=robots, loss=loss, max_ticks=ticks + 1, stop_on_coverage=False)
    mz = load_config_maze(cfg)
    world = World(mz, list(cfg.starts))
    radio = Radio(robots, cfg.radio, seeding.stream(cfg.seed, seeding.NETEM))
    H, W = mz.walls.shape
    rows = mz.walls.tolist()
    cls = load(cfg.strategy_spec)
    robot_setups = [P.RobotSetup(**s) for s in cfg.robot_setups()]
    agents = [agent_from_setup(k, robots, W, H, cls, s) for k, s in enumerate(robot_setups)]
    cost: dict[str, float] = defaultdict(float)
    steps: list[tuple[float, float]] = []  # (wall, CPU) seconds of each robot-tick's Agent.step

    def timed(key: str, fn, *args):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = fn(*args)
        took = time.perf_counter() - t0
        cost[key] += took
        if fn is step_of:
            steps.append((took, time.thread_time() - c0))
        return out

    def step_of(agent, obs, inbox):
        return agent.step(obs, inbox)

    with tempfile.TemporaryDirectory(prefix="mazeswarm-steps-") as tmp:
        files = RunFiles(Path(tmp))
        recorder = None
        if record:
            from world.recording import Recorder

            recorder = Recorder(mz.walls, robots, path=Path(tmp) / "r.rrd", recording_id="steps",
                                maze_name=mz.name)
        netem_setup = P.NetemSetup(**cfg.netem_setup())
        blobs: dict[int, bytes] = {}

        def publish():
            cells = world.live_cells()
            t, first = world.t, world.t == 0
            pos = P.encode_pos(t, cells, netem_setup if first else None)
            obs = {k: P.encode_obs_fields(t, k, x, y, rows[y][x], W, H, robots, 0,
                                          blobs.get(k, P.EMPTY_DELIVERIES),
                                          robot_setups[k] if first else None)
                   for k, (x, y) in cells.items()}
            return pos, obs

        def flush_blobs(t, cells):
            items, index = radio.due(t + 1, set(cells))
            packed = [P.pack_delivery(s, p) for s, p in items]
            return {k: P.join_deliveries([packed[i] for i in got]) for k, got in index.items()}

        def arbitrate(f):
            intents = {k: m for k, m in f.intents.items() if k < robots and world.alive[k]}
            sent_from = world.positions.copy() if recorder is not None and robots <= LINK_VIEW_MAX else None
            return world.step(intents), sent_from

        for t in range(ticks):
            pos_b, obs_b = timed("world: encode pos + obs", publish)
            batches_b = {}
            for k in range(robots):
                obs, inbox = timed("robots: decode_obs", wire.decode_obs, obs_b[k])  # the robot's own
                move, out = timed("robots: Agent.step (strategy)", step_of, agents[k], obs, inbox)
                batches_b[k] = timed("robots: encode_batch", P.encode_batch, obs.t, k, out, move)
            cells = timed("netem: decode_pos", P.decode_pos, pos_b).cells
            batches, intents = {}, {}
            for k, raw in batches_b.items():
                b = timed("netem: decode_batch", P.decode_batch, raw)
                batches[k], intents[k] = b.msgs, b.move
            stats = timed("netem: Radio.submit", radio.submit, t, cells, batches)
            dl = timed("netem: Radio.due + blobs", flush_blobs, t, cells)
            links = radio.last_links.tobytes()
            flush = timed("netem: encode_flush", P.encode_flush, t, stats, intents, dl, links)
            f = timed("world: decode_flush", P.decode_flush, flush)
            res, sent_from = timed("world: arbitration (World.step)", arbitrate, f)
            blobs = f.deliveries
            row = timed("world: metrics_row + copies", lambda: (
                metrics_row(world, res, f.stats), world.live_cells(), world.positions.copy(),
                world.alive.copy(), world.visited.copy() if recorder is not None else None))
            row, live, positions, alive, visited = row
            timed("world writer: files", files.tick, row, live)
            if recorder is not None:
                if sent_from is not None:
                    seg, ok = timed("world writer: link_segments", link_segments, sent_from, f.links, robots)
                    timed("world writer: Rerun links", recorder.log_links, row["tick"], seg, ok)
                timed("world writer: Rerun tick", recorder.log_tick, row["tick"], positions, alive, visited,
                      world.coverage, world.overlap, {k: f.stats.get(f"msgs_{k}", 0) for k in RECORDED_COMM})
        files.close()
        if recorder is not None:
            recorder.close()
    if step_times is not None:
        step_times.extend(steps)
    return {k: v / ticks for k, v in cost.items()}


#: Median Agent.step per robot-tick the planners are built for (64 robots, 32x32, 5% loss), microseconds.
TARGET_US = {"dfs": 100, "frontier": 300, "commrl": 300, "memory-greedy": 300, "nearest": 300, "utility": 300,
             "minpos": 300, "auction": 300}


def planners(strategies: list[str], robots: int, ticks: int, maze: str) -> None:
    """Median and 90th percentile of Agent.step per robot-tick, one strategy after the other."""
    import numpy as np

    print(f"Agent.step per robot-tick (sense + merge + decide), {robots} robots, {maze}, 5% loss, {ticks} "
          f"ticks, coverage stop off; load average {open('/proc/loadavg').read().split()[0]}")
    for name in strategies:
        times: list[tuple[float, float]] = []
        replay(robots, ticks, False, maze=maze, strategy=name, step_times=times)
        wall, cpu = (np.asarray(times) * 1e6).T
        target = TARGET_US.get(name.split("-v")[0])
        verdict = "" if target is None else \
            f"  target <= {target}: {'met' if np.median(cpu) <= target else 'MISSED'}"
        print(f"  {name:<18} median CPU {np.median(cpu):7.1f} us  p90 {np.percentile(cpu, 90):7.1f}  "
              f"(wall clock: median {np.median(wall):7.1f}, p90 {np.percentile(wall, 90):7.1f}){verdict}",
              flush=True)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    add_list(p, "--robots", int_range(1, 256), default=None,
             help="team sizes (default 4,16,64; --planners: 64)")
    p.add_argument("--ticks", type=int_range(10, 1_000_000), default=None,
                   help="ticks per team size (default: max(150, 4000 / robots))")
    p.add_argument("--maze", default=None, help="maze (default 2013japan; --planners: japan2016hef)")
    p.add_argument("--repeat", type=int_range(1, 100), default=3,
                   help="play each team size this many times and keep each step's least cost (default 3: "
                        "on a shared machine the least is the step's own cost, the rest is others' load)")
    add_record(p, True)
    p.add_argument("--planners", action="store_true",
                   help="time Agent.step alone per robot-tick for each strategy (default 64 robots on "
                        "japan2016hef, 300 ticks)")
    add_list(p, "--strategy", default=None,
             help="strategies for --planners (default: every built-in but idle)")
    args = p.parse_args(argv)
    if args.planners:
        from swarm.robot.strategies import names

        # marl-v1 needs a policy file (and is for 16x16 mazes)
        chosen = args.strategy or [n for n in names() if not n.startswith(("idle", "marl"))]
        planners(chosen, (args.robots or [64])[0], args.ticks or 300, args.maze or "japan2016hef")
        return 0
    args.robots, args.maze = args.robots or [4, 16, 64], args.maze or "2013japan"
    print(f"per-tick cost of each step, replayed in one process (wall clock, no Zenoh), maze {args.maze}, "
          f"dfs, 5% loss, recording {'on' if args.record else 'off'}")
    for n in args.robots:
        ticks = args.ticks or max(150, 4000 // n)
        runs = [replay(n, ticks, args.record, maze=args.maze) for _ in range(args.repeat)]
        cost = {k: min(r[k] for r in runs) for k in runs[0]}
        print(f"\n{n} robots, {ticks} ticks, least of {args.repeat}: us per tick")
        totals: dict[str, float] = defaultdict(float)
        for key, s in sorted(cost.items()):
            who = key.split(":")[0]
            totals[who] += s
            each = f"  ({s / n * 1e6:,.1f} per robot)" if who == "robots" else ""
            print(f"  {s * 1e6:>10,.1f}  {key}{each}")
        print("  " + ", ".join(f"{who} {s * 1e6:,.1f}" for who, s in totals.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
