"""A Dask cluster that fails a sweep: a scheduler killed mid-sweep, and an address where something other than a
Dask scheduler listens. The sweep says so in one line and exits non-zero; it never ends as if it had run
everything, and never hangs. Every process is started here on 127.0.0.1 and ended by pid."""

from __future__ import annotations

import http.server
import subprocess
import sys
import threading
import time

import pytest

from experiments.cluster import CONNECT_TIMEOUT
from tests.conftest import REPO, wait_until
from tests.test_cluster import DASK, free_port, stop

pytest.importorskip("distributed", reason="the [cluster] extra is not installed: pip install -e '.[cluster]'")
pytestmark = pytest.mark.e2e


def _sweep(*args: str) -> list[str]:
    return [sys.executable, "-m", "experiments.loss_sweep", "--mazes", "2013japan", "--strategies", "dfs",
            "--losses", "0", "--engine", "sim", *args]


def test_a_scheduler_killed_mid_sweep_fails_the_sweep_naming_the_episodes_not_run(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = [open(tmp_path / f"{n}.log", "wb") for n in ("scheduler", "worker")]
    scheduler = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], cwd=REPO, stdout=logs[0], stderr=subprocess.STDOUT)
    worker = subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                               "--host", "127.0.0.1", "--death-timeout", "20"], cwd=REPO, stdout=logs[1],
                              stderr=subprocess.STDOUT)
    for f in logs:
        f.close()
    from distributed import Client

    # The sweep must meet a scheduler with its worker (it refuses one it cannot reach: another test).
    try:
        with Client(address, timeout=60) as c:
            c.wait_for_workers(1, timeout=120)
    except BaseException:
        stop([worker, scheduler])
        raise
    out = tmp_path / "sweep"
    # 12 episodes of a fixed 3000-tick horizon on one worker thread: far longer than the kill takes.
    proc = subprocess.Popen(_sweep("--seeds", "1-12", "--max-ticks", "3000", "--fixed-horizon", "--scheduler",
                                   address, "--out", str(out)), cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert wait_until(lambda: any(out.glob("episodes/*/episode.json")) or proc.poll() is not None, 180), \
            "no episode finished"
        assert proc.poll() is None, proc.communicate()
        scheduler.kill()
        scheduler.wait(timeout=10)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=180)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        stop([worker, scheduler])
    done = len(list(out.glob("episodes/*/episode.json")))
    assert proc.returncode == 1, (proc.returncode, err)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("episode ")]
    assert "Traceback" not in err, err
    assert len(lines) == 1 and f"{12 - done} of 12 episodes not run" in lines[0], err
    assert "loss-2013japan" in lines[0] or "2013japan" in lines[0], err  # names them
    assert took < 150


def test_a_scheduler_address_where_an_http_server_listens_fails_within_the_connect_timeout(tmp_path):
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        t0 = time.monotonic()
        p = subprocess.run(_sweep("--scheduler", f"tcp://127.0.0.1:{server.server_address[1]}", "--out",
                                  str(tmp_path / "out")), cwd=REPO, capture_output=True, text=True, timeout=120)
        took = time.monotonic() - t0
    finally:
        server.shutdown()
        server.server_close()
    assert p.returncode == 1, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "not a Dask scheduler" in lines[0] and "Traceback" not in p.stderr, p.stderr
    assert f"within {CONNECT_TIMEOUT:g} s" in lines[0]
    assert took < CONNECT_TIMEOUT + 30  # the interpreter's start and imports on a loaded machine


_LOG_A_LOST_SCHEDULER = """
import sys, distributed, logging  # distributed installs its own stderr handler on import
from experiments.cluster import quiet_client_logs
if sys.argv[1] == "quiet":
    quiet_client_logs()
try:
    raise distributed.comm.core.CommClosedError()
except Exception:
    # What distributed.batched logs when its scheduler dies mid-send (the CI failure of 2026-12-21).
    logging.getLogger("distributed.batched").info("Batched Comm Closed", exc_info=True)
    logging.getLogger("distributed.core").error("Exception while handling op", exc_info=True)
"""


@pytest.mark.parametrize("mode", ["quiet", "loud"])
def test_the_sweeps_client_keeps_distributeds_lost_scheduler_tracebacks_off_stderr(mode):
    p = subprocess.run([sys.executable, "-c", _LOG_A_LOST_SCHEDULER, mode], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    if mode == "quiet":
        assert p.stderr == "", p.stderr
    else:  # the control: without it, both tracebacks reach stderr
        assert p.stderr.count("Traceback") == 2, p.stderr
