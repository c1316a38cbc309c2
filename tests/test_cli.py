"""Every error path of the command line: one line on stderr, exit status 2, no traceback, nothing started."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO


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
    ("swarm.router", [], "--listen"),
])
def test_bad_flags_of_each_process(module, args, needle):
    assert_usage_error(run_cli(module, *args), needle)


def test_world_maze_checker_lists_and_rejects(bad_maze):
    ok = run_cli("world.maze", "--list")
    assert ok.returncode == 0 and "2012japan-ef" in ok.stdout
    assert_usage_error(run_cli("world.maze", str(bad_maze)), f"{bad_maze}:2:3")
