"""Hostile inputs: paths that are not what a command needs, endless or blocking files, radio times
that overflow, CORE scenarios as CORE writes them, teams the machine cannot hold, tcp4me files with marks.

Every bad input is one line on stderr and exit status 2 before anything starts (no output folder, no child
process); every subprocess is bounded by a timeout, so a command that would block on a FIFO fails the test
instead of hanging it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from swarm.run_flags import add_run_flags, config_from_args
from swarm.launch.capacity import CapacityError, Machine, check_team, machine, need
from swarm.paths import (
    MAX_MAZE_BYTES,
    MAX_RADIO_BYTES,
    PathError,
    check_input_dir,
    check_input_file,
    check_output_dir,
    read_bounded,
)
from tests.conftest import REPO
from world.maze import load_maze, read_maze

TIMEOUT = 60  # seconds: every command here must answer within it (a read of a FIFO would block for ever)
ROOT = os.geteuid() == 0


def run_cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=TIMEOUT)


def assert_usage_error(p: subprocess.CompletedProcess, *needles: str) -> str:
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "radio.json"
    os.mkfifo(path)
    return path


@pytest.fixture
def a_file(tmp_path) -> Path:
    path = tmp_path / "a-file"
    path.write_text("not a folder\n")
    return path


# -- the helpers in swarm.flag_types --------------------------------------------------------------------------------

def test_read_bounded_refuses_what_is_not_a_regular_file_without_opening_it(tmp_path, fifo):
    # A FIFO with no writer: opening it for reading would block; the reader must refuse it before (bounded
    # by a thread join, so a regression fails here rather than hanging the suite).
    result: list = []
    worker = threading.Thread(target=lambda: result.append(_error(read_bounded, fifo, 100)), daemon=True)
    worker.start()
    worker.join(10)
    assert not worker.is_alive(), "read_bounded blocked on a FIFO"
    assert result == [f"{fifo}: a FIFO (named pipe), not a regular file"]
    assert _error(read_bounded, "/dev/zero", 100) == "/dev/zero: a character device, not a regular file"
    assert _error(read_bounded, tmp_path, 100) == f"{tmp_path}: a directory, not a regular file"
    assert _error(read_bounded, tmp_path / "nope", 100) == f"{tmp_path / 'nope'}: no such file or directory"


def _error(fn, *args) -> str | None:
    try:
        fn(*args)
    except PathError as e:
        assert "\n" not in str(e)
        return str(e)
    return None


def test_read_bounded_reads_at_most_the_bound(tmp_path):
    f = tmp_path / "f"
    f.write_bytes(b"x" * 100)
    assert read_bounded(f, 100) == b"x" * 100
    assert "larger than the 99 bytes" in _error(read_bounded, f, 99)
    # A file that claims size 0 but yields more (procfs) is cut at the bound, not read to its end.
    assert "larger than the 10 bytes" in _error(read_bounded, "/proc/self/status", 10)
    # A sparse 9 MiB file is refused from its size, before a byte is read.
    big = tmp_path / "big.xml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_RADIO_BYTES + (1 << 20))
    assert "larger than the 8 MiB" in _error(check_input_file, big, MAX_RADIO_BYTES)


def test_output_dir_checks(tmp_path, a_file):
    assert check_output_dir(tmp_path / "new" / "deeper") == str(tmp_path / "new" / "deeper")
    assert not (tmp_path / "new").exists()  # nothing is created by the check
    assert check_output_dir(tmp_path) == str(tmp_path)
    assert _error(check_output_dir, a_file) == f"{a_file}: exists and is a file, not a folder"
    assert _error(check_output_dir, a_file / "out") == \
        f"{a_file / 'out'}: lies under {a_file}, which is a file, not a folder"
    assert "inside /proc, the kernel's process information" in _error(check_output_dir, "/proc/1/x")
    assert "inside /sys" in _error(check_output_dir, "/sys/kernel/mazeswarm")
    assert "character device" in _error(check_output_dir, "/dev/null")
    assert _error(check_input_dir, a_file) == f"{a_file}: not a directory (a file)"


@pytest.mark.skipif(ROOT, reason="root writes into a mode-0555 folder, so it is not read-only for this user")
def test_output_dir_in_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert "cannot write in" in _error(check_output_dir, ro / "out")
    finally:
        ro.chmod(0o755)


# -- --out: an existing file, under a file, in /proc, read-only ----------------------------------------------

@pytest.mark.e2e
@pytest.mark.parametrize("where,needle", [
    ("file", "exists and is a file, not a folder"),
    ("under", "which is a file, not a folder"),
    ("proc", "inside /proc"),
    ("sys", "inside /sys"),
])
def test_bad_out_of_swarm_run_and_world(where, needle, a_file, tmp_path):
    out = {"file": str(a_file), "under": str(a_file / "run"), "proc": "/proc/self/mazeswarm",
           "sys": "/sys/mazeswarm"}[where]
    p = run_cli("swarm.run", "--maze", "2013japan", "--out", out)
    assert_usage_error(p, "--out", needle)
    p = run_cli("world", "--run-id", "x", "--listen", "tcp/127.0.0.1:1", "--maze", "2013japan", "--out", out)
    assert_usage_error(p, "--out", needle)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a-file"]  # nothing made, nothing started


@pytest.mark.e2e
@pytest.mark.skipif(ROOT, reason="root writes into a mode-0555 folder, so it is not read-only for this user")
def test_out_in_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        p = run_cli("swarm.run", "--maze", "2013japan", "--out", str(ro / "run"))
        assert_usage_error(p, "cannot write")
    finally:
        ro.chmod(0o755)


# -- --radio, --config, --maze, --auth: FIFOs, endless devices, folders, oversized files ---------------------

@pytest.mark.e2e
def test_radio_fifo_and_endless_device_are_refused_at_once(fifo):
    netem = ["netem", "--run-id", "x", "--connect", "tcp/127.0.0.1:1"]
    for module in (["swarm.run", "--maze", "2013japan"], netem):
        assert_usage_error(run_cli(*module, "--radio", str(fifo)), "--radio", "FIFO")
        assert_usage_error(run_cli(*module, "--radio", "/dev/zero"), "--radio", "character device")
        assert_usage_error(run_cli(*module, "--radio", str(fifo.parent)), "--radio", "a directory")


@pytest.mark.e2e
def test_config_and_maze_fifo_device_and_oversized(tmp_path, fifo):
    world = ["world", "--run-id", "x", "--listen", "tcp/127.0.0.1:1", "--out", str(tmp_path / "o")]
    assert_usage_error(run_cli(*world, "--config", str(fifo)), "--config", "FIFO")
    assert_usage_error(run_cli(*world, "--config", "/dev/zero"), "--config", "character device")
    assert_usage_error(run_cli("swarm.run", "--maze", str(fifo)), f"{fifo}:0", "FIFO")
    assert_usage_error(run_cli("swarm.run", "--maze", "/dev/zero"), "/dev/zero:0", "character device")
    big = tmp_path / "big.txt"
    with open(big, "wb") as fh:
        fh.truncate(MAX_MAZE_BYTES + 1)
    assert_usage_error(run_cli("swarm.run", "--maze", str(big)), "larger than the 1 MiB")
    assert not (tmp_path / "o").exists()


@pytest.mark.e2e
def test_a_fifo_in_the_credentials_folder_does_not_hang_a_process(tmp_path):
    from swarm.transport.access import write_secrets

    keys = write_secrets(tmp_path / "keys", 2).root
    (keys / "robot-1.pw").unlink()
    os.mkfifo(keys / "robot-1.pw")
    p = run_cli("swarm.robot", "--run-id", "x", "--connect", "tcp/127.0.0.1:1", "--id", "1",
                "--auth", str(keys))
    assert_usage_error(p, "--auth", "robot-1.pw", "FIFO")


# -- CORE scenarios as CORE writes them ----------------------------------------------------------------------

def _cfg(*args: str):
    from swarm.flag_types import Parser

    p = Parser(prog="t")
    add_run_flags(p)
    return config_from_args(p.parse_args(["--maze", "2013japan", *args]))


def test_core_wlan_without_mobility_block_is_accepted_with_cores_defaults(tmp_path):
    f = tmp_path / "wlan.xml"
    f.write_text("<?xml version='1.0' encoding='UTF-8'?>\n<scenario name='/tmp/s.xml'><networks>"
                 "<network id='1' name='wlan1' icon='' canvas='1' model='basic_range' type='WIRELESS_LAN'>"
                 "<position x='100.0' y='100.0'/></network></networks></scenario>\n")
    cfg = _cfg("--radio", str(f))
    assert (cfg.radio.range_px, cfg.radio.delay_us, cfg.radio.bandwidth_bps, cfg.radio.loss) == \
        (275.0, 5000.0, 54e6, 0.0)


def test_core_9_wireless_node_is_accepted_as_the_wireless_model(tmp_path):
    f = tmp_path / "wireless.xml"
    f.write_text("<?xml version='1.0' encoding='UTF-8'?>\n<scenario><networks>"
                 "<network id='4' name='n4' type='WIRELESS'><wireless>"
                 "<configuration name='movement' value='1'/><configuration name='max-range' value='600.0'/>"
                 "<configuration name='loss' value='2.0'/></wireless></network></networks></scenario>\n")
    cfg = _cfg("--radio", str(f))
    r = cfg.radio
    assert (r.loss_model, r.range_px, r.loss_range_px, r.loss, r.loss_factor, r.delay_us) == \
        ("wireless", 600.0, 300.0, 0.02, 1.0, 5000.0)
    assert _cfg("--radio", str(f), "--loss-model", "range").radio.loss_model == "range"  # a flag still wins


# -- radio times ---------------------------------------------------------------------------------------------

@pytest.mark.e2e
@pytest.mark.parametrize("text,needle", [
    ('{"delay_us": 1e12}', "delay must be between 0 and 86400000000 us (one day)"),
    ('{"delay_us": 1e300}', "delay must be between"),
    ('{"jitter_us": 1e15}', "jitter must be between"),
])
def test_endless_radio_delays_are_refused(tmp_path, text, needle):
    f = tmp_path / "slow.json"
    f.write_text(text)
    p = run_cli("swarm.run", "--maze", "2013japan", "--radio", str(f), "--out", str(tmp_path / "o"))
    assert_usage_error(p, "slow.json", needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.e2e
@pytest.mark.parametrize("tick", ["0", "0.01", "1e12", "nan"])
def test_tick_ms_is_bounded(tick, tmp_path):
    p = run_cli("swarm.run", "--maze", "2013japan", "--tick-ms", tick, "--out", str(tmp_path / "o"))
    assert_usage_error(p, "--tick-ms")


# -- the team against the machine ----------------------------------------------------------------------------

GIB = 1 << 30


def test_capacity_rule():
    two_cores = Machine(cpus=2, mem_available=24 * GIB, nproc_limit=96352)
    check_team(4, where=two_cores)
    check_team(126, where=two_cores)  # 128 processes: 64 per CPU
    with pytest.raises(CapacityError, match="256 processes on 2 CPUs"):
        check_team(126, concurrent=2, where=two_cores)  # a sweep running 2 episodes at once
    with pytest.raises(CapacityError) as e:
        check_team(1024, where=two_cores)
    msg = str(e.value)
    assert "1026 processes on 2 CPUs (at most 128, 64 per CPU)" in msg and "--oversubscribe" in msg
    assert "~96.1 GiB of memory" not in msg and "of memory but 24.0 GiB is available" in msg
    assert need(1024) == (1026, 1024 * (32 << 20) + 2 * (64 << 20) + 64 * 1024 ** 2)
    with pytest.raises(CapacityError, match="process limit"):
        check_team(10, where=Machine(cpus=64, mem_available=None, nproc_limit=8))
    check_team(10**4, where=Machine(cpus=None, mem_available=None, nproc_limit=None))  # nothing known


def test_machine_reads_this_machine():
    m = machine()
    assert m.cpus == os.cpu_count()
    with open("/proc/meminfo") as f:
        available = next(int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable:"))
    assert abs(m.mem_available - available) < GIB  # read a moment apart


def _open_maze(size: int) -> str:
    border, cells, posts = "+" + "-+" * size, "|" + " " * (2 * size - 1) + "|", "+" + " +" * size
    return "\n".join([border] + [cells, posts] * (size - 1) + [cells, border]) + "\n"


@pytest.mark.e2e
def test_a_team_the_machine_cannot_hold_is_refused_before_anything_starts(tmp_path):
    try:
        check_team(1024)
    except CapacityError:
        pass
    else:
        pytest.skip("this machine can hold 1024 robots: the run would start")
    maze = tmp_path / "open32.txt"
    maze.write_text(_open_maze(32))
    out = tmp_path / "o"
    assert_usage_error(run_cli("swarm.run", "--maze", str(maze), "--robots", "1024", "--out", str(out)),
                       "1024 robots need 1026 processes", "--oversubscribe")
    # --oversubscribe skips the check: the next check (an --out that is a file) is what stops it now.
    out.write_text("")
    assert_usage_error(run_cli("swarm.run", "--maze", str(maze), "--robots", "1024", "--out", str(out),
                               "--oversubscribe"), "--out", "exists and is a file")


# -- tcp4me files with marks ---------------------------------------------------------------------------------

@pytest.mark.e2e
@pytest.mark.parametrize("name", ["2012japan-ef", "2013apec", "95japx"])
@pytest.mark.parametrize("centre", [" ", "G", "A"])
def test_tcp4me_goal_centre_and_start_marks_read_as_the_plain_maze(tmp_path, name, centre):
    """Shaped like 00japan (blank goal-centre post), 94japan ('G'), 82us/83us/86/museum ('A', start cell
    drawn '|||'): the same walls as the plain file."""
    lines = (REPO / "world" / "mazes" / f"{name}.txt").read_text().splitlines()
    assert lines[16][16] == "+" and lines[31][:3] == "| |"
    lines[16] = lines[16][:16] + centre + lines[16][17:]
    lines[31] = "|||" + lines[31][3:]
    f = tmp_path / f"{name}-marked.txt"
    f.write_text("\r\n".join(lines) + "\r\n")  # and CRLF, as some collections ship
    assert np.array_equal(read_maze(f).walls, load_maze(name).walls)
    p = run_cli("world.maze_cli", str(f))
    assert p.returncode == 0 and p.stdout.split("\t")[1] == "16x16", p.stderr


def test_a_serve_order_whose_out_is_a_file_ends_the_swarm_with_one_line(a_file):
    import json

    from swarm.config import resolve_run
    from swarm.transport.runtime import Fatal
    from world.__main__ import episodes_from

    order = json.dumps({"config": resolve_run("2013japan").to_json(), "out": str(a_file)})
    with pytest.raises(Fatal, match="stdin line 1: .*exists and is a file, not a folder"):
        list(episodes_from([order]))
