"""What a hostile tester broke in the runtime: how a run ends when its launcher is
killed or terminated, and what a run that someone else spoke in says about its results."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from tests.conftest import REPO, alive, children_of, wait_until
from world.rrd import read_scalar_series

pytestmark = pytest.mark.e2e


def _start(tmp_path, *extra: str) -> subprocess.Popen:
    """``python -m swarm.run`` recording a long run, with a private temporary folder."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp), HOME=str(tmp_path))
    return subprocess.Popen([sys.executable, "-m", "swarm.run", "--maze", "2013japan", "--max-ticks", "100000",
                             "--fixed-horizon", "--out", str(tmp_path / "run"), *extra], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _ticking(tmp_path, p: subprocess.Popen) -> list[int]:
    def ready():
        kids = children_of(p.pid)
        m = tmp_path / "run" / "metrics.csv"
        return kids if len(kids) == 6 and m.exists() and len(m.read_text().splitlines()) > 100 else None

    kids = wait_until(ready, 60)
    assert kids, "the run never started ticking"
    return kids


def test_a_killed_launcher_leaves_no_secret_and_a_recording_marked_partial(tmp_path):
    p = _start(tmp_path)
    kids = _ticking(tmp_path, p)
    p.kill()
    p.wait(timeout=10)
    assert wait_until(lambda: not any(alive(k) for k in kids), 15), "children outlived their launcher"
    assert list((tmp_path / "tmp").iterdir()) == []  # no credentials were ever written
    out = tmp_path / "run"
    assert (out / "recording.partial.rrd").stat().st_size > 0 and not (out / "recording.rrd").exists()


def test_a_terminated_launcher_stops_the_run_and_repairs_the_recording(tmp_path):
    p = _start(tmp_path)
    kids = _ticking(tmp_path, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143 and "terminated (SIGTERM)" in err and "Traceback" not in err, err
    assert not any(alive(k) for k in kids)
    assert list((tmp_path / "tmp").iterdir()) == []
    out = tmp_path / "run"
    ticks = read_scalar_series(out / "recording.rrd", "metrics/coverage")
    assert len(ticks) > 100  # the repaired recording reads back


def test_without_authentication_a_forged_flush_makes_the_results_suspect(tmp_path):
    """An outsider (no credentials needed with --no-auth) publishes netem's flush for world's current tick with
    intents of its own: world takes the first flush of a tick, so the forgery can drive the run. Whatever it
    changed, the drops it causes make summary.json say the results are suspect."""
    import threading

    import zenoh

    from swarm import protocol as P
    from swarm.launch import run, spec_of
    from swarm.transport.session import client_config, endpoint, free_port

    run_id, ep = "forge", endpoint("127.0.0.1", free_port())
    # A router of our own carries the run, so the forger can join it like any process.
    router = subprocess.Popen([sys.executable, "-m", "swarm.transport.router", "--listen", ep], cwd=REPO,
                              stderr=subprocess.PIPE, text=True)
    try:
        assert "listening" in router.stderr.readline()
        spec = spec_of(tmp_path / "run", maze="2013japan", strategy="dfs", record=False, run_id=run_id,
                       auth=False, router=ep, timeout=120)
        stop = threading.Event()
        with zenoh.open(client_config(ep)) as s:
            keys = P.Keys(run_id)
            flush = s.declare_publisher(keys.flush, congestion_control=zenoh.CongestionControl.BLOCK)

            def forge(sample):  # every tick world opens, a flush that sends everyone north
                if not stop.is_set():
                    pos = P.decode_pos(sample.payload.to_bytes())
                    flush.put(P.encode_flush(pos.t, {}, {k: 1 for k in pos.cells}, {}, b"", e=pos.e))

            sub = s.declare_subscriber(keys.pos, forge)
            summary = run(spec)
            stop.set()
            sub.undeclare()
    finally:
        router.kill()
        router.wait(timeout=10)
    assert "something outside the run spoke on its keys" in summary["suspect"], summary
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["suspect"] == summary["suspect"]


@pytest.mark.parametrize("accept", [False, True])
def test_a_suspect_run_exits_3_unless_accepted(monkeypatch, capsys, accept, tmp_path):
    from swarm.launch import cli

    fake = {"maze": "m", "maze_id": "m-1", "strategy": "dfs-v1", "robots": 4, "loss": 0.0, "range": 1500.0,
            "seed": 1, "ticks": 9, "end": "coverage", "coverage": 1.0, "reachable": 9, "overlap": 0.0,
            "ticks_to_33": 1, "ticks_to_66": 2, "ticks_to_99": 9, "coverage_at_100": 1.0, "coverage_at_400": 1.0,
            "overlap_at_100": 0.0, "overlap_at_400": 0.0, "wall_s": 0.1, "ticks_per_s": 90.0,
            "suspect": "world dropped 3 stale messages: something outside the run spoke on its keys"}
    monkeypatch.setattr(cli, "run", lambda spec: fake)
    code = cli.main(["--maze", "2013japan", "--out", str(tmp_path / "o"), *(["--accept-suspect"] if accept else [])])
    err = capsys.readouterr().err
    assert code == (0 if accept else 3)
    assert "results are suspect: world dropped 3 stale" in err and len(err.strip().splitlines()) == 1
