"""The sweeps (experiments.loss_sweep, range_sweep, coverage), report and merge, on tiny real sweeps.

Every sweep here runs real multi-process episodes (world + netem + 4 robot processes over Zenoh); the
in-process simulator is used only to check the table against an independent computation. The report's parts
on constructed tables (and on simulator rows of all strategies) are in tests/test_report.py.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments.episodes import Episode, Plan, shard_of
from experiments.tables import TABLE_COLUMNS, TIMING_COLUMNS, curve_rows, read_table, table_row, time_average
from swarm.config import resolve_run
from swarm.sim import run_config
from tests.conftest import REPO, session_members, wait_until
from world.artifacts import RowWriter
from world.maze import load_maze
from world.metrics import METRIC_COLUMNS

PNG = b"\x89PNG\r\n\x1a\n"
# 1 maze x 2 strategies x 2 loss levels; at 200 ticks dfs never reaches 99% on 2013japan, frontier does.
TINY = ["--mazes", "2013japan", "--strategies", "dfs,frontier", "--losses", "0,0.1", "--max-ticks", "200",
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
                losses=(0.0, 0.1), ranges=(1500.0,), seeds=(1,), robots=4, max_ticks=200)


@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "full"
    p = ok(cli("experiments.loss_sweep", *TINY, "--out", str(out)))
    assert "running 4 with 2 jobs (engine runtime)" in p.stdout
    return out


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
        for f in ("config.json", "metrics.csv", "trajectories.csv", "logs"):
            assert (d / f).exists(), f
        assert not (d / "recording.rrd").exists()  # sweeps run with record=False
        assert (r["maze"], r["strategy"], r["loss"], r["range"], r["ticks"], r["coverage"], r["ticks_to_99"],
                r["msgs_dropped_loss"]) == (s["maze"], s["strategy"], s["loss"], s["range"], s["ticks"],
                                            s["coverage"], s["ticks_to_99"], s["comm"]["msgs_dropped_loss"])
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


def test_report_regenerates_from_the_csv(full, tmp_path):
    shutil.copy(full / "table.csv", tmp_path / "table.csv")
    for f in ("curves.parquet", "sweep.json"):
        shutil.copy(full / f, tmp_path / f)
    ok(cli("experiments.report", "--table", str(tmp_path / "table.csv")))
    assert (tmp_path / "report.md").read_text() == (full / "report.md").read_text()
    assert (tmp_path / "figures" / "loss_results.png").read_bytes()[:8] == PNG


def test_shards_partition_the_sweep_and_merge_gives_the_same_table(full, tmp_path):
    plan = tiny_plan()
    a, b = shard_of(plan.episodes(), 0, 2), shard_of(plan.episodes(), 1, 2)
    assert {e.key for e in a}.isdisjoint({e.key for e in b})
    assert {e.key for e in a} | {e.key for e in b} == {e.key for e in plan.episodes()}
    dirs = []
    for i in (0, 1):
        d = tmp_path / f"shard{i}"
        ok(cli("experiments.loss_sweep", *TINY, "--shard", f"{i}/2", "--out", str(d)))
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


def test_ctrl_c_stops_cleanly_and_the_rerun_finishes(tmp_path):
    out = tmp_path / "sigint"
    args = ["--mazes", "2013japan", "--strategies", "dfs", "--losses", "0,0.05,0.1", "--max-ticks", "300",
            "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "experiments.loss_sweep", *args], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        # Ctrl-C in a terminal reaches the whole foreground process group: do the same once episodes run.
        assert wait_until(lambda: len(list((out / "episodes").glob("*/logs/robot-3.log"))) >= 2, 60)
        time.sleep(0.3)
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
    ok(cli("experiments.loss_sweep", *args))
    assert last_run(out)["ran"] + last_run(out)["skipped"] == 3
    assert len(read_table(out / "table.parquet")) == 3


def assert_usage_error(p: subprocess.CompletedProcess, needle: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert needle in lines[0], (needle, lines[0])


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
    ("experiments.loss_sweep", ["--param", "share_nothing=false"], "share_nothing"),  # no strategy declares it
    ("experiments.coverage", ["--engine", "warp"], "--engine"),
    ("experiments.coverage", ["--engine", "sim", "--record"], "--record"),
    ("experiments.loss_sweep", ["--scheduler", "not an address"], "--scheduler"),
    ("experiments.loss_sweep", ["--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"], "--jobs"),
    ("experiments.range_sweep", ["--episode-timeout", "-5"], "--episode-timeout"),
    ("experiments.range_sweep", ["--timeout", "5"], "--timeout"),
    ("experiments.coverage", ["--robots", "300"], "do not fit"),
    ("experiments.loss_sweep", ["--bogus"], "--bogus"),
])
def test_bad_flags_exit_2_with_one_line(module, args, needle, tmp_path):
    out = tmp_path / "out"
    assert_usage_error(cli(module, *args, "--out", str(out)), needle)
    assert not out.exists()  # nothing was started


def test_an_out_that_is_a_file_is_one_line_exit_2(tmp_path):
    (tmp_path / "file").write_text("x")
    assert_usage_error(cli("experiments.coverage", "--out", str(tmp_path / "file")), "--out")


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
               ranges=(1500.0,), seeds=(1, 2, 3), robots=4, max_ticks=10).episodes()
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
    ep = Episode(resolve_run("2013japan", "dfs", loss=0.05, max_ticks=1000))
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
    ep = Episode(resolve_run("2013japan", "dfs", loss=0.05, max_ticks=300, stop_on_coverage=False))
    assert ep.key == "2013japan-dcaafb9a683d__dfs-v2__loss0.05__range1500.0__seed1__n4__t300__fixed"
    from experiments.episodes import folder_name

    assert folder_name("commrl-v1[share_q=false]") == "commrl-v1+share_q=false"
    assert folder_name("a-v1[k=2,z=true]") == "a-v1+k=2+z=true"
    odd = folder_name("a-v1[name=x/y z]")
    assert "/" not in odd and " " not in odd and odd != folder_name("a-v1[name=x_y_z]")


def test_lists_are_comma_or_space_separated_and_seeds_are_seeds(tmp_path):
    def keys(*args: str) -> list[str]:
        p = ok(cli("experiments.coverage", *args, "--list", "--out", str(tmp_path / "o")))
        return [line.split()[1] for line in p.stdout.splitlines()]

    comma = keys("--mazes", "2013japan,2015apec", "--strategies", "dfs,frontier", "--seeds", "1-3,7")
    space = keys("--mazes", "2013japan", "2015apec", "--strategies", "dfs", "frontier", "--seeds", "1-3", "7")
    assert comma == space and len(comma) == 2 * 2 * 4
    assert {k.split("__seed")[1].split("__")[0] for k in comma} == {"1", "2", "3", "7"}
    assert all("__seed5__" in k for k in keys("--mazes", "2013japan", "--seeds", "5"))  # 5 = seed 5
    assert len(keys("--mazes", "2013japan", "--seeds", "5")) == 4
    # package.module:Class names a strategy as well; the same class twice is one strategy
    mod = keys("--mazes", "2013japan", "--strategies", "swarm.robot.strategies.frontier:Frontier,frontier-v1")
    assert len(mod) == 1 and "__frontier-v1__" in mod[0]
    assert not (tmp_path / "o").exists()  # --list runs and writes nothing


@pytest.mark.parametrize("module", ["loss_sweep", "range_sweep", "coverage", "strategy_table"])
def test_every_sweep_flag_has_help(module):
    import importlib

    from experiments.sweep import make_parser

    mod = importlib.import_module(f"experiments.{module}")
    p = make_parser(f"python -m experiments.{module}", "x", "out")
    mod.grid(p)
    flags = {a.option_strings[-1]: a.help for a in p._actions if a.option_strings and a.dest != "help"}
    common = {"--mazes", "--strategies", "--param", "--seeds", "--robots", "--max-ticks", "--fixed-horizon",
              "--out", "--jobs", "--shard", "--no-record", "--episode-timeout", "--list", "--engine",
              "--scheduler"}
    assert common <= set(flags) and len(flags) > len(common)  # and the sweep's grid flags
    assert all(h and len(h) > 10 for h in flags.values()), [f for f, h in flags.items() if not h]
