"""The sweeps (experiments.loss_sweep, range_sweep, coverage), report and merge, on tiny real sweeps; the
episode keys, plans and sweep.json of older versions, teams in the keys and the resume check.

Every sweep here runs real multi-process episodes (world + netem + 4 robot processes over Zenoh) but the two
shards, which test splitting and merging rather than the transport: they run on the simulator engine (whose
tables equal the runtime's, tests/test_engines.py), and their merge must give the runtime sweep's table. The
in-process simulator also checks the table against an independent computation. The report's parts on
constructed tables (and on simulator rows of all strategies) are in tests/test_report.py.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.episodes import Episode, Plan, shard_of
from experiments.tables import TABLE_COLUMNS, TIMING_COLUMNS, curve_rows, read_table, table_row, time_average
from swarm.config import resolve_run
from swarm.sim import run_config
from tests.conftest import REPO, session_members, sigint_default, wait_until
from world.artifacts import RowWriter
from world.maze import load_maze
from world.metrics import METRIC_COLUMNS

PNG = b"\x89PNG\r\n\x1a\n"
# 1 maze x 2 strategies x 2 loss levels; at 200 ticks dfs never reaches 99% on 2013japan, frontier does.
TINY = ["--mazes", "2013japan", "--strategies", "dfs-v2,frontier", "--losses", "0,0.1", "--max-ticks", "200",
        "--jobs", "2"]
COLUMNS = [c for c, _ in TABLE_COLUMNS]


def cli(module: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


def ok(p: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert p.returncode == 0, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    return p


def last_run(out: Path) -> dict:
    return json.loads((out / "sweep.json").read_text())["runs"][-1]


def summaries(out: Path) -> dict[str, int]:
    """Episode key -> mtime (ns) of its summary.json."""
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "episodes").glob("*/summary.json")}


def untimed(rows: list[dict]) -> list[tuple]:
    return sorted(tuple(r[c] for c in COLUMNS if c not in TIMING_COLUMNS) for r in rows)


def tiny_plan() -> Plan:
    m = load_maze("2013japan")
    return Plan(sweep="loss", mazes=("2013japan",), maze_ids=(m.maze_id,),
                strategies=("dfs-v2", "frontier-v1"), labels=("dfs-v2", "frontier-v1"), params=(),
                losses=(0.0, 0.1), ranges=(1500.0,), seeds=(1,), robots=(4,), max_ticks=200)


@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "full"
    p = ok(cli("experiments.loss_sweep", *TINY, "--out", str(out)))
    assert "running 4 with 2 jobs (engine runtime)" in p.stdout
    return out


@pytest.mark.e2e
def test_table_figures_and_report(full):
    keys = {e.key for e in tiny_plan().episodes()}
    parquet = read_table(full / "table.parquet")
    csv_rows = read_table(full / "table.csv")
    assert parquet == csv_rows  # the CSV round-trips exactly (floats by repr, nulls empty)
    assert len(parquet) == 4 and {r["episode"] for r in parquet} == keys
    import pyarrow.parquet as pq

    assert pq.read_table(full / "table.parquet").column_names == COLUMNS
    assert (full / "table.csv").read_text().splitlines()[0].split(",") == COLUMNS
    for r in parquet:
        d = full / "episodes" / r["episode"]
        s = json.loads((d / "summary.json").read_text())
        for f in ("config.json", "metrics.csv", "trajectories.csv"):
            assert (d / f).exists(), f
        assert not (d / "logs").exists()  # a persistent swarm's processes log to swarm-logs/<worker>/
        assert not (d / "recording.rrd").exists()  # sweeps run with record=False
        assert (r["maze"], r["strategy"], r["loss"], r["range"], r["ticks"], r["coverage"], r["ticks_to_99"],
                r["msgs_dropped_loss"]) == (s["maze"], s["strategy"], s["loss"], s["range"], s["ticks"],
                                            s["coverage"], s["ticks_to_99"], s["comm"]["msgs_dropped_loss"])
        assert (r["msgs_in_flight"], r["bytes_in_flight"]) == (s["comm"]["msgs_in_flight"],
                                                               s["comm"]["bytes_in_flight"])
        assert r["msgs_sent"] == (r["msgs_delivered"] + r["msgs_dropped_loss"] + r["msgs_dropped_range"]
                                  + r["msgs_in_flight"])
        assert (r["team"], r["blocked_speed"], r["maze_size"]) == (None, 0, "16x16") and "team_id" not in s
        assert r["episode_s"] > r["wall_s"] > 0
    dfs = [r for r in parquet if r["strategy"] == "dfs-v2"]
    assert all(r["ticks_to_99"] is None and r["ticks"] == 200 for r in dfs)  # null when never reached
    assert all(r["ticks_to_99"] is not None for r in parquet if r["strategy"] == "frontier-v1")
    png = full / "figures" / "loss_results.png"
    assert png.read_bytes()[:8] == PNG and png.stat().st_size > 10_000
    report = (full / "report.md").read_text()
    assert "frontier-v1 (extra" in report and "figures/loss_results.png" in report
    assert "without the Rerun recording" in report


def end_of(summary: dict) -> str:
    """What world's summary.json says in ``end`` (the simulator's summary leaves it out)."""
    return "coverage" if summary["ticks_to_99"] is not None else "max-ticks"


def sim_curve(ep: Episode, rows: list[dict], where: Path) -> list[dict]:
    """The curve rows of simulated metrics rows, read back through a metrics.csv as the sweep reads it."""
    path = where / f"{ep.key}.csv"
    w = RowWriter(path, METRIC_COLUMNS)
    for r in rows:
        w.write(r)
    w.close()
    return curve_rows(ep.key, ep.config.strategy, path)


@pytest.mark.e2e
def test_table_equals_the_simulator(full, tmp_path):
    """An independent check of the numbers: the simulator's summary, put through table_row, gives the
    runtime's rows bit for bit."""
    rows = {r["episode"]: r for r in read_table(full / "table.parquet")}
    for ep in tiny_plan().episodes():
        res = run_config(ep.config)
        s = dict(res.summary)
        s |= {"maze": ep.config.maze, "wall_s": rows[ep.key]["wall_s"], "end": end_of(s)}
        curve = sim_curve(ep, res.rows, tmp_path)
        mine = table_row("loss", ep, s, {"episode_s": rows[ep.key]["episode_s"]}, curve)
        assert mine == rows[ep.key]
        assert (mine["params"], mine["horizon"], mine["strategy_id"]) == ("{}", "coverage", mine["strategy"])
        if mine["end"] == "coverage":  # everything was sent in ticks 0..ticks_to_99 - 1
            assert (mine["bytes_to_99"], mine["msgs_to_99"]) == (mine["bytes_tx"], mine["msgs_tx"])
        else:
            assert mine["bytes_to_99"] is None and mine["msgs_to_99"] is None


@pytest.mark.e2e
def test_resume_runs_nothing_again(full):
    before = summaries(full)
    table = (full / "table.parquet").read_bytes()
    p = ok(cli("experiments.loss_sweep", *TINY, "--out", str(full)))
    assert "4 finished, running 0" in p.stdout
    assert last_run(full)["ran"] == 0 and last_run(full)["skipped"] == 4
    assert summaries(full) == before
    assert read_table(full / "table.parquet") == read_table_bytes(table, full)


def read_table_bytes(data: bytes, where: Path) -> list[dict]:
    tmp = where / "previous.parquet"
    tmp.write_bytes(data)
    try:
        return read_table(tmp)
    finally:
        tmp.unlink()


@pytest.mark.e2e
def test_interrupted_episode_is_rerun_alone(full):
    before = summaries(full)
    rows_before = read_table(full / "table.parquet")
    victim = sorted(before)[1]
    (full / "episodes" / victim / "summary.json").unlink()
    p = ok(cli("experiments.loss_sweep", *TINY, "--out", str(full)))
    assert "3 finished, running 1" in p.stdout
    assert last_run(full)["ran"] == 1
    after = summaries(full)
    assert set(after) == set(before)
    assert [k for k in before if after[k] != before[k]] == [victim]
    assert untimed(read_table(full / "table.parquet")) == untimed(rows_before)  # same result, deterministic


@pytest.mark.e2e
def test_report_regenerates_from_the_csv(full, tmp_path):
    shutil.copy(full / "table.csv", tmp_path / "table.csv")
    for f in ("curves.parquet", "sweep.json"):
        shutil.copy(full / f, tmp_path / f)
    ok(cli("experiments.report", "--table", str(tmp_path / "table.csv")))
    assert (tmp_path / "report.md").read_text() == (full / "report.md").read_text()
    assert (tmp_path / "figures" / "loss_results.png").read_bytes()[:8] == PNG


@pytest.mark.e2e
def test_shards_partition_the_sweep_and_merge_gives_the_same_table(full, tmp_path):
    plan = tiny_plan()
    a, b = shard_of(plan.episodes(), 0, 2), shard_of(plan.episodes(), 1, 2)
    assert {e.key for e in a}.isdisjoint({e.key for e in b})
    assert {e.key for e in a} | {e.key for e in b} == {e.key for e in plan.episodes()}
    dirs = []
    for i in (0, 1):
        d = tmp_path / f"shard{i}"
        ok(cli("experiments.loss_sweep", *TINY, "--shard", f"{i}/2", "--engine", "sim", "--out", str(d)))
        assert len(read_table(d / "table.parquet")) == 2
        dirs.append(d)
    s0, s1 = ({p.name for p in (d / "episodes").iterdir()} for d in dirs)
    assert s0.isdisjoint(s1) and s0 | s1 == {p.name for p in (full / "episodes").iterdir()}
    assert s0 == {e.key for e in a}
    merged = tmp_path / "merged"
    p = ok(cli("experiments.merge", str(merged), *map(str, dirs)))
    assert "warning" not in p.stderr
    assert untimed(read_table(merged / "table.parquet")) == untimed(read_table(full / "table.parquet"))
    assert [r["episode"] for r in read_table(merged / "table.parquet")] == sorted(s0 | s1)
    assert (merged / "figures" / "loss_results.png").read_bytes()[:8] == PNG
    assert "merged from shards" in (merged / "report.md").read_text()
    # A shard of another sweep is refused with one line.
    other = tmp_path / "other"
    shutil.copytree(dirs[1], other)
    meta = json.loads((other / "sweep.json").read_text())
    meta["plan"]["max_ticks"] = 300
    (other / "sweep.json").write_text(json.dumps(meta))
    assert_usage_error(cli("experiments.merge", str(tmp_path / "m2"), str(dirs[0]), str(other)), "max_ticks")
    # An incomplete merge still writes everything and says what is missing.
    p = ok(cli("experiments.merge", str(tmp_path / "half"), str(dirs[0])))
    assert "2 of the grid's 4 episodes are missing" in p.stderr
    assert "Incomplete" in (tmp_path / "half" / "report.md").read_text()


@pytest.mark.e2e
def test_ctrl_c_stops_cleanly_and_the_rerun_finishes(tmp_path, reap_sessions):
    out = tmp_path / "sigint"
    args = ["--mazes", "2013japan", "--strategies", "dfs", "--losses", "0,0.05,0.1", "--seeds", "1-3",
            "--max-ticks", "300", "--jobs", "2", "--out", str(out)]  # 9 episodes
    proc = subprocess.Popen([sys.executable, "-m", "experiments.loss_sweep", *args], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=sigint_default)
    reap_sessions(proc.pid)
    try:
        # Ctrl-C in a terminal reaches the whole foreground process group: do the same once the persistent
        # swarms play episodes (one has finished, others are running).
        def one_done_one_running():
            done = {p.parent for p in out.glob("episodes/*/episode.json")}
            return done and any(p.parent not in done for p in out.glob("episodes/*/metrics.csv"))

        assert wait_until(one_done_one_running, 120)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    assert wait_until(lambda: not session_members(proc.pid), 10), "processes left behind"
    assert len(list(out.glob("episodes/*/episode.json"))) < 9
    ok(cli("experiments.loss_sweep", *args, timeout=300))
    assert last_run(out)["ran"] + last_run(out)["skipped"] == 9
    assert len(read_table(out / "table.parquet")) == 9


def assert_usage_error(p: subprocess.CompletedProcess, needle: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert needle in lines[0], (needle, lines[0])


@pytest.mark.e2e
@pytest.mark.parametrize("module,args,needle", [
    ("experiments.loss_sweep", ["--mazes", "no-such-maze"], "no-such-maze"),
    ("experiments.loss_sweep", ["--mazes", "2013japan,nope"], "nope"),
    ("experiments.range_sweep", ["--strategies", "dfs,telepathy"], "telepathy"),
    ("experiments.coverage", ["--strategies", "telepathy"], "telepathy"),
    ("experiments.loss_sweep", ["--shard", "2/2"], "--shard"),
    ("experiments.range_sweep", ["--shard", "x"], "--shard"),
    ("experiments.coverage", ["--shard", "0/0"], "--shard"),
    ("experiments.loss_sweep", ["--losses", "0.1,1.5"], "--losses"),
    ("experiments.loss_sweep", ["--losses", "lots"], "--losses"),
    ("experiments.range_sweep", ["--loss", "2"], "--loss"),
    ("experiments.coverage", ["--loss", "-0.1"], "--loss"),
    ("experiments.range_sweep", ["--ranges", "500,-1"], "--ranges"),
    ("experiments.loss_sweep", ["--seeds", "-1"], "--seeds"),
    ("experiments.loss_sweep", ["--seeds", "5-1"], "--seeds"),
    ("experiments.loss_sweep", ["--jobs", "0"], "--jobs"),
    ("experiments.loss_sweep", ["--param", "nonsense"], "KEY=VALUE"),
    ("experiments.loss_sweep", ["--param", "share_nothing=false"], "share_nothing"),  # declared by none
    ("experiments.coverage", ["--engine", "warp"], "--engine"),
    ("experiments.coverage", ["--engine", "sim", "--record"], "--record"),
    ("experiments.loss_sweep", ["--scheduler", "not an address"], "--scheduler"),
    ("experiments.loss_sweep", ["--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"], "--jobs"),
    ("experiments.range_sweep", ["--episode-timeout", "-5"], "--episode-timeout"),
    ("experiments.range_sweep", ["--timeout", "5"], "--timeout"),
    ("experiments.coverage", ["--robots", "300"], "do not fit"),
    ("experiments.coverage", ["--robots", "4,300"], "300 robots do not fit"),
    ("experiments.loss_sweep", ["--team", "/nonexistent.toml"], "--team: /nonexistent.toml"),
    ("experiments.range_sweep", ["--team", "examples/teams/mixed.toml", "--robots", "2,4"], "holds 4 robots"),
    ("experiments.loss_sweep", ["--starts", "0,0;1,1;2,2;3,3"], "--starts"),
    ("experiments.coverage", ["--robots", "200", "--jobs", "64"], "--oversubscribe"),
    ("experiments.loss_sweep", ["--bogus"], "--bogus"),
])
def test_bad_flags_exit_2_with_one_line(module, args, needle, tmp_path):
    out = tmp_path / "out"
    assert_usage_error(cli(module, *args, "--out", str(out)), needle)
    assert not out.exists()  # nothing was started


@pytest.mark.e2e
def test_an_out_that_is_a_file_is_one_line_exit_2(tmp_path):
    (tmp_path / "file").write_text("x")
    assert_usage_error(cli("experiments.coverage", "--out", str(tmp_path / "file")), "--out")


@pytest.mark.e2e
@pytest.mark.parametrize("module,args,needle", [
    ("experiments.merge", ["OUT"], "shards"),
    ("experiments.merge", ["OUT", "/nonexistent"], "/nonexistent"),
])
def test_bad_report_and_merge_arguments(module, args, needle, tmp_path):
    args = [str(tmp_path / a) if a == "OUT" else a for a in args]
    assert_usage_error(cli(module, *args), needle)


def test_shard_list_is_deterministic_and_covers_the_grid():
    mazes = ("2013japan", "2015apec", "2012japan-ef")
    eps = Plan(sweep="coverage", mazes=mazes, maze_ids=tuple(load_maze(m).maze_id for m in mazes),
               strategies=("dfs-v1", "commrl-v1"), labels=("dfs-v1", "commrl-v1"), params=(), losses=(0.0,),
               ranges=(1500.0,), seeds=(1, 2, 3), robots=(4,), max_ticks=10).episodes()
    assert len(eps) == 18
    parts = [shard_of(list(reversed(eps)), i, 4) for i in range(4)]
    assert sorted(e.key for p in parts for e in p) == sorted(e.key for e in eps)
    assert parts == [shard_of(eps, i, 4) for i in range(4)]  # independent of the input order
    assert max(map(len, parts)) - min(map(len, parts)) <= 1


def test_time_average_carries_the_final_state():
    curve = [{"tick": 0, "coverage": 0.0}, {"tick": 1, "coverage": 0.5}, {"tick": 2, "coverage": 1.0}]
    assert time_average(curve, 3, "coverage") == (0 + 0.5 + 1 + 1) / 4
    assert time_average(curve, 1, "coverage") == 0.25


def test_episode_matches_only_its_own_completed_summary_and_configuration():
    ep = Episode(resolve_run("2013japan", "dfs-v2", loss=0.05, max_ticks=1000))
    s = {"maze_id": ep.config.maze_id, "strategy": "dfs-v2", "strategy_id": "dfs-v2", "loss": 0.05,
         "range": 1500.0, "seed": 1, "robots": 4, "max_ticks": 1000, "profile": "paper", "end": "coverage"}
    assert ep.summary_matches(s)
    assert not ep.summary_matches(s | {"loss": 0.06})
    assert not ep.summary_matches(s | {"error": "interrupted", "end": "error"})
    assert not ep.summary_matches({k: v for k, v in s.items() if k != "end"})
    recorded = json.loads(json.dumps(ep.config.to_json() | {"run_id": "x", "versions": {}}))
    assert ep.config_matches(recorded)  # through JSON, with what a run adds beside the configuration
    assert not ep.config_matches(recorded | {"stop_on_coverage": False})
    assert not ep.config_matches(recorded | {"radio": recorded["radio"] | {"delay_us": 20000.0}})
    assert not ep.config_matches(recorded | {"strategy_params": {"x": 1}})
    assert not ep.config_matches(None)


def test_episode_key_names_label_and_horizon():
    ep = Episode(resolve_run("2013japan", "dfs-v2", loss=0.05, max_ticks=300, stop_on_coverage=False))
    assert ep.key == "2013japan-dcaafb9a683d__dfs-v2__loss0.05__range1500.0__seed1__n4__t300__fixed"
    from experiments.episodes import folder_name

    assert folder_name("commrl-v1[share_q=false]") == "commrl-v1+share_q=false"
    assert folder_name("a-v1[k=2,z=true]") == "a-v1+k=2+z=true"
    odd = folder_name("a-v1[name=x/y z]")
    assert "/" not in odd and " " not in odd and odd != folder_name("a-v1[name=x_y_z]")


@pytest.mark.e2e
def test_lists_are_comma_or_space_separated_and_seeds_are_seeds(tmp_path):
    def keys(*args: str) -> list[str]:
        p = ok(cli("experiments.coverage", *args, "--list", "--out", str(tmp_path / "o")))
        return [line.split()[1] for line in p.stdout.splitlines()]

    comma = keys("--mazes", "2013japan,2015apec", "--strategies", "dfs,frontier", "--seeds", "1-3,7")
    space = keys("--mazes", "2013japan", "2015apec", "--strategies", "dfs", "frontier", "--seeds", "1-3", "7")
    assert comma == space and len(comma) == 2 * 2 * 4
    assert {k.split("__seed")[1].split("__")[0] for k in comma} == {"1", "2", "3", "7"}
    assert all("__seed5__" in k for k in keys("--mazes", "2013japan", "--seeds", "5"))  # 5 = seed 5
    from experiments.grids import DEFAULT_STRATEGIES

    assert len(keys("--mazes", "2013japan", "--seeds", "5")) == len(DEFAULT_STRATEGIES)  # the default strategies
    # package.module:Class names a strategy as well; the same class twice is one strategy
    mod = keys("--mazes", "2013japan", "--strategies", "swarm.robot.strategies.frontier:Frontier,frontier-v1")
    assert len(mod) == 1 and "__frontier-v1__" in mod[0]
    assert not (tmp_path / "o").exists()  # --list runs and writes nothing


@pytest.mark.parametrize("module", ["loss_sweep", "range_sweep", "coverage", "team_sweep", "strategy_table"])
def test_every_sweep_flag_has_help(module):
    import importlib

    from experiments.sweep import make_parser

    mod = importlib.import_module(f"experiments.{module}")
    p = make_parser(f"python -m experiments.{module}", "x", "out")
    mod.grid(p)
    flags = {a.option_strings[-1]: a.help for a in p._actions if a.option_strings and a.dest != "help"}
    common = {"--mazes", "--strategies", "--param", "--seeds", "--robots", "--max-ticks", "--fixed-horizon",
              "--out", "--jobs", "--shard", "--no-record", "--episode-timeout", "--list", "--engine",
              "--scheduler", "--team", "--fresh-processes", "--oversubscribe"}
    assert common <= set(flags) and len(flags) > len(common)  # and the sweep's grid flags
    assert all(h and len(h) > 10 for h in flags.values()), [f for f, h in flags.items() if not h]


def test_a_team_shows_in_the_key_and_the_resume_check_only_when_there_is_one():
    from experiments.episodes import episode_key

    plain = Episode(resolve_run("2013japan", "dfs-v2", max_ticks=300))
    team = Episode(resolve_run("2013japan", "dfs-v2", max_ticks=300, team=REPO / "examples/teams/mixed.toml"))
    assert plain.key == "2013japan-dcaafb9a683d__dfs-v2__loss0.0__range1500.0__seed1__n4__t300__coverage"
    assert team.key == f"{plain.key}__team-{team.config.team_id}" and team.config.team_id.startswith("mixed-")
    assert episode_key("m", "dfs-v1", 0, 1500, 1, 4, 300, "coverage", None) == \
        episode_key("m", "dfs-v1", 0, 1500, 1, 4, 300, "coverage")
    s = {k: v for k, v in team.expected().items() if k != "team_id"} | {"end": "coverage"}
    assert plain.summary_matches(s) and not team.summary_matches(s)  # world writes team_id only with a team
    assert team.summary_matches(s | {"team_id": team.config.team_id})
    assert not plain.summary_matches(s | {"team_id": team.config.team_id})
    assert not team.summary_matches(s | {"team_id": "mixed-000000000000"})


def test_an_older_sweep_json_with_one_robots_number_reads_as_one_size(tmp_path):
    from experiments.sweep import normalised_plan

    plan = tiny_plan()
    old = plan.to_json()
    old["robots"] = 4
    for k in ("team_file", "team_rule", "team_ids"):
        del old[k]
    assert Plan.from_json(old) == plan and Plan.from_json(old).keys() == plan.keys()
    assert normalised_plan(old) == json.loads(json.dumps(plan.to_json()))
    assert normalised_plan({"sweep": "loss"}) is None and normalised_plan(None) is None


def test_merge_joins_a_shard_of_an_older_version_with_one_of_this(tmp_path):
    """A sweep.json whose plan has one ``robots`` number merges with one that has a list of sizes."""
    from experiments.merge import merge
    from experiments.tables import write_csv

    plan = tiny_plan()
    rows = []
    for i, ep in enumerate(plan.episodes()):
        res = run_config(ep.config)
        s = dict(res.summary) | {"maze": ep.config.maze, "wall_s": 0.1, "end": end_of(res.summary)}
        rows.append(table_row("loss", ep, s, {"episode_s": 0.2}, sim_curve(ep, res.rows, tmp_path)))
    dirs = []
    for i, plan_json in enumerate((plan.to_json(), {**plan.to_json(), "robots": 4})):
        d = tmp_path / f"shard{i}"
        d.mkdir()
        write_csv(d / "table.csv", rows[i::2])
        (d / "sweep.json").write_text(json.dumps({"plan": plan_json, "shard": [i, 2], "engine": "sim"}))
        dirs.append(d)
    n, total = merge(tmp_path / "merged", dirs)
    assert (n, total) == (4, 4)
    merged = json.loads((tmp_path / "merged" / "sweep.json").read_text())
    assert merged["plan"]["robots"] == [4]
    other = json.loads((dirs[1] / "sweep.json").read_text())
    other["plan"]["robots"] = 8
    (dirs[1] / "sweep.json").write_text(json.dumps(other))
    with pytest.raises(ValueError, match="robots"):
        merge(tmp_path / "m2", dirs)


@pytest.mark.parametrize("fresh,needle", [
    (False, "Processes: persistent swarms: each worker's world, netem and robot processes started once"),
    (True, "Processes: fresh processes: new world, netem and robot processes for every episode"),
    ("mixed", "Processes: persistent swarms in some shards, fresh processes in others"),
    (None, None),
])
def test_the_report_says_how_the_runtime_served_the_episodes(fresh, needle):
    from experiments.report import engine_lines

    meta = {"engine": "runtime", **({"fresh_processes": fresh} if fresh is not None else {})}
    header, setup = engine_lines(meta)
    assert header.startswith("Engine: `runtime` (the multi-process runtime over Zenoh)")
    if needle is None:  # a sweep.json from before it was recorded: the header says nothing, the setup says so
        assert header == "Engine: `runtime` (the multi-process runtime over Zenoh)"
        assert "not recorded" in setup
    else:
        assert needle in header and "not recorded" not in setup
    assert ("swarm.launch.Swarm" in setup) == (fresh is False)
    assert ("`--fresh-processes`" in setup) == (fresh is True)


@pytest.mark.e2e
def test_a_paper_sweep_with_a_robots_axis_reports_the_papers_team_size(tmp_path):
    out = tmp_path / "sizes"
    p = ok(cli("experiments.loss_sweep", "--mazes", "2013japan", "--strategies", "dfs-v2,frontier",
               "--losses", "0", "--robots", "2,4", "--max-ticks", "200", "--engine", "sim", "--out", str(out)))
    assert "4 episodes (1 maze x 2 strategies x 1 loss level x 2 team sizes x 1 seed)" in p.stdout
    rows = read_table(out / "table.parquet")
    assert sorted(r["robots"] for r in rows) == [2, 2, 4, 4]
    assert all(r["episode"].split("__n")[1].startswith(str(r["robots"])) for r in rows)
    report = (out / "report.md").read_text()
    assert "**One team size:** the table holds team sizes 2, 4" in report
    assert "the 4-robot episodes (2 of 4; the paper's team)" in report and "Incomplete" not in report
    assert "4 robots at the corners" in report and "| dfs-v2 | 0% | 1x1 |" in report


@pytest.mark.e2e
def test_bench_sweep_times_every_engine_on_one_grid_and_finds_the_same_table(capsys):
    from experiments import bench_sweep

    # One strategy (10 loss levels): the engines' equality on every strategy is tests/test_engines.py's.
    code = bench_sweep.main(["--mazes", "2013japan", "--strategies", "dfs",
                             "--variants", "persistent,fresh,sim"])
    out = capsys.readouterr().out
    assert code == 0, out
    lines = [ln for ln in out.splitlines() if ln.startswith("bench_sweep ")]
    assert [ln.split(":")[0] for ln in lines] == ["bench_sweep persistent", "bench_sweep fresh", "bench_sweep sim"]
    assert all("10 of 10 episodes" in ln for ln in lines), lines
    overheads = [float(ln.split("overhead beyond the ticks ")[1].split(" s")[0]) for ln in lines[:2]]
    assert 0 <= overheads[0] < overheads[1]  # a reused swarm costs less per episode than starting one
    assert "identical in every deterministic column" in out
