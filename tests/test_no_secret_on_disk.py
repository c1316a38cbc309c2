"""A persistent-swarm sweep keeps every credential in memory: no file under TMPDIR (or anywhere the sweep
writes) holds a password while it runs, nor after it is ended by SIGTERM or SIGKILL; each process is handed
only its own; SIGTERM ends the sweep with one line and exit 143."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO, alive, children_of, cmdline, wait_until

pytestmark = pytest.mark.e2e

ROBOTS = 2


def _start_sweep(tmp_path: Path, *extra: str) -> subprocess.Popen:
    """A runtime sweep (a persistent swarm) far longer than the test, with a TMPDIR of the test's own."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp), HOME=str(tmp_path))
    return subprocess.Popen([sys.executable, "-m", "experiments.loss_sweep", "--mazes", "2013japan",
                             "--strategies", "dfs", "--losses", "0", "--seeds", "1-500", "--robots", str(ROBOTS),
                             "--max-ticks", "5000", "--fixed-horizon", "--jobs", "1", "--out", str(tmp_path / "sweep"),
                             *extra], cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _world(kids: list[int]) -> int | None:
    return next((k for k in kids if cmdline(k)[1:3] == ["-m", "world"]), None)


def _passwords(world: int) -> set[str]:
    """The run's passwords, read from the users list world holds: its memfd (or, were it given a credentials
    directory, that directory's users.txt): what a file on disk must never contain."""
    texts = []
    args = cmdline(world)
    if "--auth" in args and not args[args.index("--auth") + 1].startswith("fd:"):
        texts.append((Path(args[args.index("--auth") + 1]) / "users.txt").read_text())
    for fd in Path(f"/proc/{world}/fd").iterdir():
        try:
            if os.readlink(fd).startswith("/memfd:mazeswarm-users.txt"):
                texts.append(fd.read_text())
        except OSError:
            continue
    return {line.split(":", 1)[1] for t in texts for line in t.splitlines() if ":" in line}


def _files_holding(roots: list[Path], passwords: set[str]) -> list[str]:
    found = []
    for root in roots:
        for path in root.rglob("*"):
            try:
                if not path.is_file() or path.is_symlink():
                    continue
                data = path.read_bytes()
            except OSError:
                continue
            if any(pw.encode() in data for pw in passwords):
                found.append(str(path))
    return found


def _running(p: subprocess.Popen) -> tuple[list[int], set[str]]:
    """Wait (bounded) for the swarm's processes and world's users list; (their pids, the passwords)."""

    def ready():
        kids = children_of(p.pid)
        world = _world(kids)
        if len(kids) < ROBOTS + 2 or world is None:
            return None
        pw = _passwords(world)
        return (kids, pw) if len(pw) >= ROBOTS + 2 else None

    got = wait_until(ready, 90, interval=0.1)
    assert got, f"the sweep's swarm never came up: {p.poll()=}"
    return got


@pytest.mark.parametrize("sig, extra", [(signal.SIGTERM, ()), (signal.SIGKILL, ()),
                                        (signal.SIGTERM, ("--fresh-processes",))],
                         ids=["SIGTERM", "SIGKILL", "fresh-processes-SIGTERM"])
def test_no_file_holds_a_secret_while_a_persistent_sweep_runs_or_after_it_is_killed(tmp_path, sig, extra):
    p = _start_sweep(tmp_path, *extra)
    try:
        kids, passwords = _running(p)
        roots = [tmp_path / "tmp", tmp_path / "sweep"]
        # While an episode is being played: its metrics.csv is growing.
        assert wait_until(lambda: any((tmp_path / "sweep").rglob("metrics.csv")), 60), "no episode started"
        assert _files_holding(roots, passwords) == []
        assert not any(p.name.startswith("mazeswarm-auth-") for p in (tmp_path / "tmp").iterdir())
        for k in kids:  # a credentials directory would be named on a command line; a descriptor is handed over
            args = cmdline(k)
            assert args[args.index("--auth") + 1].startswith("fd:"), args
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
    outlived = wait_until(lambda: not any(alive(k) for k in kids), 20)
    for k in kids:  # the processes this test started, should any have outlived the sweep
        if alive(k):
            os.kill(k, signal.SIGKILL)
    assert outlived, "the swarm outlived its sweep"
    if sig == signal.SIGTERM:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert p.returncode == 143 and "Traceback" not in err, err
        assert len(lines) == 1 and "terminated (SIGTERM)" in lines[0] and "stopped" in lines[0], err
    else:
        assert p.returncode == -signal.SIGKILL
    assert _files_holding(roots, passwords) == []
    assert not any(p.name.startswith("mazeswarm-auth-") for p in (tmp_path / "tmp").iterdir())


def test_each_process_of_a_persistent_swarm_is_handed_only_its_own_credentials(tmp_path, monkeypatch):
    from swarm.config import resolve_run
    from swarm.launch import swarm as swarm_mod

    handed: dict[str, set[str]] = {}
    real = swarm_mod._spawn

    def spawn(name, args, log_dir, env, control=False, credentials=None):
        handed[name] = set(credentials or {})
        return real(name, args, log_dir, env, control=control, credentials=credentials)

    monkeypatch.setattr(swarm_mod, "_spawn", spawn)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    with swarm_mod.Swarm(ROBOTS, tmp_path / "logs") as swarm:
        summary = swarm.run(resolve_run("2013japan", "dfs", robots=ROBOTS, max_ticks=20), tmp_path / "ep")
    assert summary["ticks"] == 20
    assert handed == {"world": {"world.pw", "users.txt"}, "netem": {"netem.pw", "users.txt"},
                      **{f"robot {k}": {f"robot-{k}.pw"} for k in range(ROBOTS)}}
    assert list(tmp.iterdir()) == []
