"""Every error path of the command line: one line on stderr, exit status 2, no traceback, nothing started."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.e2e  # every test here starts real processes


def run_cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def assert_usage_error(p: subprocess.CompletedProcess, *needles: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.fixture
def bad_maze(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("+-+-+\n| x |\n+-+-+\n")
    return path


def test_malformed_maze_names_file_line_and_column(bad_maze, tmp_path):
    p = run_cli("swarm.run", "--maze", str(bad_maze), "--out", str(tmp_path / "out"))
    assert_usage_error(p, f"{bad_maze}:2:3")
    assert not (tmp_path / "out").exists()  # nothing was started


@pytest.mark.parametrize("args,needle", [
    (["--maze", "no-such-maze"], "no-such-maze"),
    (["--maze", "2012japan-ef", "--strategy", "telepathy"], "telepathy"),
    (["--maze", "2012japan-ef", "--loss", "1.5"], "--loss"),
    (["--maze", "2012japan-ef", "--loss", "lots"], "--loss"),
    (["--maze", "2012japan-ef", "--range", "-3"], "--range"),
    (["--maze", "2012japan-ef", "--robots", "0"], "--robots"),
    (["--maze", "2012japan-ef", "--robots", "300"], "do not fit"),
    (["--maze", "2012japan-ef", "--max-ticks", "0"], "--max-ticks"),
    (["--maze", "2012japan-ef", "--profile", "ns3"], "--profile"),
    (["--maze", "2012japan-ef", "--bogus"], "--bogus"),
    ([], "--maze"),
])
def test_bad_flags_of_swarm_run(args, needle, tmp_path):
    assert_usage_error(run_cli("swarm.run", *args, "--out", str(tmp_path / "out")), needle)


@pytest.mark.parametrize("module,args,needle", [
    ("world", ["--run-id", "x", "--listen", "tcp/127.0.0.1:1", "--maze", "nope", "--out", "o"], "nope"),
    ("world", ["--run-id", "x", "--maze", "2012japan-ef", "--out", "o"], "--listen"),
    ("world", ["--run-id", "x", "--mode", "client", "--maze", "2012japan-ef", "--out", "o"], "--connect"),
    ("netem", ["--run-id", "x", "--connect", "tcp/127.0.0.1:1", "--loss", "-0.1"], "--loss"),
    ("netem", ["--run-id", "x", "--connect", "not-an-endpoint"], "endpoint"),
    ("swarm.robot", ["--run-id", "x", "--connect", "tcp/127.0.0.1:1", "--id", "0", "--strategy", "nope"], "nope"),
    ("swarm.robot", ["--run-id", "x", "--connect", "tcp/127.0.0.1:1"], "--id"),
    ("swarm.transport.router", [], "--listen"),
    ("swarm.transport.router", ["--listen", "tcp/127.0.0.1:1", "--auth", "keys"], "--robots"),
    ("swarm.transport.access", ["--robots", "2"], "dir"),
    ("swarm.transport.access", ["d", "--robots", "0"], "--robots"),
    ("swarm.robot", ["--run-id", "x", "--connect", "tcp/127.0.0.1:1", "--id", "0", "--lease-ms", "5"],
     "--lease-ms"),
])
def test_bad_flags_of_each_process(module, args, needle):
    assert_usage_error(run_cli(module, *args), needle)


@pytest.fixture
def keys(tmp_path):
    from swarm.transport.access import write_secrets

    return write_secrets(tmp_path / "keys", 2).root


@pytest.mark.parametrize("module,args,needle", [
    ("world", ["--listen", "tcp/127.0.0.1:1", "--maze", "2012japan-ef", "--out", "o", "--robots", "2"], "users.txt"),
    ("netem", ["--listen", "tcp/127.0.0.1:1", "--connect", "tcp/127.0.0.1:2", "--robots", "2"], "netem.pw"),
    ("swarm.robot", ["--connect", "tcp/127.0.0.1:1", "--id", "1"], "robot-1.pw"),
    ("swarm.robot", ["--connect", "tcp/127.0.0.1:1", "--id", "auto"], "claimant.pw"),
    ("swarm.transport.router", ["--listen", "tcp/127.0.0.1:1", "--robots", "2"], "users.txt"),
])
@pytest.mark.parametrize("damage", ["missing", "empty", "not-a-dir"])
def test_bad_credentials_directory(module, args, needle, damage, keys, tmp_path):
    """--auth pointing at a directory without the file this process needs, with an empty password file, or at
    no directory at all: one line naming the file, exit status 2."""
    target = keys / needle
    if damage == "missing":
        target.unlink()
    elif damage == "empty":
        target.write_text("\n")
    where = keys if damage != "not-a-dir" else tmp_path / "nowhere"
    run = [] if module == "swarm.transport.router" else ["--run-id", "x"]
    assert_usage_error(run_cli(module, *run, *args, "--auth", str(where)), "--auth",
                       needle if damage != "not-a-dir" else "not a directory")


@pytest.mark.parametrize("module,args", [
    ("world", ["--listen", "tls/127.0.0.1:1", "--maze", "2012japan-ef", "--out", "o", "--robots", "2"]),
    ("netem", ["--listen", "tls/127.0.0.1:1", "--connect", "tls/127.0.0.1:2", "--robots", "2"]),
    ("swarm.robot", ["--connect", "tls/127.0.0.1:1", "--id", "1"]),
])
def test_tls_endpoints_need_the_runs_certificates(module, args, keys):
    """tls/ endpoints without --auth, or with a credentials directory that has no certificates: one line."""
    assert_usage_error(run_cli(module, "--run-id", "x", *args), "--auth")
    assert_usage_error(run_cli(module, "--run-id", "x", *args, "--auth", str(keys)), "--auth", "--tls")


def test_access_cli_writes_private_credentials(tmp_path):
    p = run_cli("swarm.transport.access", str(tmp_path / "k"), "--robots", "3", "--claimant-dir", str(tmp_path / "r"))
    assert p.returncode == 0, p.stderr
    assert sorted(f.name for f in (tmp_path / "k").iterdir()) == [
        "claimant.pw", "netem.pw", "robot-0.pw", "robot-1.pw", "robot-2.pw", "router.pw", "users.txt", "world.pw"]
    assert [f.name for f in (tmp_path / "r").iterdir()] == ["claimant.pw"]
    assert (tmp_path / "r" / "claimant.pw").read_text() == (tmp_path / "k" / "claimant.pw").read_text()
    for d in ("k", "r"):
        assert (tmp_path / d).stat().st_mode & 0o777 == 0o700
        assert all(f.stat().st_mode & 0o777 == 0o600 for f in (tmp_path / d).iterdir())
    users = dict(line.split(":", 1) for line in (tmp_path / "k" / "users.txt").read_text().splitlines())
    assert users["robot-1"] == (tmp_path / "k" / "robot-1.pw").read_text().strip()


def test_world_maze_checker_lists_and_rejects(bad_maze):
    ok = run_cli("world.maze_cli", "--list")
    assert ok.returncode == 0 and "2012japan-ef" in ok.stdout
    assert_usage_error(run_cli("world.maze_cli", str(bad_maze)), f"{bad_maze}:2:3")
