"""The real-time clock: world ticks on the wall clock, a robot that misses the deadline stays and is counted."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from tests.conftest import children_of, cmdline, read_csv, run_swarm, wait_until

# every test here starts real processes; ticks on the wall clock need the machine to themselves
pytestmark = [pytest.mark.e2e, pytest.mark.exclusive]


def test_realtime_run_ticks_on_the_wall_clock(tmp_path):
    s = run_swarm(tmp_path, maze="2012japan-ef", clock="realtime", tick_ms=40.0, record=False)
    assert s["end"] == "coverage" and s["clock"] == "realtime" and s["deterministic"] is False
    # A real-time world never runs ahead of its clock: ticks * tick length <= wall time (+ one tick of slack).
    assert s["wall_s"] >= (s["ticks"] - 1) * 0.040
    # Deadlines missed under load are counted consistently in metrics.csv and summary.json.
    rows = read_csv(tmp_path / "metrics.csv")
    assert s["missed_deadlines"] == sum(int(r["missed"]) for r in rows)
    assert s["tick_latency_ms"]["p50"] > 0
    assert json.loads((tmp_path / "config.json").read_text())["deterministic"] is False


def test_a_robot_that_misses_deadlines_stays_in_place_and_is_counted(launcher, tmp_path):
    p = launcher("--maze", "2013japan", "--clock", "realtime", "--tick-ms", "40", "--out", str(tmp_path),
                 "--no-record")
    kids = wait_until(lambda: c if len(c := children_of(p.pid)) >= 6 else None, timeout=30)
    robot1 = next(pid for pid in kids if "swarm.robot" in (c := cmdline(pid)) and c[c.index("--id") + 1] == "1")
    metrics = tmp_path / "metrics.csv"
    assert wait_until(lambda: metrics.exists() and len(metrics.read_text().splitlines()) > 5, timeout=30)
    os.kill(robot1, signal.SIGSTOP)  # a hung robot (well inside Zenoh's 10 s liveliness lease)
    time.sleep(0.6)
    os.kill(robot1, signal.SIGCONT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["missed_by_robot"].get("1", 0) >= 5, s["missed_by_robot"]
    rows = read_csv(metrics)
    missed_ticks = [int(r["tick"]) for r in rows if int(r["missed"]) > 0]
    assert len(missed_ticks) >= 5
    traj = {(int(r["tick"]), int(r["robot"])): (int(r["x"]), int(r["y"])) for r in read_csv(tmp_path / "trajectories.csv")}
    # Robot 1 did not move while it was stopped: the longest run of consecutive ticks with a missed deadline
    # is its stop (other robots may miss a tick now and then on a loaded machine, so the run, not every tick).
    runs, cur = [], [missed_ticks[0]]
    for t in missed_ticks[1:]:
        cur = cur + [t] if t == cur[-1] + 1 else [t]
        runs.append(cur)
    stop = max(runs or [cur], key=len)
    assert len(stop) >= 5, missed_ticks
    assert all(traj[(t, 1)] == traj[(t - 1, 1)] for t in stop[1:-1] if (t, 1) in traj and (t - 1, 1) in traj)
