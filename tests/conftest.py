"""Shared fixtures: real runs of the multi-process runtime, bounded and cleaned up by pid."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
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
