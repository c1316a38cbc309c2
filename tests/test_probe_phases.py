"""A benchmark's split of a robot's tick (swarm.transport.probe phases): timed only inside the window, reported
per time timed, printed by bench_tick; a real runtime's robots and the floor's report theirs."""

from __future__ import annotations

import pytest

from experiments.bench_tick import PHASES, phase_table
from experiments.floor.driver import Measured, measure_runtime, run_floor
from swarm.transport import probe


def test_phases_are_timed_only_inside_the_window_and_reported_per_time():
    lines: list[str] = []
    pr = probe.Probe("robot 3", (2, 5), log=lines.append)
    for t in range(8):
        pr.phase("decode", 1.0)  # before the tick's probe call: ticks 3, 4 and 5 (the window's end)
        pr.tick(t)
        assert pr.measuring == (2 <= t < 5)
        pr.phase("step", 0.25 * (t + 1))  # after it: ticks 2, 3 and 4
    (sample,) = probe.parse_lines(lines)
    assert sample.phases == {"decode": 1.0, "step": 0.25 * (3 + 4 + 5) / 3}
    off = probe.Probe("robot 0", None, log=lines.append)
    off.phase("step", 1.0)
    off.tick(0)
    assert not off.measuring and len(lines) == 1


def test_a_probe_line_without_phases_parses_as_before():
    line = '[world] probe {"role": "world", "t0": 1, "t1": 3, "wall_s": 0.5, "user_s": 0.1, "system_s": 0.0}'
    (sample,) = probe.parse_lines([line])
    assert sample.phases == {} and sample.ticks == 2


def _sample(role: str, **phases: float) -> probe.Sample:
    return probe.Sample(role, 0, 10, 1.0, 0.5, 0.1, phases)


def test_the_phase_table_is_the_mean_robot_and_its_rest():
    m = Measured("runtime", 2, (_sample("world"), _sample("netem"),
                                _sample("robot 0", payload=1e-5, decode=2e-5, step=1e-4, encode=1e-5, put=3e-5,
                                        callback=2e-4),
                                _sample("robot 1", payload=3e-5, decode=4e-5, step=3e-4, encode=1e-5, put=1e-5,
                                        callback=4e-4)))
    head, row = phase_table([(2, m)])
    assert head.split() == ["run", "robots", *PHASES, "rest", "callback"]
    cells = row.split()
    assert cells[:2] == ["runtime", "2"]
    assert [float(v) for v in cells[2:]] == pytest.approx([20.0, 30.0, 200.0, 10.0, 20.0, 20.0, 300.0])
    floor = Measured("direct", 1, (_sample("world"), _sample("netem"),
                                   _sample("robot 0", payload=1e-5, decode=1e-5, encode=1e-5, put=1e-5,
                                           callback=5e-5)))
    assert phase_table([(1, floor)])[1].split()[2:] == ["10.0", "10.0", "-", "10.0", "10.0", "10.0", "50.0"]
    assert phase_table([(2, Measured("runtime", 0, (_sample("world"),)))]) == [head]  # nothing to show


@pytest.mark.e2e
def test_runtime_and_floor_robots_report_their_split():
    m, _ = measure_runtime(3, warmup=10, ticks=40, record=False, timeout=120)
    f = run_floor("direct", 3, warmup=10, ticks=40, timeout=60)
    for got, steps in ((m, {"payload", "decode", "step", "encode", "put", "callback"}),
                       (f, {"payload", "decode", "encode", "put", "callback"})):
        robots = got.role("robot")
        assert len(robots) == 3
        for s in robots:
            assert set(s.phases) == steps, s
            assert all(v > 0 for v in s.phases.values()), s
            parts = sum(v for k, v in s.phases.items() if k != "callback")
            # The callback holds its steps (what each one costs is its mean over the times timed)
            assert parts * 0.8 - 1e-4 <= s.phases["callback"] <= parts * 1.5 + 5e-4, s
        assert all(s.phases == {} for s in got.samples if not s.role.startswith("robot "))
