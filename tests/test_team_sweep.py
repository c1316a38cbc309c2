"""experiments.team_sweep, a front end of the sweep machinery: the team-size axis, a team file's capabilities
cycled over every size, the table's team columns, the report's team section (95% confidence intervals per
maze size, strategy and team size; episodes that never reach 99% counted as the horizon), the figure,
resuming, one-line errors, and the real runtime giving the simulator's numbers for a team grid."""

from __future__ import annotations

import json
import re
from argparse import Namespace

import pytest

from experiments import team_sweep as ts
from experiments.episodes import Plan
from experiments.figures import FIGURES
from experiments.stats import censored_times
from experiments.sweep import check_capacity
from experiments.tables import TIMING_COLUMNS, read_table
from experiments.teams import TeamSource, cycled_team
from swarm.config import resolve_run
from swarm.grid import start_cells
from swarm.team import RobotSpec, Team, TeamError, read_team_file
from tests.conftest import REPO

MIXED = REPO / "examples" / "teams" / "mixed.toml"
FIGURE = FIGURES["team"][0]
PNG = b"\x89PNG\r\n\x1a\n"
# 2 mazes (one 16x16, one 32x32) x 2 strategies x 2 team sizes x 2 seeds = 16 episodes.
GRID = ["--robots", "2,3", "--mazes", "2013japan,japan2019hef", "--strategies", "dfs-v2,frontier", "--seeds",
        "1-2", "--loss", "0.05", "--max-ticks", "3000"]


def untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def t99_cell(rows: list[dict]) -> str:
    """What the report prints for ticks to 99% of these episodes: censored at max_ticks (restricted mean over
    mazes, Kaplan-Meier median, the count never reached)."""
    c = censored_times([r["ticks_to_99"] for r in rows], max(r["max_ticks"] for r in rows),
                       [r["maze_id"] for r in rows])
    return f"{c.rmst.fmt(1)}; med {c.fmt_median()}" + (f"; {c.never} never" if c.never else "")


def test_a_cycled_team_takes_the_files_capabilities_in_turn_and_default_starts():
    template = Team((RobotSpec(start=(3, 3), speed=2), RobotSpec(sensing="corridor", range_px=5.0)),
                    known=True)
    team = cycled_team(template, 5)
    assert [r.speed for r in team.robots] == [2, 1, 2, 1, 2]
    assert [r.sensing for r in team.robots] == ["cell", "corridor", "cell", "corridor", "cell"]
    assert [r.range_px for r in team.robots] == [None, 5.0, None, 5.0, None]
    assert team.starts == (None,) * 5 and team.known


def test_a_team_source_plans_the_ids_resolve_run_gives():
    cycle = TeamSource.read(MIXED, "cycle")
    _, digest = read_team_file(MIXED)
    assert cycle.file_id == f"mixed-{digest[:12]}" and cycle.path == str(MIXED.resolve())
    for n in (2, 4, 9):
        team, name = cycle.for_size(n)
        cfg = resolve_run("japan2019hef", "dfs", robots=n, team=team, team_name=name)
        assert cfg.team_id == cycle.planned_id(n) and cfg.team_id.startswith("mixed-cycled-")
        assert cfg.starts == tuple(start_cells(32, 32, n)) and cfg.team_file is None
    assert len({cycle.planned_id(n) for n in (2, 4, 9)}) == 3  # another size is another team
    as_is = TeamSource.read(MIXED, "file")
    cfg = resolve_run("2013japan", "dfs", robots=4, team=as_is.for_size(4)[0])
    assert cfg.team_id == as_is.planned_id(4) == as_is.file_id and cfg.starts[3] == (10, 10)
    as_is.check_sizes((4,))
    with pytest.raises(TeamError, match="holds 4 robots but --robots is 2,4"):
        as_is.check_sizes((2, 4))
    cycle.check_sizes((2, 4, 16))  # any size


@pytest.fixture(scope="module")
def sim_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("team") / "sweep"
    assert ts.main([*GRID, "--engine", "sim", "--out", str(out)]) == 0
    return out


def test_a_sim_team_sweep_writes_the_table_the_figure_and_the_report(sim_sweep):
    rows = read_table(sim_sweep / "table.parquet")
    assert rows == read_table(sim_sweep / "table.csv")
    assert len(rows) == 2 * 2 * 2 * 2  # mazes x strategies x sizes x seeds
    assert {r["sweep"] for r in rows} == {"team"} and {r["robots"] for r in rows} == {2, 3}
    assert {(r["maze"], r["maze_size"]) for r in rows} == {("2013japan", "16x16"), ("japan2019hef", "32x32")}
    assert all(r["team"] is None and r["blocked_speed"] == 0 for r in rows)  # no team file
    assert all("__team-" not in r["episode"] for r in rows)
    png = sim_sweep / "figures" / FIGURE
    assert png.read_bytes()[:8] == PNG and png.stat().st_size > 20_000
    report = (sim_sweep / "report.md").read_text()
    assert report.startswith("# Team size sweep") and f"figures/{FIGURE}" in report
    assert "No claims" in report and "| # | the paper says" not in report  # numbers, no claims table
    for size in ("16x16", "32x32"):
        section = report.split(f"### {size} mazes")[1]  # the first such section: ticks to 33/66/99%
        for sid in ("dfs-v2", "frontier-v1"):
            for n in (2, 3):
                group = [r for r in rows if (r["maze_size"], r["strategy"], r["robots"]) == (size, sid, n)]
                name = sid + (" (extra)" if sid == "frontier-v1" else "")
                row = rf"\| {re.escape(name)} \| {n} \| 1x2 \| [^|]+ \| [^|]+ \| ([^|]+) \| (\d+) \|"
                cells = re.search(row, section)
                assert cells, (size, sid, n)
                assert cells.group(1).strip() == t99_cell(group)
                assert int(cells.group(2)) == sum(r["ticks_to_99"] is None for r in group)
    meta = json.loads((sim_sweep / "sweep.json").read_text())
    assert meta["plan"]["robots"] == [2, 3] and meta["plan"]["sweep"] == "team"


def test_a_rerun_resumes_and_lists_every_episode_done(sim_sweep, capsys):
    before = (sim_sweep / "table.parquet").read_bytes()
    capsys.readouterr()
    assert ts.main([*GRID, "--engine", "sim", "--out", str(sim_sweep)]) == 0
    assert "16 finished, running 0" in capsys.readouterr().out
    assert untimed(read_table(sim_sweep / "table.parquet")) == untimed(read_table_bytes(before, sim_sweep))
    assert ts.main([*GRID, "--engine", "sim", "--out", str(sim_sweep), "--list"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == 16 and all(line.startswith("done ") for line in listed)


def test_the_team_report_regenerates_from_the_csv_and_takes_the_bootstrap(sim_sweep, tmp_path, capsys):
    import shutil

    from experiments.report import build_report, main

    for f in ("table.csv", "curves.parquet", "sweep.json"):
        shutil.copy(sim_sweep / f, tmp_path / f)
    assert main(["--table", str(tmp_path / "table.csv")]) == 0
    assert (tmp_path / "report.md").read_text() == (sim_sweep / "report.md").read_text()
    assert (tmp_path / "figures" / FIGURE).read_bytes()[:8] == PNG
    rows = read_table(sim_sweep / "table.parquet")
    text = build_report(rows, None, tmp_path / "boot", None, ci="bootstrap").read_text()
    assert "stratified (by maze) percentile bootstrap" in text and "### 32x32 mazes" in text


def read_table_bytes(data: bytes, where):
    tmp = where / "previous.parquet"
    tmp.write_bytes(data)
    try:
        return read_table(tmp)
    finally:
        tmp.unlink()


def test_episodes_that_never_reach_99_percent_count_as_the_horizon_and_are_counted(tmp_path):
    out = tmp_path / "short"
    # dfs with 2 robots needs about 400 ticks on 2013japan and 1200 on japan2019hef: 300 ticks stops most
    assert ts.main(["--robots", "2,4", "--mazes", "2013japan,japan2019hef", "--strategies", "dfs-v2,frontier",
                    "--max-ticks", "300", "--engine", "sim", "--out", str(out)]) == 0
    rows = read_table(out / "table.parquet")
    never = [r for r in rows if r["ticks_to_99"] is None]
    assert 0 < len(never) < len(rows) and all(r["ticks"] == 300 for r in never)
    report = (out / "report.md").read_text()
    assert f"{len(never)} of {len(rows)} episodes never reached 99% coverage within max_ticks (300)" in report
    small = [r for r in rows if r["maze_size"] == "16x16" and r["strategy"] == "dfs-v2" and r["robots"] == 2]
    assert t99_cell(small) in report.split("### 16x16 mazes")[1]


def test_a_sweep_of_mixed_teams_cycles_the_file_over_every_size(tmp_path):
    out = tmp_path / "mixed"
    argv = ["--robots", "2,5", "--mazes", "2013japan", "--strategies", "commrl,memory-greedy", "--team",
            str(MIXED), "--engine", "sim", "--out", str(out)]
    assert ts.main(argv) == 0
    src = TeamSource.read(MIXED, "cycle")
    rows = read_table(out / "table.csv")
    assert len(rows) == 4
    assert {(r["robots"], r["team"]) for r in rows} == {(2, src.planned_id(2)), (5, src.planned_id(5))}
    assert all(r["episode"].endswith(f"__team-{r['team']}") for r in rows)  # the key names the team
    assert all(r["blocked_speed"] == 0 for r in rows)  # the built-ins never ask off their ticks
    five = next(r for r in rows if r["robots"] == 5)
    d = out / "episodes" / five["episode"]
    cfg = json.loads((d / "config.json").read_text())
    template, _ = read_team_file(MIXED)
    assert [r["speed"] for r in cfg["team"]["robot"]] == [template.robots[i % 4].speed for i in range(5)]
    assert cfg["team"]["known"] and [tuple(s) for s in cfg["starts"]] == list(start_cells(16, 16, 5))
    assert json.loads((d / "summary.json").read_text())["team_id"] == five["team"]
    assert "blocked_speed" in (d / "metrics.csv").read_text().splitlines()[0].split(",")
    plan = Plan.from_json(json.loads((out / "sweep.json").read_text())["plan"])
    assert (plan.team_file, plan.team_rule) == (str(MIXED.resolve()), "cycle")
    assert sorted(plan.keys()) == sorted(r["episode"] for r in rows)
    report = (out / "report.md").read_text()
    assert f"`{MIXED.resolve()}`" in report and src.planned_id(5) in report and "i mod m" in report


def test_an_edited_team_file_no_longer_resolves_the_plan(tmp_path):
    team = tmp_path / "t.toml"
    team.write_text("[[robot]]\nspeed = 2\n[[robot]]\n")
    out = tmp_path / "o"
    argv = ["--robots", "2,3", "--mazes", "2013japan", "--strategies", "dfs", "--team", str(team), "--engine",
            "sim", "--max-ticks", "100", "--out", str(out)]
    assert ts.main(argv) == 0
    team.write_text("[[robot]]\nspeed = 3\n[[robot]]\n")
    plan = Plan.from_json(json.loads((out / "sweep.json").read_text())["plan"])
    from swarm.config import ConfigError

    with pytest.raises(ConfigError, match="content changed since the sweep was planned"):
        plan.episodes()


@pytest.mark.parametrize("argv,needle", [
    (["--team", "/nonexistent/t.toml"], "--team: /nonexistent/t.toml: cannot read team file"),
    (["--robots", "300", "--mazes", "2013japan"], "--robots: 300 robots do not fit in the 16x16 maze"),
    (["--robots", "2,x"], "--robots"),
    (["--robots", "0"], "--robots"),
    (["--strategies", "nope"], "--strategies:"),
    (["--mazes", "no-such-maze"], "--mazes:"),
    (["--starts", "0,0;1,1"], "--starts"),  # not a sweep flag (docs/experiments.md, "Teams")
])
def test_bad_flags_are_one_line_and_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        ts.main([*argv, "--engine", "sim", "--list"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and needle in err, err


def test_a_team_start_that_is_bad_on_one_maze_names_the_maze(tmp_path, capsys):
    from experiments import loss_sweep

    team = tmp_path / "far.toml"
    team.write_text("[[robot]]\n[[robot]]\n[[robot]]\n[[robot]]\nstart = [20, 20]\n")
    with pytest.raises(SystemExit) as e:  # fine on the 32x32 maze, outside the 16x16 one
        loss_sweep.main(["--team", str(team), "--mazes", "japan2019hef,2013japan", "--engine", "sim",
                         "--list"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1, err
    assert "--team: on 2013japan with 4 robots:" in err and "robot[3].start" in err and "outside" in err


def test_a_runtime_sweep_the_machine_cannot_hold_is_refused_unless_oversubscribed(tmp_path, capsys):
    out = tmp_path / "big"
    with pytest.raises(SystemExit) as e:
        ts.main(["--robots", "200", "--mazes", "japan2019hef", "--strategies", "dfs", "--jobs", "64",
                 "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "--oversubscribe" in err, err
    assert "64 runs of 200 robots" in err and not out.exists()
    plan = Plan(sweep="team", mazes=(), maze_ids=(), strategies=(), labels=(), params=(), losses=(0.0,),
                ranges=(1500.0,), seeds=(1,), robots=(2, 1000), max_ticks=10)
    args = Namespace(engine="runtime", scheduler=None, oversubscribe=True, jobs=64)
    check_capacity(args, plan)  # --oversubscribe: no check
    check_capacity(Namespace(**{**vars(args), "oversubscribe": False, "engine": "sim"}), plan)  # the sim
    check_capacity(Namespace(**{**vars(args), "oversubscribe": False, "scheduler": "tcp://h:1"}), plan)


@pytest.mark.e2e
def test_the_runtime_engine_gives_the_simulators_numbers_for_a_team_grid(tmp_path):
    grid = ["--robots", "2,3", "--mazes", "2013japan", "--strategies", "frontier", "--seeds", "1", "--loss",
            "0.05", "--team", str(MIXED), "--jobs", "1"]
    assert ts.main([*grid, "--engine", "runtime", "--out", str(tmp_path / "rt")]) == 0
    assert ts.main([*grid, "--engine", "sim", "--out", str(tmp_path / "sim")]) == 0
    rt, sim = (read_table(tmp_path / d / "table.parquet") for d in ("rt", "sim"))
    assert len(rt) == 2 and untimed(rt) == untimed(sim)
    assert all(r["team"] and r["msgs_dropped_loss"] > 0 for r in rt)
    for r in rt:
        for name in ("metrics.csv", "trajectories.csv"):
            a = (tmp_path / "rt" / "episodes" / r["episode"] / name).read_bytes()
            assert a == (tmp_path / "sim" / "episodes" / r["episode"] / name).read_bytes(), name
    meta = json.loads((tmp_path / "rt" / "sweep.json").read_text())
    assert meta["fresh_processes"] is False
    assert "Processes: persistent swarms" in (tmp_path / "rt" / "report.md").read_text()
