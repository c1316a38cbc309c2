"""experiments.team_sweep: the team-size axis, teams from a file cycled over every size, the table, the 95%
confidence intervals, the figure, resuming, one-line errors, and the real runtime giving the simulator's
numbers."""

from __future__ import annotations

import json
import math

import pytest
from scipy import stats as st

from experiments import team_sweep as ts
from swarm.team import RobotSpec, Team, read_team_file, team_id
from tests.conftest import REPO, read_csv

MIXED = REPO / "examples" / "teams" / "mixed.toml"
GRID = ["--robots", "2,3", "--mazes", "2013japan,japan2019hef", "--strategies", "dfs,frontier", "--seeds",
        "1-2", "--loss", "0.05", "--max-ticks", "3000"]


def test_a_sized_team_cycles_the_templates_capabilities_and_drops_its_starts():
    template = Team((RobotSpec(start=(3, 3), speed=2), RobotSpec(sensing="corridor", range_px=5.0)),
                    known=True)
    team = ts.sized_team(template, 5)
    assert [r.speed for r in team.robots] == [2, 1, 2, 1, 2]
    assert [r.sensing for r in team.robots] == ["cell", "corridor", "cell", "corridor", "cell"]
    assert team.starts == (None,) * 5 and team.known


def test_the_95_percent_interval_is_students_t():
    xs = [100, 140, 90, 130, 120]
    m, lo, hi = ts.mean_ci(xs)
    half = st.t.ppf(0.975, 4) * st.tstd(xs) / math.sqrt(5)
    assert m == 116 and lo == pytest.approx(m - half) and hi == pytest.approx(m + half)
    assert ts.mean_ci([7, 7, 7]) == (7, 7, 7)
    m1, lo1, hi1 = ts.mean_ci([5])
    assert m1 == 5 and math.isnan(lo1) and math.isnan(hi1)


def test_a_sim_sweep_writes_the_table_the_statistics_the_figure_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert ts.main([*GRID, "--engine", "sim", "--out", str(out)]) == 0
    rows = read_csv(out / "table.csv")
    assert len(rows) == 2 * 2 * 2 * 2  # mazes x strategies x sizes x seeds
    assert {r["size"] for r in rows} == {"16x16", "32x32"} and {r["team"] for r in rows} == {"default"}
    assert all(r["team_id"] == "" and r["engine"] == "sim" for r in rows)
    stats = read_csv(out / "stats.csv")
    assert len(stats) == 2 * 2 * 2  # sizes x strategies x team sizes
    for s in stats:
        key = (s["size"], s["strategy"], s["robots"])
        group = [r for r in rows if (r["size"], r["strategy"], r["robots"]) == key]
        values = [int(r["ticks_to_99"] or r["max_ticks"]) for r in group]
        m, lo, hi = ts.mean_ci(values)
        assert int(s["episodes"]) == 2 and float(s["mean"]) == m
        assert (float(s["ci_low"]), float(s["ci_high"])) == pytest.approx((lo, hi), nan_ok=True)
    png = out / "figures" / ts.FIGURE
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    report = (out / "report.md").read_text()
    assert f"figures/{ts.FIGURE}" in report and "| 32x32 | frontier-v1 | 3 | 2 |" in report
    capsys.readouterr()
    assert ts.main([*GRID, "--engine", "sim", "--out", str(out)]) == 0  # everything finished: nothing runs
    assert "16 finished, running 0" in capsys.readouterr().out
    assert ts.main([*GRID, "--engine", "sim", "--out", str(out), "--list"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == 16 and all(line.startswith("done ") for line in listed)


def test_a_sweep_of_mixed_teams_records_the_team_and_respects_every_speed(tmp_path):
    out = tmp_path / "mixed"
    argv = ["--robots", "2,5", "--mazes", "2013japan", "--strategies", "commrl,memory-greedy", "--team",
            str(MIXED), "--engine", "sim", "--out", str(out)]
    assert ts.main(argv) == 0
    _, digest = read_team_file(MIXED)
    rows = read_csv(out / "table.csv")
    assert len(rows) == 4 and {r["team"] for r in rows} == {team_id("mixed", digest)}
    assert all(r["team_id"].startswith("team-") and r["blocked_speed"] == "0" for r in rows)
    assert all(r["team"] in r["episode"] for r in rows)  # the episode key names the team
    five = next(r for r in rows if r["robots"] == "5")
    cfg = json.loads((out / "episodes" / five["episode"] / "config.json").read_text())
    template, _ = read_team_file(MIXED)
    speeds = [r["speed"] for r in cfg["team"]["robot"]]
    assert speeds == [template.robots[i % 4].speed for i in range(5)] and cfg["team"]["known"]


@pytest.mark.parametrize("argv,needle", [
    (["--team", "/nonexistent/t.toml"], "/nonexistent/t.toml: cannot read team file"),
    (["--robots", "300", "--mazes", "2013japan"],
     "--robots: 300 robots do not fit in the 16x16 maze 2013japan"),
    (["--strategies", "nope"], "--strategies: unknown strategy 'nope'"),
    (["--mazes", "no-such-maze"], "--mazes:"),
])
def test_bad_flags_are_one_line_and_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        ts.main([*argv, "--engine", "sim", "--list"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and needle in err, err


@pytest.mark.e2e
def test_the_runtime_engine_gives_the_simulators_numbers(tmp_path):
    grid = ["--robots", "2,3", "--mazes", "2013japan", "--strategies", "frontier", "--seeds", "1", "--loss",
            "0.05", "--team", str(MIXED), "--jobs", "1"]
    assert ts.main([*grid, "--engine", "runtime", "--out", str(tmp_path / "rt")]) == 0
    assert ts.main([*grid, "--engine", "sim", "--out", str(tmp_path / "sim")]) == 0
    rt, sim = (read_csv(tmp_path / d / "table.csv") for d in ("rt", "sim"))
    skip = {"engine", "wall_s"}
    assert [{k: v for k, v in r.items() if k not in skip} for r in rt] == \
           [{k: v for k, v in r.items() if k not in skip} for r in sim]
    for r in rt:
        for name in ("metrics.csv", "trajectories.csv"):
            a = (tmp_path / "rt" / "episodes" / r["episode"] / name).read_bytes()
            assert a == (tmp_path / "sim" / "episodes" / r["episode"] / name).read_bytes(), name
