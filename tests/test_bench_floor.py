"""The bare Zenoh lockstep floor: a quick end-to-end run (world + relay + 2 robots, each its own process)."""

from __future__ import annotations

import math
import os

from experiments.bench_floor import measure_floor, run_floor


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # the pid was reused by someone else's process: not ours
        return False
    return True


def test_floor_two_robots_positive_rate_and_no_child_left():
    run = run_floor(2, seconds=0.5, timeout=30.0)
    assert run.ticks_per_s > 0 and math.isfinite(run.ticks_per_s)
    assert run.report["ticks"] > 0 and run.report["robots"] == 2 and run.report["relay"] is True
    assert len(run.pids) == 4  # world, relay, 2 robots
    # Every process it started has been reaped, and they all shut down cleanly (in-band stop, exit 0).
    assert run.returncodes == [0, 0, 0, 0]
    assert not [pid for pid in run.pids if _running(pid)]


def test_measure_floor_returns_the_rate():
    rate = measure_floor(2, seconds=0.5, relay=False, timeout=30.0)
    assert rate > 0 and math.isfinite(rate)
