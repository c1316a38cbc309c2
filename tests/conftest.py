"""Shared fixtures: real runs of the multi-process runtime, bounded and cleaned up by pid."""

from __future__ import annotations

import csv
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from swarm.launch import run, spec_of

REPO = Path(__file__).resolve().parents[1]
#: The shared data beside the checkout (../shared: the paper, the maze collections); MAZESWARM_SHARED names
#: another place (a git worktree's ../shared is not the main checkout's). Tests that need it skip without it.
SHARED = Path(os.environ.get("MAZESWARM_SHARED") or REPO.parent / "shared")


def run_swarm(out: Path, **kw) -> dict:
    """One real multi-process run into ``out``; returns summary.json."""
    kw.setdefault("maze", "2013japan")
    kw.setdefault("strategy", "dfs")
    kw.setdefault("timeout", 120.0)
    return run(spec_of(out, **kw))


def run_auto_id_swarm(out: Path, run_id: str, robots: int = 3, proto: str = "tcp",
                      infra_args: list[str] = (), robot_args: list[str] = ()) -> tuple[list[int], list[str]]:
    """world, netem and ``robots`` robots started with ``--id auto``, each its own process on loopback
    (``proto`` tcp or tls endpoints); waits (bounded) and kills any leftover by pid.
    Returns (exit statuses, stderr texts) in the order world, netem, robots."""
    from swarm.transport.session import endpoint, free_port

    wep, nep = endpoint("127.0.0.1", free_port(), proto), endpoint("127.0.0.1", free_port(), proto)
    run, py = ["--run-id", run_id], [sys.executable, "-m"]
    commands = [["world", *run, "--listen", wep, *infra_args, "--maze", "2012japan-ef", "--robots", str(robots),
                 "--out", str(out), "--no-record"],
                ["netem", *run, "--listen", nep, "--connect", wep, *infra_args, "--robots", str(robots)]]
    commands += [["swarm.robot", *run, "--id", "auto", "--connect", wep, "--connect", nep, *robot_args]] * robots
    procs = [subprocess.Popen([*py, *cmd], cwd=REPO, stderr=subprocess.PIPE, text=True) for cmd in commands]
    try:
        errs = [p.communicate(timeout=120)[1] for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    return [p.returncode for p in procs], errs


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def proc_stats():
    """(pid, fields of /proc/PID/stat after the command name) for every process (Linux)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            yield int(stat.parent.name), stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid``."""
    return [p for p, fields in proc_stats() if int(fields[1]) == pid]


def session_members(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``."""
    return [p for p, fields in proc_stats() if int(fields[3]) == sid and fields[0] != "Z"]


def skip_without_kernels():
    """Skip where this machine has no compiler; a compiler that rejects the kernels' source fails the test."""
    from swarm.robot import kernels

    if kernels.reason and kernels.reason.startswith(kernels.BUILD_FAILED):
        pytest.fail(kernels.reason)
    pytest.skip(f"no compiled kernels here: {kernels.reason}")


@pytest.fixture
def compiled():
    """The compiled kernels on (skipped where this machine cannot build them); on again afterwards."""
    from swarm.robot import kernels

    kernels.set_enabled(True)
    if kernels.load() is None:
        skip_without_kernels()
    yield
    kernels.set_enabled(True)


@pytest.fixture(params=["compiled", "fallback"])
def either(request):
    """The compiled kernels on (skipped where this machine cannot build them), or off; on again afterwards."""
    from swarm.robot import kernels

    kernels.set_enabled(request.param == "compiled")
    if request.param == "compiled" and kernels.load() is None:
        skip_without_kernels()
    yield request.param
    kernels.set_enabled(True)


@pytest.fixture
def reap_sessions():
    """Register the session of a process the test started in a new session (``start_new_session=True``):
    whatever of it is still alive when the test ends, passed or failed, is killed. A failed interrupt test
    must not leave a sweep's workers running into the rest of the suite."""
    sids: list[int] = []
    yield sids.append
    for sid in sids:
        for pid in session_members(sid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_until(pred, timeout: float, interval: float = 0.02):
    """Poll ``pred`` until it returns a truthy value or ``timeout`` passes (then return the last value)."""
    end = time.monotonic() + timeout
    while True:
        v = pred()
        if v or time.monotonic() > end:
            return v
        time.sleep(interval)


@pytest.fixture
def launcher():
    """Start ``python -m swarm.run ...`` as a process; kill it (by pid) if the test leaves it running."""
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-m", "swarm.run", *args], cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=dict(os.environ, HOME=os.environ.get("HOME", "/tmp")))
        procs.append(p)
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            p.wait(timeout=10)


# -- running the suite on several workers (pytest-xdist: ``-n 2 --dist loadgroup``) -------------------------

def sigint_default() -> None:
    """A ``preexec_fn``: the child starts with Ctrl-C's default disposition, as a terminal's foreground job
    does. An ignored SIGINT survives exec, and a process a test worker starts must not depend on what
    the worker's earlier tests (or the libraries they loaded) did to its own disposition."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def pytest_configure(config):
    config.addinivalue_line("markers", "exclusive: asserts on wall-clock timing; while it runs, no other "
                                       "worker runs a test (a lock shared by the workers)")
    _share_bytecode(config)


def _share_bytecode(config) -> None:
    """One bytecode folder for the run, outside the checkout, for the workers and every process the tests
    start (a few thousand robots, worlds, netems and sweeps, each importing the project afresh).

    Where ``PYTHONDONTWRITEBYTECODE`` is set (as on the shared machine), each of them would otherwise compile
    every project module it imports from source: about 0.1 s of CPU per process. The first process to import a
    module writes its bytecode here; the checkout stays free of ``__pycache__``. The workers inherit the
    controller's folder (they start after this hook), and the process that made it removes it."""
    if os.environ.get("PYTEST_XDIST_WORKER") or os.environ.get("PYTHONPYCACHEPREFIX"):
        return
    where = tempfile.mkdtemp(prefix="mazeswarm-test-bytecode-")
    config._bytecode_dir = where
    os.environ["PYTHONPYCACHEPREFIX"] = where
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


def pytest_unconfigure(config):
    where = getattr(config, "_bytecode_dir", None)
    if where:
        shutil.rmtree(where, ignore_errors=True)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Keep each module-scoped fixture's tests on one worker, so the fixture (a sweep, a cluster, a trained
    policy) is built once, not once per worker; and keep the Docker and browser tests on one worker each."""
    for item in items:
        infos = getattr(item, "_fixtureinfo", None)
        defs = infos.name2fixturedefs.values() if infos else ()
        if any(d and d[-1].scope == "module" for d in defs) or item.get_closest_marker("docker") \
                or item.path.name == "test_viewer.py":
            item.add_marker(pytest.mark.xdist_group(item.path.stem))


def _lock_dir(config) -> Path | None:
    """The folder all workers of one run share (the run's base temporary folder); None without workers."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return None
    return config._tmp_path_factory.getbasetemp().parent


@contextmanager
def _flock(path: Path, mode: int):
    with open(path, "a") as f:
        fcntl.flock(f, mode)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """A readers-writer lock across the workers: every test holds ``run.lock`` shared from its setup to its
    teardown; an ``exclusive`` test holds it alone. The writer takes ``gate.lock`` first, which every reader
    passes through (shared, briefly) before it starts, so a waiting writer is not overtaken by new tests."""
    where = _lock_dir(item.config)
    if where is None:
        yield
        return
    gate, run_lock = where / "gate.lock", where / "run.lock"
    if item.get_closest_marker("exclusive"):
        with _flock(gate, fcntl.LOCK_EX), _flock(run_lock, fcntl.LOCK_EX):
            yield
    else:
        with _flock(gate, fcntl.LOCK_SH):
            pass
        with _flock(run_lock, fcntl.LOCK_SH):
            yield
