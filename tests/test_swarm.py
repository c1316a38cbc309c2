"""Persistent swarms (swarm.launch.Swarm): the same processes play episode after episode, and each episode's
files are those of a fresh-process run of the same configuration."""

from __future__ import annotations

import json
import os
import signal
import threading

import pytest

from swarm.config import resolve_run
from swarm.launch import RunFailed, RunSpec, Swarm, run
from tests.conftest import cmdline, wait_until

pytestmark = pytest.mark.e2e

#: summary.json and config.json fields that name the processes or time them, not the episode's results.
RUN_FIELDS = {"run_id", "wall_s", "ticks_per_s", "tick_latency_ms", "record"}


def _same_files(a, b) -> None:
    for name in ("metrics.csv", "trajectories.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for name in ("summary.json", "config.json"):
        ja, jb = (json.loads((d / name).read_text()) for d in (a, b))
        assert {k: v for k, v in ja.items() if k not in RUN_FIELDS} == \
               {k: v for k, v in jb.items() if k not in RUN_FIELDS}, name


# Consecutive episodes change the maze, the strategy, the loss and the seed (and the loss model's inputs).
GRID = [
    dict(maze="2013japan", strategy="dfs", loss=0.05, seed=1),
    dict(maze="2012japan-ef", strategy="commrl", loss=0.1, seed=2, range_px=900.0),
    dict(maze="2011minos", strategy="frontier", loss=0.0, seed=3, loss_model="walls"),
    dict(maze="2013japan", strategy="memory-greedy", loss=0.02, seed=4, max_ticks=90),
]


def test_each_episode_of_a_persistent_swarm_equals_a_fresh_run(tmp_path):
    cfgs = [resolve_run(robots=4, **g) for g in GRID]
    with Swarm(4, tmp_path / "logs") as swarm:
        for i, cfg in enumerate(cfgs):
            swarm.run(cfg, tmp_path / f"swarm{i}")
        assert (swarm.starts, swarm.episodes) == (1, len(cfgs))  # one set of processes played them all
    for i, cfg in enumerate(cfgs):
        run(RunSpec(config=cfg, out=str(tmp_path / f"fresh{i}"), record=False))
        _same_files(tmp_path / f"swarm{i}", tmp_path / f"fresh{i}")


def test_a_new_team_size_restarts_the_processes_with_that_size(tmp_path):
    cfgs = [resolve_run("2013japan", "dfs", robots=3, seed=5, loss=0.05),
            resolve_run("2013japan", "dfs", robots=5, seed=5, loss=0.05),
            resolve_run("2012japan-ef", "frontier", robots=5, seed=6, loss=0.05)]
    with Swarm(3, tmp_path / "logs") as swarm:
        for i, cfg in enumerate(cfgs):
            swarm.run(cfg, tmp_path / f"swarm{i}")
        assert (swarm.starts, swarm.robots) == (2, 5)
    for i, cfg in enumerate(cfgs):
        run(RunSpec(config=cfg, out=str(tmp_path / f"fresh{i}"), record=False))
        _same_files(tmp_path / f"swarm{i}", tmp_path / f"fresh{i}")


def test_a_process_that_dies_fails_only_its_episode_and_the_swarm_restarts(tmp_path):
    slow = resolve_run("2013japan", "dfs", robots=4, seed=7, max_ticks=100_000, stop_on_coverage=False)
    after = resolve_run("2012japan-ef", "commrl", robots=4, seed=8, loss=0.05)
    errors: list[BaseException] = []
    with Swarm(4, tmp_path / "logs") as swarm:
        swarm.start()
        robot1 = next(c.proc.pid for c in swarm.children if c.name == "robot 1")
        assert "swarm.robot" in cmdline(robot1)

        def play() -> None:
            try:
                swarm.run(slow, tmp_path / "killed")
            except RunFailed as e:
                errors.append(e)

        player = threading.Thread(target=play)
        player.start()
        assert wait_until(lambda: (tmp_path / "killed" / "metrics.csv").exists()
                          and (tmp_path / "killed" / "metrics.csv").stat().st_size > 2000, 60)
        os.kill(robot1, signal.SIGKILL)
        player.join(timeout=60)
        assert not player.is_alive() and len(errors) == 1, errors
        assert "robot 1" in str(errors[0]) or "world" in str(errors[0]), errors
        assert not swarm.alive  # everything it started is ended
        swarm.run(after, tmp_path / "after")
        assert swarm.starts == 2
    run(RunSpec(config=after, out=str(tmp_path / "fresh"), record=False))
    _same_files(tmp_path / "after", tmp_path / "fresh")


def test_a_recorded_episode_through_a_persistent_swarm_is_readable(tmp_path):
    from world.rrd import read_scalar_series

    cfg = resolve_run("2013japan", "dfs", robots=4, seed=2, loss=0.05)
    with Swarm(4, tmp_path / "logs") as swarm:
        for i in range(2):
            summary = swarm.run(cfg, tmp_path / f"e{i}", record=True)
    for i in range(2):
        series = read_scalar_series(tmp_path / f"e{i}" / "recording.rrd", "metrics/coverage")
        assert max(series) == summary["ticks"]


def test_many_recorded_episodes_leave_no_threads_descriptors_or_sockets_behind(tmp_path):
    """What the soak (python -m experiments.soak) measures at length, briefly: after warm-up, every process
    of a persistent swarm holds exactly as many threads, descriptors and sockets after each episode (a leaked
    Rerun stream, file or Zenoh link would show)."""
    from experiments.soak import proc_sample

    counts = []
    with Swarm(4, tmp_path / "logs") as swarm:
        for i in range(6):
            swarm.run(resolve_run("2013japan", "dfs", robots=4, seed=i + 1, loss=0.05), tmp_path / str(i),
                      record=True)
            counts.append({c.name: {k: v for k, v in proc_sample(c.proc.pid).items() if k != "rss"}
                           for c in swarm.children})
        assert swarm.starts == 1
    for later in counts[2:]:
        for name, c in later.items():
            assert c["fds"] == counts[1][name]["fds"] and c["sockets"] == counts[1][name]["sockets"], (name, c)
            assert c["threads"] <= counts[1][name]["threads"] + 1, (name, c)  # Zenoh's timer may come and go
