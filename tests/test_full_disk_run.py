"""A run on a full disk names the process that failed and "no space left on device"; world's writer thread
fails the episode at once instead of dying silently while ticks go on.

The full disk is the kernel's ENOSPC: world's rows written to ``/dev/full``, and, where unprivileged user
namespaces allow it, a whole ``swarm.run`` into a real 400 KiB tmpfs."""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
from pathlib import Path
from types import SimpleNamespace

import pytest

from tests.conftest import REPO


class _Publisher:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, payload) -> None:
        self.sent.append(payload)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_tick_the_disk_refuses_fails_the_episode_naming_the_file_and_drain_returns(tmp_path):
    from swarm.config import resolve_run
    from world.artifacts import RowWriter, RunFiles
    from world.maze import load_maze
    from world.process import WorldLoop

    cfg = resolve_run("2013japan", "dfs", robots=2, max_ticks=10)
    node = SimpleNamespace(lock=threading.Lock(), dropped={}, pub_done=_Publisher())
    files = RunFiles(tmp_path)
    files.trajectories.close()
    files.trajectories = RowWriter(Path("/dev/full"), ("tick", "robot", "x", "y"))  # every flush: ENOSPC
    loop = WorldLoop(node, 0, load_maze("2013japan"), cfg, files, None)
    loop._record(loop.lockstep.first_row)  # tick 0's row, as start() hands it to the writer thread
    assert loop.finished.wait(10), "the writer's failure did not end the episode"
    assert loop.error == "cannot write /dev/full: No space left on device", loop.error
    assert node.pub_done.sent, "netem and the robots were not told the episode ended"
    loop._record(loop.lockstep.first_row)  # a tick queued after the failure is taken and dropped: drain still returns
    done = threading.Thread(target=loop.drain, daemon=True)
    done.start()
    done.join(10)
    assert not done.is_alive()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_the_last_ticks_the_disk_refuses_after_the_episode_ended_still_fail_it(tmp_path):
    from swarm.config import resolve_run
    from world.artifacts import RowWriter, RunFiles
    from world.maze import load_maze
    from world.process import WorldLoop

    cfg = resolve_run("2013japan", "dfs", robots=2, max_ticks=10)
    node = SimpleNamespace(lock=threading.Lock(), dropped={}, pub_done=_Publisher())
    files = RunFiles(tmp_path)
    files.metrics.close()
    files.metrics = RowWriter(Path("/dev/full"), ("tick",))
    loop = WorldLoop(node, 0, load_maze("2013japan"), cfg, files, None)
    with loop.lock:
        loop._finish("max-ticks")  # the episode is over; its last tick is still queued for the writer
        loop._record(loop.lockstep.first_row)
    loop.drain()
    assert loop.error == "cannot write /dev/full: No space left on device", loop.error


def _tmpfs_works() -> bool:
    if shutil.which("unshare") is None:
        return False
    try:
        return subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                              capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.mark.e2e
@pytest.mark.skipif(not _tmpfs_works(), reason="no unprivileged user namespace to mount a small tmpfs in")
def test_swarm_run_on_a_full_disk_names_world_and_no_space_left_on_device(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    command = [sys.executable, "-m", "swarm.run", "--maze", "2013japan", "--strategy", "dfs", "--max-ticks",
               "5000", "--fixed-horizon", "--run-timeout", "120", "--out", str(disk / "run")]
    # A private mount namespace: the 400 KiB tmpfs exists for this run alone, and goes with it.
    script = f"mount -t tmpfs -o size=400k tmpfs {disk} && {' '.join(command)}; echo status=$?"
    p = subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, capture_output=True, text=True,
                       timeout=240)
    assert "status=1" in p.stdout, (p.stdout[-1000:], p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert "run failed: world (pid" in lines[0] and "no space left on device" in lines[0].lower(), lines[0]
