"""Sweeps on a Dask cluster (``--scheduler``): a scheduler and two workers started here on 127.0.0.1, ended
by pid. The cluster's table is the local one; resume, progress and Ctrl-C work as locally; an unreachable
scheduler or a missing Dask is one line."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments.tables import TIMING_COLUMNS, read_table
from tests.conftest import REPO, sigint_default, wait_until

pytest.importorskip("distributed", reason="the [cluster] extra is not installed: pip install -e '.[cluster]'")
pytestmark = pytest.mark.e2e

DASK = Path(sys.executable).parent / "dask"
GRID = ["--mazes", "2013japan,2015apec", "--strategies", "dfs,commrl", "--losses", "0,0.1", "--seeds", "1-3",
        "--max-ticks", "300"]  # 24 episodes


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sweep(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "experiments.loss_sweep", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def ok(p: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert p.returncode == 0, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    return p


def untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` and two single-thread ``dask worker`` processes on loopback; yields the address and
    the workers' pids."""
    from distributed import Client

    logs = tmp_path_factory.mktemp("dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(logs / f"{name}.log", "wb")
        try:
            p = subprocess.Popen([str(DASK), *args], cwd=REPO, stdout=log, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL)
        finally:
            log.close()
        procs.append(p)
        return p

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        workers = [start(f"worker{i}", "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                         "--host", "127.0.0.1", "--name", f"w{i}", "--death-timeout", "60") for i in range(2)]
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        yield address, {p.pid for p in workers}
    finally:
        stop(list(reversed(procs)))


@pytest.fixture(scope="module")
def local(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local") / "sim"
    ok(sweep(*GRID, "--engine", "sim", "--jobs", "2", "--out", str(out)))
    return out


@pytest.fixture(scope="module")
def on_cluster(cluster, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    address, _ = cluster
    out = tmp_path_factory.mktemp("cluster") / "sim"
    return out, ok(sweep(*GRID, "--engine", "sim", "--scheduler", address, "--out", str(out)))


def test_a_cluster_sweep_gives_the_local_table(on_cluster, local, cluster):
    out, p = on_cluster
    address, worker_pids = cluster
    assert f"running 24 with 2 worker threads of {address} (engine sim)" in p.stdout
    assert "loss: 24/24 episodes" in p.stdout  # progress, plain lines off a terminal
    assert untimed(read_table(out / "table.parquet")) == untimed(read_table(local / "table.parquet"))
    assert (out / "curves.parquet").read_bytes() == (local / "curves.parquet").read_bytes()
    records = [json.loads(f.read_text()) for f in (out / "episodes").glob("*/episode.json")]
    assert len(records) == 24 and {r["engine"] for r in records} == {"sim"}
    assert {r["pid"] for r in records} == worker_pids  # both workers ran episodes, the sweep none
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["engine"] == "sim" and meta["scheduler"] == address
    for d in (out / "episodes").iterdir():  # the files came back from the workers
        names = {f.name for f in d.iterdir()}
        assert {"config.json", "metrics.csv", "trajectories.csv", "summary.json"} <= names


def test_a_cluster_sweep_resumes(on_cluster, cluster):
    out, _ = on_cluster
    before = {f: f.stat().st_mtime_ns for f in (out / "episodes").glob("*/summary.json")}
    p = ok(sweep(*GRID, "--engine", "sim", "--scheduler", cluster[0], "--out", str(out)))
    assert "24 finished, running 0" in p.stdout
    assert {f: f.stat().st_mtime_ns for f in (out / "episodes").glob("*/summary.json")} == before


def test_the_runtime_engine_runs_on_the_workers(cluster, local, tmp_path):
    args = ["--mazes", "2013japan", "--strategies", "dfs,commrl", "--losses", "0.1", "--seeds", "2",
            "--max-ticks", "300"]
    out = tmp_path / "runtime"
    ok(sweep(*args, "--scheduler", cluster[0], "--out", str(out)))
    rows = read_table(out / "table.parquet")
    want = {r["episode"]: r for r in untimed(read_table(local / "table.parquet"))}
    assert len(rows) == 2 and untimed(rows) == [want[r["episode"]] for r in rows]
    for d in (out / "episodes").iterdir():
        # real processes ran it: world wrote the configuration, netem's statistics came back in the summary
        summary = json.loads((d / "summary.json").read_text())
        assert summary["netem_radio"]["loss"] == 0.1 and "tick_latency_ms" in summary
        assert json.loads((d / "episode.json").read_text())["pid"] in cluster[1]


def test_ctrl_c_stops_a_cluster_sweep_and_the_rerun_finishes(cluster, local, tmp_path):
    out = tmp_path / "sigint"
    args = [*GRID, "--seeds", "1-6", "--engine", "sim", "--scheduler", cluster[0], "--out", str(out)]  # 48
    proc = subprocess.Popen([sys.executable, "-m", "experiments.loss_sweep", *args], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=sigint_default)
    try:
        assert wait_until(lambda: len(list(out.glob("episodes/*/episode.json"))) >= 4, 120)
        os.kill(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    assert took < 30
    done = len(list(out.glob("episodes/*/episode.json")))
    assert done < 48
    p = ok(sweep(*args))
    assert f"{done} finished, running {48 - done}" in p.stdout
    rows = read_table(out / "table.parquet")
    assert len(rows) == 48
    want = {r["episode"]: r for r in untimed(read_table(local / "table.parquet"))}
    assert all(want[r["episode"]] == r for r in untimed(rows) if r["episode"] in want)


def test_an_unreachable_scheduler_is_one_line_and_exit_1(tmp_path):
    out = tmp_path / "out"
    t0 = time.monotonic()
    p = sweep("--mazes", "2013japan", "--strategies", "dfs", "--losses", "0", "--engine", "sim",
              "--scheduler", f"tcp://127.0.0.1:{free_port()}", "--out", str(out), timeout=120)
    took = time.monotonic() - t0
    assert p.returncode == 1, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the Dask scheduler" in lines[0] and "Traceback" not in p.stderr
    assert took < 60
    assert not out.exists()


def test_scheduler_without_dask_is_one_line_exit_2(tmp_path):
    fake = tmp_path / "nodask" / "distributed"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError(\"No module named 'distributed'\")\n")
    env = dict(os.environ, PYTHONPATH=str(fake.parent))
    p = subprocess.run([sys.executable, "-m", "experiments.loss_sweep", "--mazes", "2013japan", "--scheduler",
                        "tcp://127.0.0.1:8786", "--out", str(tmp_path / "out")], cwd=REPO,
                       capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "mazeswarm[cluster]" in lines[0] and "Traceback" not in p.stderr, p.stderr
    # and without --scheduler the sweep never imports Dask
    p = subprocess.run([sys.executable, "-m", "experiments.loss_sweep", "--mazes", "2013japan",
                        "--strategies", "frontier", "--losses", "0", "--max-ticks", "50", "--engine", "sim",
                        "--out", str(tmp_path / "local")], cwd=REPO, capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 0, p.stderr
