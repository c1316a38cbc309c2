"""How one episode is run: an :class:`Engine`, made once per worker (thread or process) and reused.

``Engine.run(episode, out_dir) -> summary`` writes the episode's files into ``out_dir`` (``config.json``,
``metrics.csv``, ``trajectories.csv``, ``summary.json``, and what else the engine has) and returns its
summary; it raises on a failed run. ``Engine.close()`` releases what the engine holds. Engines:

* ``runtime`` (the default): the real multi-process runtime (world + netem + one process per robot over
  Zenoh), its processes started once per worker and team size and reused for every episode
  (``swarm.launch.Swarm``, a persistent swarm; restarted after a process dies); with ``--fresh-processes``
  (``EngineSpec.fresh_processes``) started afresh for each episode (``swarm.launch.run``), as before
  persistent swarms existed: the same files either way (tests/test_swarm.py);
* ``sim``: the in-process simulator (``swarm.sim.run_config``), which runs the same pure cores in the same
  order and writes the same files through ``world.artifacts``, so every deterministic column of the table is
  the same as the runtime's (tests/test_engines.py compares them).

An engine that keeps processes between episodes (the persistent runtime) starts them on first use, reuses
them in ``run`` and stops them in ``close``.
"""

from __future__ import annotations

import time
import uuid
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from experiments.episodes import RUN_FILES, Episode

DEFAULT_EPISODE_TIMEOUT = 600.0


@dataclass(frozen=True)
class EngineSpec:
    """What makes an engine (picklable: it travels to worker processes and cluster workers).

    Attributes:
        name: A key of :data:`ENGINES`.
        record: Write each episode's Rerun recording (runtime only).
        episode_timeout: Bound on one episode, seconds (runtime; a simulated episode is bounded by its ticks).
    """

    name: str = "runtime"
    record: bool = False
    episode_timeout: float = DEFAULT_EPISODE_TIMEOUT
    log_dir: str | None = None  # persistent runtime: where each worker's processes log (None: a temp folder)
    fresh_processes: bool = False  # runtime: new processes for every episode (swarm.launch.run)


class Engine(ABC):
    """Runs episodes one at a time; one instance per worker, reused for many episodes."""

    #: The ``--engine`` name.
    name: ClassVar[str]
    #: How one machine runs several at once: ``threads`` (the work happens in child processes) or
    #: ``processes`` (the work happens in this interpreter, so threads would share one GIL).
    pool: ClassVar[str]
    #: Whether it can write a Rerun recording (``--record``).
    records: ClassVar[bool] = False

    def __init__(self, spec: EngineSpec) -> None:
        self.spec = spec

    @abstractmethod
    def run(self, episode: Episode, out_dir: Path) -> dict:
        """Run ``episode`` into ``out_dir``; return its summary.

        Raises:
            Exception: The episode did not complete (the message, one line, says why).
        """

    def interrupt(self) -> None:
        """From another thread (the sweep got SIGTERM): end the episode running now at once, by pid; it fails
        and the engine can still be closed. Nothing to do for an engine without processes of its own."""

    def close(self) -> None:
        """Release what the engine holds (processes, sessions); it is not used again."""

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RuntimeEngine(Engine):
    """The real runtime. By default through a persistent swarm (``swarm.launch.Swarm``): this worker's world,
    netem and robot processes are started on its first episode and play every later one (restarted with
    another team size, or after a process died); ``close`` stops them. The processes log to one folder per
    worker under ``EngineSpec.log_dir`` (episode folders get no ``logs/``). With ``fresh_processes``, new
    processes for every episode (``swarm.launch.run``; each episode folder gets its ``logs/``)."""

    name = "runtime"
    pool = "threads"
    records = True

    def __init__(self, spec: EngineSpec) -> None:
        super().__init__(spec)
        self._swarm = None
        self._started: list = []  # --fresh-processes: the processes of the episode being run

    def run(self, episode: Episode, out_dir: Path) -> dict:
        if self.spec.fresh_processes:
            from swarm.launch import RunSpec, run

            self._started = []
            return run(RunSpec(config=episode.config, out=str(out_dir), record=self.spec.record,
                               timeout=self.spec.episode_timeout), started=self._started)
        if self._swarm is None:
            import os
            import socket
            import tempfile
            import threading

            from swarm.launch import Swarm

            worker = f"{socket.gethostname()}-{os.getpid()}-{threading.get_ident()}"
            if self.spec.log_dir is not None:
                logs = Path(self.spec.log_dir) / worker
            else:
                logs = Path(tempfile.mkdtemp(prefix=f"mazeswarm-swarm-{worker}-"))
            self._swarm = Swarm(episode.config.robots, logs)
        return self._swarm.run(episode.config, Path(out_dir), record=self.spec.record,
                               timeout=self.spec.episode_timeout)

    def interrupt(self) -> None:
        swarm = self._swarm
        if swarm is not None:
            swarm.interrupt()
        for c in list(self._started):  # by pid: world fails the run ("interrupted"), the launcher stops the rest
            if c.proc.poll() is None:
                c.proc.terminate()

    def close(self) -> None:
        if self._swarm is not None:
            self._swarm.stop()
            self._swarm = None


class SimEngine(Engine):
    """The in-process simulator, writing the runtime's files (``world.artifacts``) and summary."""

    name = "sim"
    pool = "processes"

    def __init__(self, spec: EngineSpec) -> None:
        super().__init__(spec)
        self._mazes: dict[str, object] = {}  # maze id -> Maze: loaded and hash-checked once per worker
        self._versions: dict[str, str] | None = None  # package versions: looked up once (4 ms a time)

    def run(self, episode: Episode, out_dir: Path) -> dict:
        from swarm.config import load_config_maze
        from swarm.sim import run_config
        from world.artifacts import RunFiles
        from world.metrics import metric_columns
        from world.process import versions

        cfg = episode.config
        maze = self._mazes.get(cfg.maze_id)
        if maze is None:
            maze = self._mazes[cfg.maze_id] = load_config_maze(cfg)
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        for stale in RUN_FILES:
            (out_dir / stale).unlink(missing_ok=True)
        run_id = uuid.uuid4().hex[:12]
        files = RunFiles(out_dir, metric_columns(cfg.periods))  # as world's play: blocked_speed with periods
        try:
            if self._versions is None:
                self._versions = versions()
            # what world's record_config writes (world/process.py), the versions looked up once
            files.config({**cfg.to_json(), "run_id": run_id, "record": False, "versions": self._versions})
            t0 = time.monotonic()
            res = run_config(cfg, maze)
            wall = time.monotonic() - t0
            for row in res.rows:
                files.metrics.write(row)
            # world writes each tick's live robots in id order
            files.trajectories.write_many([list(t) for t in sorted(res.trajectories)])
            summary = sim_summary(cfg, res, run_id, wall)
            files.summary(summary)
        finally:
            files.close()
        return summary


def sim_summary(cfg, res, run_id: str, wall: float) -> dict:
    """The summary.json world's ``build_summary`` (world/process.py) writes, from a simulated episode.

    Every deterministic field is world's; ``wall_s`` and ``ticks_per_s`` are the simulator's own timing, and
    ``tick_latency_ms`` (observation published to netem's flush received) has no meaning in one process and is
    left out.
    """
    from swarm.lockstep import run_summary

    s = run_summary(cfg, res.world, run_id, wall, res.end)  # every engine's part, as world's build_summary
    s["world_dropped"] = {"bad": 0, "stale": 0, "impostor": 0}
    s["missed_deadlines"] = 0
    s["missed_by_robot"] = {}
    s["tick_overruns"] = 0
    # what world adds from netem's stats (netem/process.py _on_stats)
    s["comm"] = dict(res.radio.totals)
    s["links"] = res.radio.link_table()
    s["netem_dropped"] = {"bad": 0, "stale": 0, "impostor": 0}
    s["netem_radio"] = res.radio.profile.to_dict()
    return s


#: ``--engine`` name -> class.
ENGINES: dict[str, type[Engine]] = {cls.name: cls for cls in (RuntimeEngine, SimEngine)}
#: Summary fields that are timing, not results (they differ between runs and between engines).
TIMING_SUMMARY_FIELDS = ("run_id", "wall_s", "ticks_per_s", "tick_latency_ms")


def make_engine(spec: EngineSpec) -> Engine:
    """The engine ``spec`` names.

    Raises:
        KeyError: An unknown engine name.
    """
    return ENGINES[spec.name](spec)
