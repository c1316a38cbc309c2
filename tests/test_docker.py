"""The live swarm in containers: ``docker compose up --build`` runs world, netem and N robots to coverage.

Skipped, with the reason, when no Docker engine answers. Run as root with ``MAZESWARM_DOCKER_SETUP=1``, the
module first runs ``../shared/tools/docker-sandbox.sh`` (installs and starts the engine, the compose plugin
and the base image when missing; idempotent), so CI can turn the test on.

Each case is its own compose project (unique name, unique run id, free host ports published on 127.0.0.1,
runs folder in ``tmp_path``); it is always taken down, and the test checks nothing of it remains. Both cases
use the one image ``mazeswarm:latest``, so only the first case pays for the build.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from swarm.transport.session import free_port
from tests.conftest import REPO, read_csv
from world.rrd import read_scalar_series

pytestmark = [pytest.mark.docker, pytest.mark.slow, pytest.mark.e2e]

SETUP_SCRIPT = Path(__file__).resolve().parents[2] / "shared" / "tools" / "docker-sandbox.sh"
UP_TIMEOUT_S = 600.0  # build (from scratch: a few minutes) + run (~10-20 s at 100 ms a tick)
CMD_TIMEOUT_S = 120.0


def _run(*args: str, timeout: float = CMD_TIMEOUT_S, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, timeout=timeout, **kw)


def _engine_problem() -> str | None:
    """Why Docker cannot be used here, or None when an engine and the compose plugin answer."""
    if shutil.which("docker") is None:
        return "no docker command on PATH"
    try:
        info = _run("docker", "info", "--format", "{{.ServerVersion}}", timeout=30)
        if info.returncode != 0:
            last = (info.stderr.strip().splitlines() or ["no output"])[-1]
            return f"no Docker engine answers (`docker info`: {last})"
        comp = _run("docker", "compose", "version", timeout=30)
        if comp.returncode != 0:
            return "the Docker Compose v2 plugin is missing (`docker compose version` failed)"
    except subprocess.TimeoutExpired:
        return "`docker info` did not answer within 30 s"
    return None


@pytest.fixture(scope="module")
def docker_engine() -> None:
    if os.environ.get("MAZESWARM_DOCKER_SETUP") == "1" and os.geteuid() == 0:
        if not SETUP_SCRIPT.is_file():
            pytest.fail(f"MAZESWARM_DOCKER_SETUP=1 but {SETUP_SCRIPT} does not exist")
        r = _run("bash", str(SETUP_SCRIPT), timeout=1800)
        if r.returncode != 0:  # asked for explicitly: a broken setup is a failure, not a skip
            pytest.fail(f"{SETUP_SCRIPT} failed ({r.returncode}): {r.stderr[-2000:]}")
    problem = _engine_problem()
    if problem is not None:
        pytest.skip(problem + " (as root, MAZESWARM_DOCKER_SETUP=1 runs ../shared/tools/docker-sandbox.sh)")


def _compose(project: str, *args: str, env: dict[str, str], timeout: float = CMD_TIMEOUT_S):
    return _run("docker", "compose", "-f", str(REPO / "compose.yaml"), "-p", project, *args,
                timeout=timeout, cwd=REPO, env=env)


def _leftovers(project: str, env: dict[str, str]) -> dict[str, list[str]]:
    """Whatever of the compose project still exists: its containers (two ways), networks and volumes."""
    label = f"label=com.docker.compose.project={project}"
    return {
        "compose ps -a -q": _compose(project, "ps", "-a", "-q", env=env).stdout.split(),
        "docker ps -a": _run("docker", "ps", "-a", "-q", "--filter", label).stdout.split(),
        "docker network ls": _run("docker", "network", "ls", "-q", "--filter", label).stdout.split(),
        "docker volume ls": _run("docker", "volume", "ls", "-q", "--filter", label).stdout.split(),
    }


def _containers(project: str, env: dict[str, str]) -> list[dict]:
    """``docker compose ps -a`` as a list of dicts (Service, State, ExitCode, ...)."""
    ps = _compose(project, "ps", "-a", "--format", "json", env=env)
    assert ps.returncode == 0, ps.stderr
    text = ps.stdout.strip()
    if not text:
        return []
    return json.loads(text) if text.startswith("[") else [json.loads(line) for line in text.splitlines()]


def _wait_up(up: subprocess.Popen, project: str, env: dict[str, str],
             deadline: float) -> tuple[int | None, str]:
    """Waits for ``compose up`` to return (every container exited), at most until ``deadline``.

    A world that fails (bad flag, crash) would leave netem and the robots waiting out their join timeout
    (300 s), and this compose/engine pair hangs after ``--abort-on-container-failure``: so watch world and
    give up early when it exits non-zero. Returns (exit status of compose up, "") or (None, why).
    """
    world_failed_at = None
    while time.monotonic() < deadline:
        try:
            return up.wait(timeout=3), ""
        except subprocess.TimeoutExpired:
            pass
        world = [r for r in _containers(project, env) if r["Service"] == "world"]
        if world and world[0]["State"] == "exited" and world[0]["ExitCode"] != 0:
            world_failed_at = world_failed_at or time.monotonic()
            if time.monotonic() - world_failed_at > 15:
                return None, f"world exited {world[0]['ExitCode']}; netem and robots were still waiting"
    return None, f"compose up did not finish in {UP_TIMEOUT_S:g} s"


@pytest.mark.parametrize("robots", [4, 6])
def test_compose_up_runs_a_live_swarm_to_coverage(docker_engine, tmp_path, robots):
    tag = uuid.uuid4().hex[:10]
    project, run_id = f"mazeswarm-test-{tag}", f"docker-{robots}-{tag}"
    runs = tmp_path / "runs"
    runs.mkdir()
    viewer_port, grpc_port = free_port(), free_port()
    while grpc_port == viewer_port:
        grpc_port = free_port()
    env = dict(os.environ, HOME=os.environ.get("HOME", str(tmp_path)),
               MAZE="2012japan-ef", STRATEGY="dfs", ROBOTS=str(robots), TICK_MS="100", LOSS="0.05",
               RANGE="1500", SEED="1", MAX_TICKS="1000", LINGER_S="1", RUN_ID=run_id, RUNS_DIR=str(runs),
               VIEWER_PORT=str(viewer_port), GRPC_PORT=str(grpc_port), PUBLISH_IP="127.0.0.1",
               VIEWER_HOST="localhost")
    log_path = tmp_path / "compose-up.log"
    down_done = False
    try:
        t0 = time.monotonic()
        with open(log_path, "w") as log:
            up = subprocess.Popen(["docker", "compose", "-f", str(REPO / "compose.yaml"), "-p", project,
                                   "up", "--build", "--no-color"], cwd=REPO, env=env, stdout=log,
                                  stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            code, why = _wait_up(up, project, env, t0 + UP_TIMEOUT_S)
            if code is None:
                up.kill()
                up.wait(timeout=30)
                pytest.fail(f"{why}; compose log tail:\n" + log_path.read_text()[-4000:])
        took = time.monotonic() - t0
        out = log_path.read_text()
        assert code == 0, out[-4000:]
        print(f"compose up ({robots} robots) took {took:.1f} s")

        # Every container ran to the end and exited 0: the one-shot keys writer, world, netem, one robot each.
        rows = _containers(project, env)
        services = sorted(r["Service"] for r in rows)
        assert services == ["keys", "netem", *["robot"] * robots, "world"], services
        assert all(r["State"] == "exited" and r["ExitCode"] == 0 for r in rows), (rows, out[-4000:])
        url = f"http://localhost:{viewer_port}/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{grpc_port}%2Fproxy"
        assert f"live viewer: {url}" in out, out[-4000:]  # the URL names the published host ports

        run_dir = runs / run_id
        s = json.loads((run_dir / "summary.json").read_text())
        assert s["end"] == "coverage" and s["coverage"] >= 0.99, s
        assert s["robots"] == robots and s["clock"] == "realtime" and s["failed"] == {}, s
        assert s["run_id"] == run_id

        traj = read_csv(run_dir / "trajectories.csv")
        assert sorted({int(r["robot"]) for r in traj}) == list(range(robots))  # --id auto: 0..N-1, once each
        rows_at_0 = [r for r in traj if r["tick"] == "0"]
        assert len(rows_at_0) == robots

        rrd = run_dir / "recording.rrd"
        coverage = read_scalar_series(rrd, "metrics/coverage")
        assert sorted(coverage) == list(range(s["ticks"] + 1))
        assert coverage[s["ticks"]] == pytest.approx(s["coverage"], abs=1e-12)
        rerun = Path(sys.executable).parent / "rerun"
        verify = _run(str(rerun), "rrd", "verify", str(rrd), env=dict(os.environ, HOME=str(tmp_path)))
        assert verify.returncode == 0, verify.stdout + verify.stderr

        # Authentication was on: every robot claimed its id and its credentials from world.
        logs = _compose(project, "logs", "--no-color", "robot", env=env).stdout
        assert logs.count("claimed its id and credentials from world") == robots, logs[-3000:]

        down = _compose(project, "down", "-v", "--remove-orphans", "--timeout", "10", env=env)
        down_done = True
        assert down.returncode == 0, down.stderr
        left = _leftovers(project, env)
        assert left == {"compose ps -a -q": [], "docker ps -a": [], "docker network ls": [],
                        "docker volume ls": []}, left
    finally:
        if not down_done:
            _compose(project, "down", "-v", "--remove-orphans", "--timeout", "10", env=env)
