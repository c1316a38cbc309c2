"""In-process lockstep simulator: the same pure cores as the distributed runtime, no Zenoh.

It performs the steps of DESIGN section 3 in exactly the order the processes do, feeding the agents the same
msgpack bytes, so its metrics equal a real multi-process run's bit for bit (a test checks this). Use it to
develop strategies and for the strategy conformance check; experiments run the real runtime.

From the command line, one episode with the run flags of ``python -m swarm.run`` (swarm.run_flags.add_run_flags),
printing the same summary and, with ``--out DIR``, writing the same config.json, metrics.csv, trajectories.csv
and summary.json (no recording)::

    python -m swarm.sim --maze 2013japan --strategy my_strategy.py:Mine --param hand=right --loss 0.05 --out o
"""

from __future__ import annotations

import gc
import sys
import threading
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from netem.config import resolve_profile
from netem.core import Radio, RadioProfile
from swarm import seeding
from swarm.config import ConfigError, RunConfig, load_config_maze, resolve_run
from swarm.run_flags import add_run_flags, config_from_args
from swarm.flag_types import Parser, output_dir
from swarm.lockstep import Lockstep, play
from swarm.lockstep import run_summary as common_summary
from swarm.protocol import Observation, RobotSetup
from swarm.robot.agent import Agent, StrategyFailure, agent_from_setup
from swarm.robot.strategies import load
from world.core import World
from world.maze import Maze


@dataclass
class SimResult:
    summary: dict
    rows: list[dict]
    trajectories: list[tuple[int, int, int, int]]
    radio: Radio = field(repr=False)
    agents: list[Agent] = field(repr=False)
    end: str = "max-ticks"  # why the episode ended (swarm.lockstep.Lockstep.end)
    world: World | None = field(default=None, repr=False)


def simulate(maze: Maze | str, strategy: str = "dfs", robots: int = 4, loss: float | None = 0.0,
             range_px: float | None = 1500.0, seed: int = 1, max_ticks: int = 1000,
             profile: RadioProfile | str | None = None, starts: list[tuple[int, int]] | None = None, *,
             radio: str | None = None, loss_model: str | None = None, loss_range: float | None = None,
             loss_factor: float | None = None, burst_len: float | None = None,
             wall_loss: float | None = None, stop_on_coverage: bool = True,
             params: dict | None = None, team=None, robots_type: type[Robots] | None = None) -> SimResult:
    """Run one episode in this process from the run's settings (swarm.config.resolve_run): its summary,
    metrics rows and trajectories.

    The radio is resolved as for a real run: ``profile`` (default ``paper``), then the ``radio`` file, then the
    explicit settings; a None setting is "not given". ``loss`` and ``range_px`` are explicit by default (0.0 and
    1500 px): pass None to take them from the file or profile. ``team``: a team file or swarm.team.Team
    (resolve_run's). ``robots_type``: a subclass of :class:`Robots` to play the robots (a benchmark's timer).

    Raises:
        swarm.config.ConfigError: Settings that do not make a run.
    """
    if isinstance(profile, RadioProfile):
        prof = resolve_profile(profile, radio, loss=loss, range_px=range_px, loss_model=loss_model,
                               loss_range_px=loss_range, loss_factor=loss_factor, burst_len=burst_len,
                               wall_loss=wall_loss)
        extra: dict = {"radio": prof, "tick_ms": prof.tick_s * 1000.0}
    else:
        extra = {"profile": profile, "radio_file": radio, "loss": loss, "range_px": range_px,
                 "loss_model": loss_model, "loss_range_px": loss_range, "loss_factor": loss_factor,
                 "burst_len": burst_len, "wall_loss": wall_loss}
    mz = maze if isinstance(maze, Maze) else None
    cfg = resolve_run(mz or maze, strategy, params=params, robots=robots, seed=seed, max_ticks=max_ticks,
                      stop_on_coverage=stop_on_coverage, starts=starts, team=team, **extra)
    return run_config(cfg, mz, robots_type=robots_type)


def run_config(cfg: RunConfig, maze: Maze | None = None, *, robots_type: type[Robots] | None = None
               ) -> SimResult:
    """Run one episode of a resolved configuration in this process, exactly as the processes would.

    ``maze``: the configuration's maze if already loaded (else read and checked against its hash). A team's
    speed periods, corridor sensing, transmit ranges and starts are applied as world, netem and the robots
    apply them (each robot's setup built by the same RunConfig.robot_setups and swarm.robot.agent code); the
    tick is swarm.lockstep's, which world's process plays too. ``robots_type``: as :func:`simulate`'s.

    Raises:
        swarm.robot.agent.StrategyFailure: A robot's strategy failed (raised, or broke the contract).
    """
    maze = maze if maze is not None else load_config_maze(cfg)
    lock = Lockstep(cfg, maze)
    prof = cfg.radio
    net = Radio(cfg.robots, prof, seeding.stream(cfg.seed, seeding.NETEM),
                maze.walls if prof.loss_model == "walls" else None, cfg.ranges)
    minds = (robots_type or Robots).of(cfg, maze)
    with collecting_less():
        end = play(lock, minds, net)
    summary = lock.world.summary() | {"comm": dict(net.totals)}
    return SimResult(summary=summary, rows=lock.rows, trajectories=lock.trajectories, radio=net,
                     agents=minds.agents, end=end, world=lock.world)


#: The cyclic collector's first threshold while an episode plays (CPython's default: 700 allocations). A
#: tick of a large team allocates tens of thousands of containers that live for that tick only (every
#: robot's inbox, observations, the strategies' per-tick lists) and die by reference counting; with the
#: default the collector traced them again and again, a quarter of the CPU of a 256-robot tick of
#: nearest-v1. Cyclic garbage is still collected, every GC_GEN0_WHILE_PLAYING allocations.
GC_GEN0_WHILE_PLAYING = 100_000
_gc_lock = threading.Lock()
_gc_depth = [0, None]  # episodes playing in this process, and the threshold to restore after the last one


@contextmanager
def collecting_less():
    """Raise the collector's first threshold (:data:`GC_GEN0_WHILE_PLAYING`) while the block runs, and put the
    process's own back after it (after the last of several episodes playing in threads at once). A collector
    that is off (threshold 0) stays off. Collection changes no result: only when garbage is freed."""
    with _gc_lock:
        if _gc_depth[0] == 0:
            _gc_depth[1] = gc.get_threshold()
            first, *rest = _gc_depth[1]
            if first:
                gc.set_threshold(max(first, GC_GEN0_WHILE_PLAYING), *rest)
        _gc_depth[0] += 1
    try:
        yield
    finally:
        with _gc_lock:
            _gc_depth[0] -= 1
            if _gc_depth[0] == 0:
                gc.set_threshold(*_gc_depth[1])


class Robots:
    """The robots of an in-process run (swarm.lockstep.Minds): one Agent each, fed the bytes a robot process
    is fed."""

    def __init__(self, agents: list[Agent]) -> None:
        self.agents = agents
        self.obs: dict[int, Observation] = {}

    @classmethod
    def of(cls, cfg: RunConfig, maze: Maze, strategy: type | None = None) -> Robots:
        """The agents of ``cfg`` (its strategy, or the class ``strategy``), built from the robots' setups as
        the robot processes build theirs."""
        H, W = maze.walls.shape
        strat = strategy if strategy is not None else load(cfg.strategy_spec)
        return cls([agent_from_setup(k, cfg.robots, W, H, strat, RobotSetup(**setup))
                    for k, setup in enumerate(cfg.robot_setups())])

    def sense(self, observations, inbox, final: bool) -> None:
        self.obs = observations
        if final:  # no robot process is sent an observation after the last tick
            return
        agents = self.agents
        for k, obs in observations.items():
            agents[k].sense(obs, inbox.get(k, []))

    def decide(self, t, cells):
        intents, batches = {}, {}
        agents, obs = self.agents, self.obs
        for k in cells:
            intents[k], batches[k] = agents[k].act(obs[k])
        return intents, batches


# ----------------------------------------------------------------------------------------------- command line

def run_summary(cfg: RunConfig, res: SimResult, run_id: str, wall: float) -> dict:
    """summary.json of a simulated episode: the keys every engine writes (swarm.lockstep.run_summary, as
    world's process does), plus the radio's totals, without the ones only processes have (tick latencies,
    missed deadlines, per-link radio statistics)."""
    s = common_summary(cfg, res.world, run_id, wall, res.end)
    s["comm"] = res.summary["comm"]
    s["engine"] = "sim"
    return s


def write_artifacts(out: Path, cfg: RunConfig, res: SimResult, summary: dict) -> None:
    """The files a real run writes (world.artifacts.RunFiles), byte for byte the same metrics.csv and
    trajectories.csv for the same configuration."""
    from world.artifacts import RunFiles
    from world.metrics import metric_columns

    files = RunFiles(out, metric_columns(cfg.periods))  # blocked_speed with speed periods, as world
    try:
        files.config({**cfg.to_json(), "run_id": summary["run_id"], "record": False})
        by_tick: dict[int, dict[int, tuple[int, int]]] = {}
        for t, k, x, y in res.trajectories:
            by_tick.setdefault(t, {})[k] = (x, y)
        for row in res.rows:
            files.tick(row, by_tick.get(row["tick"], {}))
        files.summary(summary)
    finally:
        files.close()


def main(argv: list[str] | None = None) -> int:
    """``python -m swarm.sim``: one episode in this process (see the module docstring)."""
    p = Parser(prog="python -m swarm.sim",
               description="Run one mazeswarm episode in this process (the cores and bytes of swarm.run).")
    add_run_flags(p)
    p.add_argument("--out", default=None, type=output_dir,
                   help="also write config.json, metrics.csv, trajectories.csv and summary.json here "
                        "(a new or writable folder)")
    # swarm.run's --record/--no-record, so one command line runs on either engine: the simulator records no
    # Rerun recording, so --no-record is what it always does and --record is refused with the reason.
    from argparse import BooleanOptionalAction

    p.add_argument("--record", action=BooleanOptionalAction, default=False,
                   help="--no-record (the default) is accepted as swarm.run's flag; the simulator writes no "
                        "Rerun recording, so --record is refused (use python -m swarm.run)")
    args = p.parse_args(argv)
    if args.record:
        p.error("--record: the simulator writes no Rerun recording (recording.rrd); use python -m swarm.run, "
                "or --no-record")
    if args.clock != "lockstep":
        p.error("--clock realtime: the simulator runs the lockstep clock only (use python -m swarm.run)")
    try:
        cfg = config_from_args(args)
        maze = load_config_maze(cfg)
    except ConfigError as e:
        p.error(str(e))
    t0 = time.perf_counter()
    try:
        res = run_config(cfg, maze)
    except StrategyFailure as e:  # one line: the strategy, the robot, the tick, the error
        print(f"python -m swarm.sim: run failed: {e}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    summary = run_summary(cfg, res, f"sim-{uuid.uuid4().hex[:8]}", wall)
    if args.out is not None:
        write_artifacts(Path(args.out), cfg, res, summary)
    from swarm.launch.cli import format_summary  # the launcher's wording (imported late: it pulls in zenoh)

    print(format_summary(summary))
    if args.out is not None:
        print(f"wrote {args.out}/ (config.json, metrics.csv, trajectories.csv, summary.json)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
