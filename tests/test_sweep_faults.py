"""A sweep whose disk fills up, or whose pool drops episodes, says so in one line and exits non-zero: never a
traceback, never an empty record left behind, never exit 0 with episodes missing from the table.

A full disk is the kernel's own ENOSPC: writes through a symlink to ``/dev/full`` (every system has it), and,
where unprivileged user namespaces allow it, a sweep into a real 300 KiB tmpfs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from concurrent.futures import CancelledError, Future
from pathlib import Path

import pytest

from tests.conftest import REPO

BASE = ["--mazes", "2013japan", "--strategies", "dfs", "--losses", "0"]
GRID = [*BASE, "--engine", "sim"]


def _sweep(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "experiments.loss_sweep", *GRID, *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def _keys(out: Path, *args: str) -> list[str]:
    p = _sweep(*args, "--out", str(out), "--list")
    assert p.returncode == 0, p.stderr
    return [line.split()[1] for line in p.stdout.splitlines()]


def _no_empty_or_temporary_files(out: Path) -> None:
    assert [str(f) for f in out.rglob("failed.txt") if f.stat().st_size == 0] == []
    assert [str(f) for f in out.rglob("*.tmp")] == []


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_a_record_the_disk_refuses_is_one_line_naming_the_file_and_the_error(tmp_path):
    out = tmp_path / "sweep"
    args = ["--seeds", "1-3", "--max-ticks", "100"]
    first = _keys(out, *args)[0]
    d = out / "episodes" / first
    d.mkdir(parents=True)
    # episode.json is written to a temporary name and renamed: that name leads to /dev/full (ENOSPC).
    (d / "episode.json.tmp").symlink_to("/dev/full")
    p = _sweep(*args, "--jobs", "1", "--out", str(out))
    assert p.returncode == 1, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert "Traceback" not in p.stderr and len(lines) == 1, p.stderr
    assert f"cannot write {d / 'episode.json'}: No space left on device" in lines[0], lines[0]
    assert not (d / "episode.json").exists() and not (d / "episode.json.tmp").exists()
    _no_empty_or_temporary_files(out)


def _tmpfs_works() -> bool:
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return False
    try:
        return subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                              capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.mark.e2e
@pytest.mark.skipif(not _tmpfs_works(), reason="no unprivileged user namespace to mount a small tmpfs in")
@pytest.mark.parametrize("engine", ["sim", "runtime"])
def test_a_sweep_into_a_disk_that_fills_up_stops_with_one_line(tmp_path, engine):
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "sweep"
    command = [sys.executable, "-m", "experiments.loss_sweep", *BASE, "--engine", engine, "--jobs", "1",
               "--seeds", "1-8", "--max-ticks", "1000", "--out", str(out)]
    # A private mount namespace: the 300 KiB tmpfs exists for this command alone, and goes with it.
    script = (f"mount -t tmpfs -o size=300k tmpfs {disk} && "
              f"{' '.join(command)}; echo status=$?; ls -lR {disk} > {tmp_path / 'files.txt'}")
    p = subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, capture_output=True, text=True,
                       timeout=300)
    assert "status=1" in p.stdout, (p.stdout[-1000:], p.stderr)
    lines = p.stderr.strip().splitlines()
    assert "Traceback" not in p.stderr and len(lines) == 1, p.stderr
    assert "cannot write " + str(out) in lines[0] and "No space left on device" in lines[0], lines[0]
    listing = (tmp_path / "files.txt").read_text()
    empty_records = [ln for ln in listing.splitlines() if ln.endswith("failed.txt") and " 0 " in ln]
    assert empty_records == [] and ".tmp" not in listing, listing


class _DroppingPool:
    """A pool whose every attempt resolves as cancelled under the sweep, as experiments.cluster's do when the
    cluster loses its scheduler (Dask cancels every task)."""

    slots, where = 2, "a pool that drops everything"

    def submit(self, ep, out_dir):
        f: Future = Future()
        f.set_running_or_notify_cancel()
        f.set_exception(CancelledError())
        return f

    def check(self):
        pass

    def interrupt(self):
        pass

    def close(self):
        pass


def test_episodes_a_pool_dropped_fail_the_sweep_naming_them(tmp_path, monkeypatch, capsys):
    from experiments import loss_sweep, sweep

    monkeypatch.setattr(sweep, "open_pool", lambda args: _DroppingPool())
    status = loss_sweep.main([*GRID, "--seeds", "1-3", "--max-ticks", "50", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert status == 1, err
    last = err.strip().splitlines()[-1]
    assert "3 of 3 episodes not run" in last and "seed1" in last and "seed3" in last, err
