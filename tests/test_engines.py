"""The engines of a sweep: the simulator engine gives the runtime's table, files and summaries (also for a
heterogeneous team); engines are made once per worker and reused; strategy parameters and the horizon reach
every engine and the table."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from experiments.engines import ENGINES, TIMING_SUMMARY_FIELDS, Engine, EngineSpec
from experiments.episodes import Episode
from experiments.execute import execute
from experiments.tables import CURVE_COLUMNS, TABLE_COLUMNS, TIMING_COLUMNS, read_curves, read_table
from experiments.workers import ThreadPool
from swarm.config import resolve_run
from tests.conftest import REPO, sigint_default

# The grid of the engine-equality test: 2 mazes x 4 strategies x 3 losses, one seed = 24 episodes per engine:
# every strategy at every loss on both mazes, both ends (dfs-v2 runs to max-ticks, the others to coverage) and
# loss drops in 16 of them. A second seed ran the same code paths with other draws (the seed's effect on the
# draws is the golden digests' business, tests/test_golden.py), at twice the cost.
GRID = ["--mazes", "2013japan,2015apec", "--strategies", "dfs-v2,memory-greedy,commrl,frontier",
        "--losses", "0,0.05,0.1", "--seeds", "1", "--max-ticks", "300"]
# The same equality for a heterogeneous team (speeds 2 and 3, corridor sensing, per-robot ranges, a moved
# start: examples/teams/mixed.toml as it is): 1 maze x 2 strategies x 2 losses = 4 episodes per engine.
TEAM_GRID = ["--mazes", "2013japan", "--strategies", "commrl,frontier", "--losses", "0,0.1", "--max-ticks",
             "300", "--team", str(REPO / "examples" / "teams" / "mixed.toml")]
# A strategy plug-in with a declared parameter (loaded by file path, as robots load it).
SPARSE = '''
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategy import Param


class SparseDFS(DFS):
    """dfs that broadcasts only every ``every``-th tick."""

    id = "sparse-dfs-v1"
    PARAMS = {**DFS.PARAMS, "every": Param(int, 1, "broadcast every k-th tick", lo=1, hi=100)}

    def decide(self, t, x, y):
        move, out = super().decide(t, x, y)
        return move, out if t % self.params["every"] == 0 else []
'''


def sweep(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    p = subprocess.run([sys.executable, "-m", "experiments.loss_sweep", *args], cwd=REPO, capture_output=True,
                       text=True, timeout=timeout)
    assert p.returncode == 0, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    return p


def untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def both(tmp_path_factory) -> dict[str, Path]:
    """The same 24-episode grid run by each engine."""
    root = tmp_path_factory.mktemp("engines")
    outs = {}
    for engine in ("runtime", "sim"):
        outs[engine] = root / engine
        p = sweep(*GRID, "--engine", engine, "--jobs", "2", "--out", str(outs[engine]))
        assert "running 24 with 2 " in p.stdout and f"(engine {engine})" in p.stdout
    return outs


@pytest.mark.e2e
def test_the_simulator_engine_gives_the_runtimes_table_in_every_deterministic_column(both):
    runtime, sim = (read_table(both[e] / "table.parquet") for e in ("runtime", "sim"))
    assert len(runtime) == len(sim) == 24
    assert [r["episode"] for r in runtime] == [r["episode"] for r in sim]
    assert untimed(runtime) == untimed(sim)
    assert set(TIMING_COLUMNS) < {c for c, _ in TABLE_COLUMNS}
    # the grid is varied enough for the comparison to mean something
    assert {r["strategy"] for r in sim} == {"dfs-v2", "memory-greedy-v2", "commrl-v2", "frontier-v1"}
    assert {r["end"] for r in sim} == {"coverage", "max-ticks"}
    assert any(r["msgs_dropped_loss"] > 0 for r in sim)
    assert read_curves(both["runtime"] / "curves.parquet") == read_curves(both["sim"] / "curves.parquet")
    import pyarrow.parquet as pq

    assert pq.read_table(both["sim"] / "curves.parquet").column_names == [c for c, _ in CURVE_COLUMNS]


@pytest.fixture(scope="module")
def both_team(tmp_path_factory) -> dict[str, Path]:
    """TEAM_GRID run by each engine."""
    root = tmp_path_factory.mktemp("engines-team")
    outs = {}
    for engine in ("runtime", "sim"):
        outs[engine] = root / engine
        p = sweep(*TEAM_GRID, "--engine", engine, "--jobs", "2", "--out", str(outs[engine]))
        assert "running 4 with 2 " in p.stdout
    return outs


@pytest.mark.e2e
def test_the_simulator_engine_gives_the_runtimes_table_for_a_team(both_team):
    runtime, sim = (read_table(both_team[e] / "table.parquet") for e in ("runtime", "sim"))
    assert len(runtime) == len(sim) == 4 and untimed(runtime) == untimed(sim)
    team = {r["team"] for r in sim}
    assert len(team) == 1 and team.pop().startswith("mixed-")
    assert all(r["episode"].endswith(f"__team-{r['team']}") for r in sim)
    assert any(r["msgs_dropped_range"] > 0 for r in sim)  # the short ranges act
    curves = [read_curves(both_team[e] / "curves.parquet") for e in ("runtime", "sim")]
    assert curves[0] == curves[1]
    _same_files(both_team)
    first = next((both_team["sim"] / "episodes").iterdir())
    assert "blocked_speed" in (first / "metrics.csv").read_text().splitlines()[0].split(",")


@pytest.mark.e2e
def test_the_simulator_engine_writes_the_runtimes_files(both):
    _same_files(both)


def _same_files(both: dict[str, Path]) -> None:
    """Every episode's metrics.csv and trajectories.csv byte for byte, summary.json and config.json but their
    timing, and each engine's own records."""
    for d in sorted((both["sim"] / "episodes").iterdir()):
        r = both["runtime"] / "episodes" / d.name
        for f in ("metrics.csv", "trajectories.csv"):
            assert (d / f).read_bytes() == (r / f).read_bytes(), (d.name, f)
        ss, rs = (json.loads((x / "summary.json").read_text()) for x in (d, r))
        assert set(rs) - set(ss) == {"tick_latency_ms"} and set(ss) <= set(rs)
        assert {k: v for k, v in ss.items() if k not in TIMING_SUMMARY_FIELDS} == \
               {k: v for k, v in rs.items() if k not in TIMING_SUMMARY_FIELDS}
        sc, rc = (json.loads((x / "config.json").read_text()) for x in (d, r))
        assert set(sc) == set(rc) and {**sc, "run_id": None} == {**rc, "run_id": None}
        assert ss["run_id"] == sc["run_id"] and rs["run_id"] == rc["run_id"]
        assert json.loads((d / "episode.json").read_text())["engine"] == "sim"
        assert json.loads((r / "episode.json").read_text())["engine"] == "runtime"
        # a persistent swarm's processes log to swarm-logs/<worker>/, not into the episode's folder
        assert not (d / "logs").exists() and not (r / "logs").exists()
    assert (both["runtime"] / "swarm-logs").is_dir()


@pytest.mark.e2e
def test_sweep_json_names_the_engine_and_episodes_count_as_finished_only_for_theirs(both):
    for engine, out in both.items():
        meta = json.loads((out / "sweep.json").read_text())
        assert meta["engine"] == engine and meta["runs"][-1]["engine"] == engine
        other = "sim" if engine == "runtime" else "runtime"
        p = sweep(*GRID, "--engine", other, "--out", str(out), "--list")
        assert {line.split()[0] for line in p.stdout.splitlines()} == {"todo"}
        p = sweep(*GRID, "--engine", engine, "--out", str(out), "--list")
        assert {line.split()[0] for line in p.stdout.splitlines()} == {"done"}


@pytest.mark.e2e
def test_sim_worker_processes_each_keep_one_engine(both):
    pids = {json.loads(p.read_text())["pid"] for p in (both["sim"] / "episodes").glob("*/episode.json")}
    assert 1 <= len(pids) <= 2  # --jobs 2: two worker processes served all 24 episodes


class Counting(Engine):
    """A test engine: counts instances, runs and closes (the runs go to the simulator engine)."""

    name, pool = "counting", "threads"
    made: list[Counting] = []
    lock = threading.Lock()

    def __init__(self, spec: EngineSpec) -> None:
        super().__init__(spec)
        self.runs, self.closed, self.threads = 0, False, set()
        self.inner = ENGINES["sim"](spec)
        with self.lock:
            self.made.append(self)

    def run(self, episode, out_dir):
        assert not self.closed
        self.runs += 1
        self.threads.add(threading.get_ident())
        return self.inner.run(episode, out_dir)

    def close(self) -> None:
        self.closed = True


def test_an_engine_is_made_once_per_worker_thread_reused_and_closed(tmp_path, monkeypatch):
    monkeypatch.setitem(ENGINES, "counting", Counting)
    Counting.made.clear()
    eps = [Episode(resolve_run("2013japan", "frontier", seed=s, max_ticks=60)) for s in range(1, 9)]
    pool = ThreadPool(EngineSpec("counting"), jobs=2)
    try:
        res = execute(tmp_path, eps, pool, "counting", "test", progress=False)
    finally:
        pool.close()
    assert res.ran == 8 and not res.failed
    assert 1 <= len(Counting.made) <= 2 and sum(e.runs for e in Counting.made) == 8
    assert all(e.closed and len(e.threads) == 1 for e in Counting.made)
    recorded = [json.loads(p.read_text()) for p in tmp_path.glob("episodes/*/episode.json")]
    assert len(recorded) == 8 and {r["engine"] for r in recorded} == {"counting"}


def test_a_failing_episode_is_recorded_and_the_others_run(tmp_path, monkeypatch):
    class Flaky(Counting):
        name = "flaky"

        def run(self, episode, out_dir):
            if episode.config.seed == 2:
                raise RuntimeError("robot 3 exited with status 1:\n  the last line")
            return super().run(episode, out_dir)

    monkeypatch.setitem(ENGINES, "flaky", Flaky)
    eps = [Episode(resolve_run("2013japan", "frontier", seed=s, max_ticks=40)) for s in (1, 2, 3)]
    pool = ThreadPool(EngineSpec("flaky"), jobs=2)
    try:
        res = execute(tmp_path, eps, pool, "flaky", "test", progress=False)
    finally:
        pool.close()
    assert res.ran == 2 and [k for k, _ in res.failed] == [eps[1].key]
    failed = tmp_path / "episodes" / eps[1].key / "failed.txt"
    assert failed.read_text() == "robot 3 exited with status 1: the last line\n"  # one line
    assert not (failed.parent / "episode.json").exists()


def sparse_grid(tmp_path: Path) -> list[str]:
    plugin = tmp_path / "sparse.py"
    plugin.write_text(SPARSE)
    return ["--mazes", "2013japan", "--strategies", f"dfs-v2,{plugin}:SparseDFS", "--param", "every=3",
            "--losses", "0.05", "--max-ticks", "200"]


@pytest.mark.e2e
def test_a_param_reaches_only_the_strategies_that_declare_it(tmp_path):
    out = tmp_path / "sim"
    sweep(*sparse_grid(tmp_path), "--engine", "sim", "--out", str(out))
    rows = {r["strategy_id"]: r for r in read_table(out / "table.csv")}
    assert rows["dfs-v2"]["strategy"] == "dfs-v2" and rows["dfs-v2"]["params"] == "{}"
    sparse = rows["sparse-dfs-v1"]
    assert sparse["strategy"] == "sparse-dfs-v1[every=3]" and json.loads(sparse["params"]) == {"every": 3}
    assert "__sparse-dfs-v1+every=3__" in sparse["episode"]
    # broadcasting on one tick in three sends about a third of dfs's messages
    assert sparse["msgs_tx"] < 0.5 * rows["dfs-v2"]["msgs_tx"]
    cfg = json.loads((out / "episodes" / sparse["episode"] / "config.json").read_text())
    from swarm.robot.strategies.dfs import DFS
    from swarm.robot.strategy import check_params

    # every parameter travels (the plug-in's and, at their defaults, those it inherits from dfs)
    assert cfg["strategy_params"] == json.loads(json.dumps(check_params(DFS, {}) | {"every": 3}))


@pytest.mark.e2e
def test_a_plugin_with_a_param_gives_the_same_table_on_the_runtime(tmp_path):
    grid = sparse_grid(tmp_path)
    sweep(*grid, "--engine", "sim", "--out", str(tmp_path / "sim"))
    sweep(*grid, "--engine", "runtime", "--out", str(tmp_path / "runtime"))
    sim, runtime = (read_table(tmp_path / e / "table.parquet") for e in ("sim", "runtime"))
    assert len(sim) == 2 and untimed(sim) == untimed(runtime)


@pytest.mark.e2e
def test_a_bad_param_value_is_one_line_exit_2(tmp_path):
    args = sparse_grid(tmp_path)
    args[args.index("every=3")] = "every=0"
    p = subprocess.run([sys.executable, "-m", "experiments.loss_sweep", *args, "--out", str(tmp_path / "o")],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "every" in p.stderr, p.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.e2e
def test_fixed_horizon_runs_every_episode_to_max_ticks(tmp_path):
    out = tmp_path / "fixed"
    args = ["--mazes", "2013japan", "--strategies", "frontier,dfs-v2", "--losses", "0", "--max-ticks", "400",
            "--engine", "sim"]
    sweep(*args, "--fixed-horizon", "--out", str(out))
    sweep(*args, "--out", str(tmp_path / "coverage"))
    fixed = {r["strategy"]: r for r in read_table(out / "table.parquet")}
    stop = {r["strategy"]: r for r in read_table(tmp_path / "coverage" / "table.parquet")}
    for s, r in fixed.items():
        assert (r["ticks"], r["end"], r["horizon"]) == (400, "max-ticks", "fixed")
        assert r["episode"].endswith("__t400__fixed")
        assert stop[s]["horizon"] == "coverage" and stop[s]["episode"].endswith("__t400__coverage")
        # the same run up to 99%: the levels and the traffic until then agree
        for k in ("ticks_to_33", "ticks_to_66", "ticks_to_99", "bytes_to_99", "msgs_to_99"):
            assert r[k] == stop[s][k], (s, k)
    f = fixed["frontier-v1"]
    assert f["ticks_to_99"] < 400 and f["bytes_to_99"] < f["bytes_tx"]  # traffic goes on after 99%
    assert stop["frontier-v1"]["bytes_to_99"] == stop["frontier-v1"]["bytes_tx"]


@pytest.mark.e2e
def test_ctrl_c_stops_a_simulated_sweep_cleanly_and_the_rerun_finishes(tmp_path, reap_sessions):
    import os
    import signal

    from tests.conftest import session_members, wait_until

    out = tmp_path / "sigint"
    # 20 episodes (10 loss levels x 2 strategies) of 1500 ticks each (the fixed horizon: a fast planner
    # must not finish the sweep before the interrupt lands): the interrupt lands after 6, the rest still to run
    args = ["--mazes", "2013japan", "--strategies", "dfs-v2,commrl", "--seeds", "1", "--max-ticks",
            "1500", "--fixed-horizon", "--engine", "sim", "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "experiments.loss_sweep", *args], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=sigint_default)
    reap_sessions(proc.pid)
    try:
        assert wait_until(lambda: len(list(out.glob("episodes/*/episode.json"))) >= 6, 120)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the sweep and its worker processes
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    assert wait_until(lambda: not session_members(proc.pid), 10), "worker processes left behind"
    done = len(list(out.glob("episodes/*/episode.json")))
    assert 6 <= done < 20
    p = sweep(*args)
    assert f"{done} finished, running {20 - done}" in p.stdout
    assert len(read_table(out / "table.parquet")) == 20


@pytest.mark.e2e
def test_the_runtime_engine_reuses_its_processes_and_gives_the_table_of_fresh_processes(tmp_path):
    # 4 episodes on 2 workers: at most 2 sets of processes shows the reuse (the 24-episode grid above
    # compares the engines' tables).
    grid = ["--mazes", "2013japan", "--strategies", "dfs,commrl", "--losses", "0,0.1", "--seeds", "1",
            "--max-ticks", "300"]
    out = tmp_path / "swarm"
    p = sweep(*grid, "--engine", "runtime", "--jobs", "2", "--out", str(out))
    assert "running 4 with 2 jobs (engine runtime)" in p.stdout
    sweep(*grid, "--engine", "sim", "--out", str(tmp_path / "sim"))
    swarm, sim = (read_table(d / "table.parquet") for d in (out, tmp_path / "sim"))
    assert len(swarm) == 4 and untimed(swarm) == untimed(sim)
    run_ids = {json.loads(f.read_text())["run_id"] for f in out.glob("episodes/*/summary.json")}
    assert 1 <= len(run_ids) <= 2  # two workers, each one set of processes for its episodes
    workers = list((out / "swarm-logs").iterdir())
    assert 1 <= len(workers) <= 2 and all((w / "world.log").exists() for w in workers)
    fresh = tmp_path / "fresh"
    sweep(*grid, "--fresh-processes", "--jobs", "2", "--out", str(fresh))
    assert untimed(read_table(fresh / "table.parquet")) == untimed(swarm)
    assert len({json.loads(f.read_text())["run_id"] for f in fresh.glob("episodes/*/summary.json")}) == 4


class Dying(Engine):
    """A test engine whose worker process dies on seed 3 (as a crash or the OOM killer would end it)."""

    name, pool = "dying", "processes"

    def run(self, episode, out_dir):
        import os

        if episode.config.seed == 3:
            os._exit(9)
        return ENGINES["sim"](self.spec).run(episode, out_dir)


def test_a_dead_worker_process_fails_its_episodes_and_stops_the_sweep_with_one_reason(tmp_path, monkeypatch):
    from experiments.workers import PoolFailed, ProcessPool

    monkeypatch.setitem(ENGINES, "dying", Dying)  # before the pool forks its workers, which inherit it
    eps = [Episode(resolve_run("2013japan", "frontier", seed=s, max_ticks=40)) for s in range(1, 17)]
    pool = ProcessPool(EngineSpec("dying"), jobs=2)
    try:
        with pytest.raises(PoolFailed, match="a worker process died"):
            execute(tmp_path, eps, pool, "dying", "test", progress=False)
    finally:
        pool.close()
    victim = tmp_path / "episodes" / eps[2].key / "failed.txt"
    assert victim.exists() and "the worker running it failed" in victim.read_text()
    assert len(victim.read_text().splitlines()) == 1
