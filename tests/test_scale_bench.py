"""The scaling benchmark: every engine measured for real at a tiny size (rows with the load before each,
CPU per process kind, RSS, the fitted exponent, the figure), and a team the machine cannot hold refused up
front with the reason."""

from __future__ import annotations

import pytest

from experiments.bench_scale import main as bench_scale
from swarm.launch import capacity


@pytest.mark.e2e
def test_every_engine_is_measured_and_drawn(tmp_path, capsys):
    fig = tmp_path / "scale.png"
    assert bench_scale(["--sizes", "2,3", "--ticks", "10", "--warmup", "3", "--maze", "2013japan",
                        "--plot", str(fig)]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["runtime"], ["floor"], ["sim"])
            and len(line.split()) > 2 and line.split()[1].isdigit()]
    assert sorted((r[0], int(r[1])) for r in rows) == sorted(
        (e, n) for e in ("runtime", "floor", "sim") for n in (2, 3)), out
    for r in rows:
        load, ticks, rate = float(r[2]), int(r[3]), float(r[4].replace(",", ""))
        assert load >= 0 and ticks == 10 and rate > 0
    assert "fitted exponent" in out and fig.stat().st_size > 0


def test_a_team_the_machine_cannot_hold_is_refused_with_the_reason(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(capacity, "machine", lambda: capacity.Machine(cpus=2, mem_available=None,
                                                                       nproc_limit=None))
    assert bench_scale(["--sizes", "128", "--engines", "runtime,floor", "--plot", str(tmp_path / "x.png")]) == 0
    out = capsys.readouterr().out
    assert out.count("refused: 128 robots need 130 processes on 2 CPUs") == 2
    assert "--oversubscribe" in out


def test_points_saved_by_one_run_join_another_runs_fit_and_figure(tmp_path, capsys):
    saved = tmp_path / "first.json"
    assert bench_scale(["--sizes", "2", "--engines", "sim", "--ticks", "10", "--warmup", "2", "--maze",
                        "2013japan", "--save", str(saved), "--plot", str(tmp_path / "a.png")]) == 0
    capsys.readouterr()
    assert bench_scale(["--sizes", "3", "--engines", "sim", "--ticks", "10", "--warmup", "2", "--maze",
                        "2013japan", "--add", str(saved), "--plot", str(tmp_path / "b.png")]) == 0
    out = capsys.readouterr().out
    assert f"sim         2  from {saved}" in out
    assert "sim      " in out and "over N = 2, 3" in out and (tmp_path / "b.png").stat().st_size > 0


def test_a_file_that_is_not_saved_points_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"not": "points"}')
    with pytest.raises(SystemExit) as e:
        bench_scale(["--engines", "sim", "--add", str(bad)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"--add {bad}: not points saved by --save" in err


def test_bench_tick_still_reports_the_runtime_when_the_floor_fails(monkeypatch, capsys):
    """A floor that cannot start on a loaded machine costs the comparison, not the runtime's own figures."""
    import experiments.bench_tick as bt
    from experiments.floor.driver import Measured
    from swarm.launch import RunFailed
    from swarm.transport.probe import Sample

    def floor(*a, **k):
        raise RunFailed("direct floor, 2 robots: world timed out waiting for robot 0 to join the run")

    samples = tuple(Sample(role, 10, 110, 2.0, 0.2, 0.1) for role in ("world", "netem", "robot 0", "robot 1"))
    monkeypatch.setattr(bt, "run_floor", floor)
    monkeypatch.setattr(bt, "measure_runtime", lambda *a, **k: (Measured("runtime", 2, samples), {}))
    assert bt.main(["--robots", "2", "--no-relay", "--ticks", "100"]) == 1
    out = capsys.readouterr().out
    assert "2 robots, floor: failed: direct floor" in out
    assert "no comparison (see the failures above): runtime alone 50 ticks/s, no ratio" in out
    assert any(line.split()[:2] == ["2", "runtime"] for line in out.splitlines())  # its CPU row
