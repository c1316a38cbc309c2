"""Where episodes run: workers that each own one engine, and the local pools of them.

A worker (a thread, a process, or a thread of a Dask worker) makes its engine on its first episode and reuses
it for every later one (:class:`EngineCache`); :func:`attempt` runs one episode with it and reports an
:class:`Attempt`, which the sweep turns into the episode folder's ``episode.json`` or ``failed.txt``. A pool
hands out attempts: :class:`ThreadPool` for engines whose work happens in child processes (the runtime),
:class:`ProcessPool` for engines that compute in the interpreter (the simulator); ``experiments.cluster`` is
the same over a Dask cluster.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import socket
import tempfile
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing.util import Finalize
from pathlib import Path

from experiments.engines import ENGINES, Engine, EngineSpec, make_engine
from experiments.episodes import Episode
from world.artifacts import disk_error


def one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


@dataclass
class Attempt:
    """What became of one episode on a worker.

    Attributes:
        summary: Its summary.json (None if it failed).
        error: Why it failed, one line (None if it completed).
        episode_s: The whole episode as the worker saw it (start-up, ticks, shutdown), seconds.
        host: Where it ran.
        pid: The worker process that ran it (its engine served every episode that process ran).
        files: Only when run away from the sweep's folder (a cluster worker): the episode folder's files,
            path relative to the folder -> content, for the sweep to write.
        disk: The error is the disk's (full, read-only, ...), not the episode's: the sweep stops.
    """

    summary: dict | None
    error: str | None
    episode_s: float
    host: str
    pid: int = 0
    files: dict[str, bytes] | None = None
    disk: bool = False  # the error was the disk's (world.artifacts.disk_error): every later episode would fail


def attempt(engine: Engine, ep: Episode, out_dir: Path) -> Attempt:
    """Run ``ep`` into ``out_dir`` with ``engine``; a failure is reported, not raised."""
    t0 = time.monotonic()
    summary, error, disk = None, None, None
    try:
        summary = engine.run(ep, Path(out_dir))
        if not ep.summary_matches(summary):
            why = (summary or {}).get("error") or "config differs"
            error = f"summary.json does not match the episode ({why})"
    except Exception as e:  # noqa: BLE001 - any failure of one episode is recorded and the sweep goes on
        disk = disk_error(e, out_dir) or _full_disk(Path(out_dir), e)
        error = disk or one_line(e)
    return Attempt(summary if error is None else None, error, round(time.monotonic() - t0, 3),
                   socket.gethostname(), os.getpid(), disk=disk is not None)


def _full_disk(out_dir: Path, e: BaseException) -> str | None:
    """An episode whose processes failed (their error is a line of text, not an OSError) on a disk with no
    room left: the disk's failure, not the episode's."""
    try:
        full = os.statvfs(out_dir).f_bavail == 0
    except OSError:
        return None
    return f"no space left on device holding {out_dir} ({one_line(e)})" if full else None


def shipped_attempt(engine: Engine, ep: Episode) -> Attempt:
    """:func:`attempt` into a temporary folder whose files come back with the result (for cluster workers,
    which need not share a file system with the sweep)."""
    tmp = Path(tempfile.mkdtemp(prefix="mazeswarm-episode-"))
    try:
        res = attempt(engine, ep, tmp)
        res.files = {str(p.relative_to(tmp)): p.read_bytes() for p in sorted(tmp.rglob("*")) if p.is_file()}
        return res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class EngineCache:
    """One engine per thread and spec, made on first use and kept until :meth:`close_all`."""

    def __init__(self) -> None:
        self._local = threading.local()
        self._all: list[Engine] = []
        self._lock = threading.Lock()

    def get(self, spec: EngineSpec) -> Engine:
        engines = self._local.__dict__.setdefault("engines", {})
        engine = engines.get(spec)
        if engine is None:
            engine = engines[spec] = make_engine(spec)
            with self._lock:
                self._all.append(engine)
        return engine

    def interrupt_all(self) -> None:
        """Interrupt every engine made so far (any thread may call it): their running episodes end now."""
        with self._lock:
            engines = list(self._all)
        for e in engines:
            e.interrupt()

    def close_all(self) -> int:
        """Close every engine made so far (call when none is in use); returns how many."""
        with self._lock:
            engines, self._all = self._all, []
        for e in engines:
            try:
                e.close()
            except Exception:  # noqa: BLE001 - closing the others matters more than one's error
                pass
        self._local = threading.local()
        return len(engines)


#: The engines of this process's worker threads (process pools and cluster workers).
CACHE = EngineCache()


def run_in_worker(spec: EngineSpec, ep: Episode, out_dir: str | None) -> Attempt:
    """The task a worker process or cluster worker runs: this worker's engine for ``spec`` runs ``ep`` into
    ``out_dir`` (None: a temporary folder, shipped back)."""
    engine = CACHE.get(spec)
    if out_dir is None:
        return shipped_attempt(engine, ep)
    return attempt(engine, ep, Path(out_dir))


def close_worker_engines() -> int:
    """Close this process's worker engines (run on each cluster worker at the end of a sweep)."""
    return CACHE.close_all()


def _process_worker_init() -> None:
    # Ctrl-C is the sweep's to handle: it stops scheduling and waits for the running episodes, which must not
    # be cut off (a SIGINT in a pool process would break the pool).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Engines live as long as their process; close them as it exits (multiprocessing runs these finalizers).
    Finalize(CACHE, CACHE.close_all, exitpriority=10)


class Pool:
    """Runs attempts, some at once. ``slots``: how many to keep submitted."""

    slots: int
    where: str  # e.g. "2 jobs"

    def submit(self, ep: Episode, out_dir: Path) -> Future:
        """A future of the episode's :class:`Attempt` (the folder is written by the time it resolves, except
        ``Attempt.files``)."""
        raise NotImplementedError

    def check(self) -> None:
        """Called between completions; raises :class:`PoolFailed` when no episode can run any more."""

    def interrupt(self) -> None:
        """Ctrl-C: stop what can be stopped at once; the futures still running resolve by themselves."""

    def close(self) -> None:
        """Wait for the workers to finish and release them (and their engines)."""


class PoolFailed(RuntimeError):
    """The pool cannot run episodes any more (e.g. the cluster lost its scheduler or every worker)."""


class ThreadPool(Pool):
    """``jobs`` threads, each with its own engine (engines whose work happens in child processes)."""

    def __init__(self, spec: EngineSpec, jobs: int) -> None:
        self.spec, self.slots, self.where = spec, jobs, f"{jobs} job{'s' if jobs != 1 else ''}"
        self.cache = EngineCache()
        self.ex = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="episode")

    def submit(self, ep: Episode, out_dir: Path) -> Future:
        return self.ex.submit(lambda: attempt(self.cache.get(self.spec), ep, out_dir))

    def interrupt(self) -> None:
        # Ctrl-C in a terminal reaches the engines' processes too; SIGTERM reaches only the sweep, which
        # passes it on to them so the running episodes end now rather than at their timeout.
        self.cache.interrupt_all()

    def close(self) -> None:
        self.ex.shutdown(wait=True)
        self.cache.close_all()


class ProcessPool(Pool):
    """``jobs`` worker processes, each with its own engine (engines that compute in the interpreter)."""

    def __init__(self, spec: EngineSpec, jobs: int) -> None:
        self.spec, self.where = spec, f"{jobs} process{'es' if jobs != 1 else ''}"
        self.slots = 2 * jobs  # one running and one waiting per process, so none idles between episodes
        # fork: a worker starts in milliseconds with the modules already imported. The processes start here,
        # before the progress bar or anything else has started a thread that a fork would copy mid-way.
        fork = "fork" in multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if fork else None)
        self.ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_process_worker_init)
        self.ex.submit(int).result()

    def submit(self, ep: Episode, out_dir: Path) -> Future:
        try:
            return self.ex.submit(run_in_worker, self.spec, ep, str(out_dir))
        except BrokenProcessPool as e:
            raise PoolFailed(f"a worker process died: {one_line(e)}") from None

    def close(self) -> None:
        self.ex.shutdown(wait=True, cancel_futures=True)


def local_pool(spec: EngineSpec, jobs: int) -> Pool:
    """The pool that suits the engine on this machine."""
    return ProcessPool(spec, jobs) if ENGINES[spec.name].pool == "processes" else ThreadPool(spec, jobs)


__all__ = ["CACHE", "Attempt", "EngineCache", "Pool", "PoolFailed", "ProcessPool", "ThreadPool", "attempt",
           "close_worker_engines", "local_pool", "one_line", "run_in_worker", "shipped_attempt"]
