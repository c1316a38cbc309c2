"""The 256-robot simulator benchmark (bench_scale --large) reports wall and CPU rates and splits a tick's CPU
into the robots' steps and the simulator's own work; the simulator collects cyclic garbage less often while
it plays and gives the process its collector back as it was."""

from __future__ import annotations

import gc
import threading

import pytest

from experiments.bench_scale import large, measure_large
from swarm import sim
from world.generate import generate_maze


def test_a_large_row_splits_the_episodes_cpu_into_setup_robots_and_the_rest():
    maze = generate_maze(16, seed=1, loops=0.1)
    r = measure_large(maze, "dfs-v1", ticks=12, robots=12)
    assert r.ticks == 12 and r.load >= 0
    assert r.wall_s > 0 and r.cpu_s > 0
    assert r.setup_cpu_s > 0 and r.robots_cpu_s > 0 and r.rest_cpu_s > 0
    assert r.setup_cpu_s + r.robots_cpu_s + r.rest_cpu_s == pytest.approx(r.cpu_s)
    assert r.cpu_rate == pytest.approx(12 / r.cpu_s) and r.wall_rate == pytest.approx(12 / r.wall_s)


def test_the_large_table_has_a_row_per_strategy_with_both_verdicts(capsys):
    large(10, robots=6, strategies=["dfs-v1", "frontier-v1"], size=16)
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.strip().startswith(("dfs-v1", "frontier-v1"))}
    assert set(rows) == {"dfs-v1", "frontier-v1"}
    for sid, r in rows.items():
        load, wall, cpu, robots, rest, setup = map(float, r[1:7])
        assert min(wall, cpu, robots) > 0 and min(rest, setup, load) >= 0  # (printed rounded)
        target = "20:" if sid.startswith("dfs") else "5:"
        assert r[7:9] == [">=", target] and len(r) == 11  # the verdict by wall and by CPU
        assert all(v.rstrip(",") in ("met", "MISSED") for v in r[9:11])
    assert "6 robots" in out and "CPU ms per tick" in out


def test_playing_collects_less_and_gives_the_collector_back():
    before = gc.get_threshold()
    seen = []

    class Spy(sim.Robots):
        def decide(self, t, cells):
            seen.append(gc.get_threshold())
            return super().decide(t, cells)

    sim.simulate("2013japan", "dfs", robots=2, max_ticks=3, robots_type=Spy)
    assert seen and all(s[0] == max(before[0], sim.GC_GEN0_WHILE_PLAYING) for s in seen)
    assert seen[0][1:] == before[1:]
    assert gc.get_threshold() == before


def test_a_collector_that_is_off_stays_off_and_threads_restore_after_the_last():
    before = gc.get_threshold()
    try:
        gc.set_threshold(0)
        with sim.collecting_less():
            assert gc.get_threshold()[0] == 0
        assert gc.get_threshold()[0] == 0
    finally:
        gc.set_threshold(*before)
    inside, release = threading.Event(), threading.Event()

    def other():
        with sim.collecting_less():
            inside.set()
            assert release.wait(10)

    th = threading.Thread(target=other)
    th.start()
    assert inside.wait(10)
    with sim.collecting_less():
        pass
    assert gc.get_threshold()[0] == sim.GC_GEN0_WHILE_PLAYING  # the other episode still plays
    release.set()
    th.join(10)
    assert gc.get_threshold() == before


def test_the_phase_profile_accounts_for_every_step_and_puts_the_methods_back(capsys):
    from experiments import profile_sim
    from netem.core import Radio

    submit = Radio.__dict__["submit"]
    assert profile_sim.main(["--strategies", f"dfs-v1,{profile_sim.BEACON}", "--robots", "5", "--size", "8",
                             "--ticks", "6"]) == 0
    assert Radio.__dict__["submit"] is submit
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[2:]]
    assert [r[0] for r in rows] == ["dfs-v1", profile_sim.BEACON]
    for r in rows:
        cpu_rate, setup, robots, own, *steps = map(float, r[2:])
        assert cpu_rate > 0 and min(setup, robots) >= 0 and sum(steps) > 0
        assert len(steps) == len(profile_sim.STEPS)
        assert own == pytest.approx(sum(steps[1:6]), abs=0.03)  # (printed rounded)
    assert float(rows[1][7]) > 0  # the beacon's broadcasts reach netem


def test_a_beacon_broadcasts_its_cell_and_merges_nothing():
    from experiments.profile_sim import BEACON

    res = sim.simulate("2013japan", BEACON, robots=3, max_ticks=4)
    assert res.summary["comm"]["msgs_tx"] == 3 * 4 and res.summary["comm"]["msgs_delivered"] > 0
    assert res.summary["covered"] == 3  # it stays
