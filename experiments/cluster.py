"""Running a sweep's episodes on a Dask distributed cluster (``--scheduler tcp://HOST:PORT``).

Start a scheduler on one host and workers on every host (each needs ``pip install 'mazeswarm[cluster]'``, the
same version as the sweep's)::

    dask scheduler --host 0.0.0.0 --port 8786
    dask worker tcp://HOST:8786 --nworkers 2 --nthreads 1     # on each host: one process per core

Each worker thread makes its engine (``--engine``) on its first episode and reuses it (experiments.workers),
runs an episode into a temporary folder and sends the folder's files back with the result; the sweep writes
them into its own ``--out``, so workers need no shared file system, and resume, progress, Ctrl-C and the table
are those of a local run. Mazes and strategy files given by path must exist at the same path on the workers
(their content is checked against the maze's hash).

Dask is an optional extra, imported only here and only when ``--scheduler`` is given.
"""

from __future__ import annotations

import logging
import time
import uuid
from concurrent.futures import CancelledError, Future, InvalidStateError
from pathlib import Path

from experiments.engines import EngineSpec
from experiments.episodes import Episode
from experiments.workers import Pool, PoolFailed, close_worker_engines, one_line, run_in_worker

CONNECT_TIMEOUT = 10.0   # reaching the scheduler
WORKER_TIMEOUT = 60.0    # the cluster without any worker, at the start or later
CHECK_EVERY = 2.0        # how often the sweep asks the scheduler how many workers it has


def _resolve(f: Future, result=None, error: BaseException | None = None) -> None:
    """Resolve ``f`` once (a Dask callback and an interrupt may race)."""
    try:
        if error is not None:
            f.set_exception(error)
        else:
            f.set_result(result)
    except InvalidStateError:
        pass


class ClusterUnavailable(RuntimeError):
    """Dask is not installed, or the scheduler cannot be reached; ``str(e)`` is one line."""


def _client_class():
    try:
        from distributed import Client
    except ImportError:
        raise ClusterUnavailable("--scheduler needs Dask distributed: "
                                 "pip install 'mazeswarm[cluster]'") from None
    return Client


def require_dask() -> None:
    """Raises ClusterUnavailable if Dask distributed cannot be imported."""
    _client_class()


def greet(address: str, timeout: float) -> None:
    """Check (bounded by ``timeout``) that a Dask scheduler answers at a ``tcp://`` address.

    Dask's client waits for the scheduler's handshake without a bound of its own: something else listening
    on the port (an HTTP server, which waits for a request) hangs it for ever. A Dask server sends its
    handshake first, as soon as it accepts, so a listener that sends nothing within the timeout is not one.
    ``tls://`` addresses are left to the client (their handshake is TLS's, and a wrong server fails it).

    Raises:
        ClusterUnavailable: Nothing accepts at the address, or what accepts is silent or closes at once.
    """
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return
    where = f"the Dask scheduler at {address}"
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=timeout) as s:
            s.settimeout(max(0.05, deadline - time.monotonic()))
            first = s.recv(8)
    except socket.timeout:
        raise ClusterUnavailable(f"cannot reach {where} within {timeout:g} s: something accepts the connection "
                                 f"but sends no Dask handshake (not a Dask scheduler?)") from None
    except OSError as e:
        raise ClusterUnavailable(f"cannot reach {where} within {timeout:g} s: {one_line(e)}") from None
    if not first or first.startswith(b"HTTP"):
        raise ClusterUnavailable(f"cannot reach {where}: what listens there is not a Dask scheduler (it "
                                 f"{'closed the connection' if not first else 'answered in HTTP'})")


def quiet_client_logs() -> None:
    """The client logs its failed reconnects as errors on stderr, and its batched comm logs a lost scheduler with
    a traceback (at INFO, through the "distributed" logger); the sweep says either in its own one line."""
    for name in ("distributed", "distributed.client"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


class ClusterPool(Pool):
    """Episodes as tasks of a Dask cluster; twice as many submitted as the cluster has worker threads."""

    def __init__(self, address: str, spec: EngineSpec, connect_timeout: float = CONNECT_TIMEOUT,
                 worker_timeout: float = WORKER_TIMEOUT) -> None:
        Client = _client_class()
        self.spec, self.address, self.worker_timeout = spec, address, worker_timeout
        greet(address, connect_timeout)
        quiet_client_logs()
        try:
            self.client = Client(address, timeout=connect_timeout, set_as_default=False)
        except Exception as e:  # noqa: BLE001 - OSError, TimeoutError, a wrong protocol: all "cannot reach"
            raise ClusterUnavailable(f"cannot reach the Dask scheduler at {address} within "
                                     f"{connect_timeout:g} s: {one_line(e)}") from None
        try:
            self.client.wait_for_workers(1, timeout=worker_timeout)
        except Exception:  # noqa: BLE001 - dask's TimeoutError
            self.client.close(timeout=5)
            raise ClusterUnavailable(f"the Dask scheduler at {address} has no workers after "
                                     f"{worker_timeout:g} s (start some: dask worker {address})") from None
        self.futures: dict[Future, object] = {}
        self.threads = self._threads()
        self.last_check, self.workerless_since = time.monotonic(), None
        self.run_tag = uuid.uuid4().hex[:8]

    def _threads(self) -> int:
        info = self.client.scheduler_info(n_workers=0)
        return int(info.get("total_threads", 0) or 0)

    @property
    def slots(self) -> int:
        return max(1, 2 * self.threads)

    @property
    def where(self) -> str:
        return f"{self.threads} worker thread{'s' if self.threads != 1 else ''} of {self.address}"

    def submit(self, ep: Episode, out_dir: Path) -> Future:
        try:
            task = self.client.submit(run_in_worker, self.spec, ep, None, pure=False, retries=0,
                                      key=f"episode-{self.run_tag}-{ep.key}")
        except Exception as e:  # noqa: BLE001 - a closed client: the cluster is gone
            raise PoolFailed(f"cannot submit to {self.address}: {one_line(e)}") from None
        mine: Future = Future()
        mine.set_running_or_notify_cancel()
        self.futures[mine] = task

        def done(t) -> None:
            try:
                _resolve(mine, result=t.result())
            except BaseException as e:  # noqa: BLE001 - cancelled, or e.g. KilledWorker (recorded as failed)
                _resolve(mine, error=e)
            self.futures.pop(mine, None)

        task.add_done_callback(done)
        return mine

    def check(self) -> None:
        now = time.monotonic()
        if now - self.last_check < CHECK_EVERY:
            return
        self.last_check = now
        if self.client.status in ("closing", "closed"):  # the client gave up reconnecting: nothing will run
            raise PoolFailed(f"the cluster at {self.address} lost its scheduler")
        if self.client.status == "running":
            self.threads = self._threads()
        lost = self.client.status != "running" or self.threads == 0
        if not lost:
            self.workerless_since = None
        elif self.workerless_since is None:
            self.workerless_since = now
        elif now - self.workerless_since > self.worker_timeout:
            what = "the scheduler" if self.client.status != "running" else "every worker"
            raise PoolFailed(f"the cluster at {self.address} lost {what} for more than "
                             f"{self.worker_timeout:g} s")

    def interrupt(self) -> None:
        # Tasks already running on a worker finish there (their processes are bounded by the episode timeout),
        # but their results are dropped: the rerun runs those episodes again.
        tasks = list(self.futures.values())
        if tasks:
            try:
                self.client.cancel(tasks)
            except Exception:  # noqa: BLE001 - a lost scheduler: give up on them here
                for f in list(self.futures):
                    _resolve(f, error=CancelledError())

    def close(self) -> None:
        self.interrupt()
        try:
            if self.client.status == "running":
                self.client.run(close_worker_engines, on_error="ignore")
        finally:
            self.client.close(timeout=10)
