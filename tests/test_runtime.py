"""The real multi-process runtime over Zenoh: end to end, determinism, isolation, supervision."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from swarm.launch import RunFailed, run, spec_of
from swarm.sim import simulate
from swarm.transport.session import endpoint, free_port
from tests.conftest import (
    REPO,
    alive,
    children_of,
    cmdline,
    read_csv,
    run_auto_id_swarm,
    run_swarm,
    wait_until,
)
from world.maze import load_maze
from world.metrics import METRIC_COLUMNS
from world.rrd import entity_paths, read_component_rows, read_points, read_scalar_series, read_segmentation

pytestmark = pytest.mark.e2e  # every test here starts real processes


def sim_rows(maze: str, **kw) -> list[dict[str, str]]:
    """The in-process simulator's metrics rows, formatted as metrics.csv formats them."""
    res = simulate(load_maze(maze), kw.pop("strategy", "dfs"), **kw)
    fmt = lambda v: repr(v) if isinstance(v, float) else str(v)  # noqa: E731
    return [{c: fmt(r[c]) for c in METRIC_COLUMNS} for r in res.rows]


@pytest.fixture(scope="module")
def e2e(tmp_path_factory):
    out = tmp_path_factory.mktemp("e2e")
    return out, run_swarm(out, maze="2013japan", strategy="dfs", robots=4, loss=0.05, seed=3)


def test_four_dfs_robots_cover_a_paper_maze_at_5pct_loss(e2e):
    tmp_path, s = e2e
    assert s["end"] == "coverage" and s["coverage"] >= 0.99
    assert s["ticks_to_33"] <= s["ticks_to_66"] <= s["ticks_to_99"] == s["ticks"]
    for name in ("config.json", "metrics.csv", "trajectories.csv", "summary.json", "recording.rrd"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = read_csv(tmp_path / "metrics.csv")
    assert [int(r["tick"]) for r in rows] == list(range(s["ticks"] + 1))
    c = s["comm"]
    assert c["msgs_sent"] == c["msgs_delivered"] + c["msgs_dropped_range"] + c["msgs_dropped_loss"]
    assert c["msgs_dropped_range"] == 0  # 1500 px connects a whole 16x16 maze
    # Loss: every (message, receiver) pair is dropped independently with p = 0.05. Binomial bound: 5 sigma.
    n, p = c["msgs_sent"], 0.05
    assert abs(c["msgs_dropped_loss"] - n * p) <= 5 * math.sqrt(n * p * (1 - p)) + 1
    per_link = sum(link["sent"] for link in s["links"])
    assert per_link == n and len(s["links"]) == 12  # 4 robots, 4 x 3 directed links


def test_recording_holds_every_tick_of_the_run(e2e):
    """Read recording.rrd back: per tick, robot points and coverage equal trajectories.csv and metrics.csv."""
    out, s = e2e
    rrd = out / "recording.rrd"
    metrics = read_csv(out / "metrics.csv")
    coverage = read_scalar_series(rrd, "metrics/coverage")
    overlap = read_scalar_series(rrd, "metrics/overlap")
    assert sorted(coverage) == list(range(s["ticks"] + 1))
    for row in metrics:
        t = int(row["tick"])
        assert coverage[t] == pytest.approx(float(row["coverage"]), abs=1e-12)
        assert overlap[t] == pytest.approx(float(row["overlap"]), abs=1e-12)
    points = read_points(rrd, "maze/robots")
    traj: dict[int, list[tuple[float, float]]] = {}
    for r in read_csv(out / "trajectories.csv"):
        traj.setdefault(int(r["tick"]), []).append((int(r["x"]) + 0.5, int(r["y"]) + 0.5))
    assert sorted(points) == sorted(traj)
    for t, cells in traj.items():
        assert [tuple(p) for p in points[t].tolist()] == cells, t
    grids = read_segmentation(rrd, "maze/coverage")
    last = grids[max(grids)]
    reachable = s["reachable"]
    assert int((last > 0).sum()) == round(s["coverage"] * reachable)  # visited cells in the final grid
    assert int((last == s["robots"] + 1).sum()) == round(s["overlap"] * reachable)  # overlap class
    assert "maze/walls" in entity_paths(rrd)


def test_same_configuration_twice_gives_identical_files(tmp_path):
    a = run_swarm(tmp_path / "a", maze="2015apec", loss=0.1, seed=7, record=False)
    b = run_swarm(tmp_path / "b", maze="2015apec", loss=0.1, seed=7, record=False)
    assert a["ticks"] == b["ticks"]
    for name in ("metrics.csv", "trajectories.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_distributed_run_equals_in_process_simulation(tmp_path):
    run_swarm(tmp_path, maze="2011minos", loss=0.08, seed=11, record=False)
    assert read_csv(tmp_path / "metrics.csv") == sim_rows("2011minos", loss=0.08, seed=11)


def test_two_runs_sharing_one_router_never_see_each_other(tmp_path):
    """Two runs at once through one standalone router: each must equal its own solo simulation."""
    ep = endpoint("127.0.0.1", free_port())
    router = subprocess.Popen([sys.executable, "-m", "swarm.transport.router", "--listen", ep], cwd=REPO,
                              stderr=subprocess.PIPE, text=True)
    try:
        assert "listening" in router.stderr.readline()
        configs = {"a": dict(maze="2013japan", loss=0.05, seed=1), "b": dict(maze="2013japan", loss=0.05, seed=2)}
        errors = []

        def go(name):
            try:
                run_swarm(tmp_path / name, router=ep, record=False, **configs[name])
            except Exception as e:  # reported below; a thread must not swallow it
                errors.append(e)

        threads = [threading.Thread(target=go, args=(n,)) for n in configs]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=180)
        assert not errors
        for name, cfg in configs.items():
            assert read_csv(tmp_path / name / "metrics.csv") == sim_rows(**cfg), name
        # Different seeds: the runs differ, so a crossed message would have shown.
        assert read_csv(tmp_path / "a" / "metrics.csv") != read_csv(tmp_path / "b" / "metrics.csv")
    finally:
        router.send_signal(signal.SIGTERM)
        router.wait(timeout=10)


def _run_pids(launcher_pid: int, expected: int) -> list[int]:
    kids = wait_until(lambda: c if len(c := children_of(launcher_pid)) >= expected else None, timeout=30)
    assert kids and len(kids) == expected, f"expected {expected} children, saw {kids}"
    return kids


@pytest.mark.parametrize("victim", ["robot", "world", "netem"])
def test_a_dying_process_fails_the_run_with_a_clear_message_and_no_orphans(launcher, tmp_path, victim):
    p = launcher("--maze", "2013japan", "--strategy", "dfs", "--max-ticks", "100000", "--out", str(tmp_path),
                 "--no-record")
    pids = _run_pids(p.pid, 6)
    # Wait until ticks are flowing (metrics rows appear), then kill -9 the victim.
    assert wait_until(lambda: (tmp_path / "metrics.csv").exists() and
                      len((tmp_path / "metrics.csv").read_text().splitlines()) > 20, timeout=30)
    target = next(pid for pid in pids if (victim == "robot" and "swarm.robot" in cmdline(pid))
                  or (victim != "robot" and victim in cmdline(pid)))
    seen = len(read_csv(tmp_path / "metrics.csv"))
    os.kill(target, signal.SIGKILL)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 1
    assert "run failed" in err and len(err.strip().splitlines()) == 1, err
    # The victim is named with its fate (not, say, world's stale last log line "... run starts").
    assert f"{victim} " in err and "was killed by SIGKILL" in err and "run starts" not in err, err
    assert wait_until(lambda: not any(alive(pid) for pid in pids), timeout=10), "orphan processes left"
    rows = read_csv(tmp_path / "metrics.csv")
    assert len(rows) >= seen >= 20  # every row written before the kill is still on disk


def test_robots_with_auto_ids_get_unique_ids_and_finish(tmp_path):
    """``--id auto`` (for ``docker compose --scale``): world hands out 0..N-1, once each."""
    codes, errs = run_auto_id_swarm(tmp_path, "auto1")
    assert codes == [0] * 5, errs
    ids = sorted(int(e.split("[robot ")[1].split("]")[0]) for e in errs[2:])
    assert ids == [0, 1, 2]
    assert (tmp_path / "summary.json").exists()


def test_recording_draws_radio_links_between_robots_in_range(tmp_path):
    """maze/links at tick t: one segment per pair of robots in range at t - 1 (dfs broadcasts every tick);
    green when a message got through, red when all were lost; no segment beyond the range."""
    s = run_swarm(tmp_path, maze="2013japan", loss=0.3, range=700.0, seed=5, max_ticks=60)
    rrd = tmp_path / "recording.rrd"
    strips = read_component_rows(rrd, "maze/links", "LineStrips2D:strips")
    colors = read_component_rows(rrd, "maze/links", "LineStrips2D:colors")
    cells: dict[int, dict[int, tuple[int, int]]] = {}
    for r in read_csv(tmp_path / "trajectories.csv"):
        cells.setdefault(int(r["tick"]), {})[int(r["robot"])] = (int(r["x"]), int(r["y"]))
    seen_colors = set()
    for t in range(1, s["ticks"] + 1):
        prev = cells[t - 1]
        expected = set()
        for i in prev:
            for j in prev:
                (xi, yi), (xj, yj) = prev[i], prev[j]
                if i < j and (72 * (xi - xj)) ** 2 + (48 * (yi - yj)) ** 2 <= 700.0 ** 2:
                    expected.add(((xi + 0.5, yi + 0.5), (xj + 0.5, yj + 0.5)))
        got = {tuple(map(tuple, seg)) for seg in strips.get(t, [])}
        assert got == expected, t
        seen_colors.update(colors.get(t, []))
    assert len(seen_colors) == 2  # both delivered and lost links occurred at 30% loss


def test_a_killed_robot_leaves_the_run_and_the_others_finish(launcher, tmp_path):
    p = launcher("--maze", "2013japan", "--strategy", "dfs", "--out", str(tmp_path), "--no-record",
                 "--tolerate-robot-failures", "--robots", "4")
    pids = _run_pids(p.pid, 6)
    assert wait_until(lambda: (tmp_path / "metrics.csv").exists() and
                      len((tmp_path / "metrics.csv").read_text().splitlines()) > 30, timeout=30)
    victim = next(pid for pid in pids if "swarm.robot" in (c := cmdline(pid)) and c[c.index("--id") + 1] == "1")
    os.kill(victim, signal.SIGKILL)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["coverage"] >= 0.99 and list(s["failed"]) == ["1"]
    died = s["failed"]["1"]
    rows = read_csv(tmp_path / "metrics.csv")
    # It left during tick `died`: that tick's row (written before) still counts it, later rows do not.
    assert all(int(r["alive"]) == 4 for r in rows if int(r["tick"]) <= died)
    assert all(int(r["alive"]) == 3 for r in rows if int(r["tick"]) > died)
    cov = [float(r["coverage"]) for r in rows]
    assert cov == sorted(cov)  # the dead robot's cells stay covered
    traj = read_csv(tmp_path / "trajectories.csv")
    assert max(int(r["tick"]) for r in traj if r["robot"] == "1") == died < s["ticks"]


def test_a_killed_world_leaves_a_readable_recording(launcher, tmp_path):
    """kill -9 world: no footer was written, so the launcher repairs the recording; rerun accepts it, and it
    holds the ticks up to shortly before the kill (the recorder emits at least every 0.25 s = 12.5 ticks)."""
    p = launcher("--maze", "2013japan", "--max-ticks", "100000", "--clock", "realtime", "--tick-ms", "20",
                 "--out", str(tmp_path))
    pids = _run_pids(p.pid, 6)
    metrics = tmp_path / "metrics.csv"
    assert wait_until(lambda: metrics.exists() and len(metrics.read_text().splitlines()) > 80, timeout=30)
    os.kill(next(pid for pid in pids if "world" in cmdline(pid)), signal.SIGKILL)
    rows_at_kill = len(read_csv(metrics))
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1 and "world" in err
    assert (tmp_path / "recording.partial.rrd").exists()
    rerun = Path(sys.executable).parent / "rerun"
    if not rerun.exists():
        pytest.skip("no rerun CLI beside the interpreter")
    env = dict(os.environ, HOME=str(tmp_path))
    verify = subprocess.run([str(rerun), "rrd", "verify", str(tmp_path / "recording.rrd")], capture_output=True,
                            text=True, env=env, timeout=120)
    assert verify.returncode == 0, verify.stderr
    coverage = read_scalar_series(tmp_path / "recording.rrd", "metrics/coverage")
    assert coverage and max(coverage) >= rows_at_kill - 40  # 0.25 s of 20 ms ticks, plus generous slack


@pytest.mark.exclusive  # the 8 s bound on detection is a wall-clock assertion
@pytest.mark.parametrize("tolerate", [True, False])
def test_a_hung_robot_is_detected_within_the_link_lease(tmp_path, tolerate):
    """SIGSTOP a robot in lockstep: Zenoh's lease (2 s here; its default is 10 s) ends its link and its
    liveliness token vanishes, well before the 8 s tick timeout. Without --tolerate-robot-failures the run fails
    at once, naming the robot as hung (and not blaming world when it is continued later); with it, world drops
    the robot and the others finish."""
    spec = spec_of(tmp_path, maze="2013japan", strategy="dfs", record=False, tick_timeout=8.0,
                   lease_ms=2000, tolerate_robot_failures=tolerate, timeout=120)
    errors: list[BaseException] = []
    runner = threading.Thread(target=lambda: _catch(errors, run, spec))
    runner.start()
    kids = wait_until(lambda: c if len(c := children_of(os.getpid())) >= 6 else None, timeout=30)
    robot1 = next(pid for pid in kids if "swarm.robot" in (c := cmdline(pid)) and c[c.index("--id") + 1] == "1")
    metrics = tmp_path / "metrics.csv"
    assert wait_until(lambda: metrics.exists() and len(metrics.read_text().splitlines()) > 20, timeout=30)
    os.kill(robot1, signal.SIGSTOP)
    stopped_at = time.monotonic()
    runner.join(timeout=120)
    assert not runner.is_alive()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert list(s["failed"]) == ["1"], s
    assert not alive(robot1)  # the launcher ended the hung process (by pid)
    if tolerate:
        assert errors == [] and s["end"] == "coverage"
    else:
        assert time.monotonic() - stopped_at < 8.0  # at the lease, not after the episode played or timed out
        assert len(errors) == 1 and isinstance(errors[0], RunFailed), errors
        line = str(errors[0])
        assert "robot 1 (pid" in line and "is hung: stopped by a signal" in line and "\n" not in line, line
        assert s["end"] == "error" and "robot 1 stopped answering" in s["error"]


def _catch(errors: list, fn, *args):
    try:
        fn(*args)
    except BaseException as e:  # reported by the test
        errors.append(e)
