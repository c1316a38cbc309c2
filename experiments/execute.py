"""Scheduling a sweep's episodes over a pool of engines, with progress, a clean Ctrl-C and failure records.

:func:`execute` keeps the pool's slots filled one episode at a time, so an interrupt stops scheduling at once.
Each finished attempt is *settled* here, on the sweep's side: its files are written if they were shipped from
a cluster worker, then ``episode.json`` (the engine, host and timing: the episode is finished) or
``failed.txt`` (the reason: the next run retries it).
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from experiments.episodes import EPISODE_JSON, FAILED_TXT, RUN_FILES, Episode, episode_dir, write_json
from experiments.workers import Attempt, Pool, one_line
from world.artifacts import disk_error, write_file


class Terminated(KeyboardInterrupt):
    """The sweep got SIGTERM: stopped as Ctrl-C stops it (a KeyboardInterrupt, so every path that ends a
    sweep cleanly on Ctrl-C ends it on SIGTERM too), and told apart in what it prints and its exit status."""


class DiskFailed(RuntimeError):
    """The sweep cannot write (its disk is full, read-only, ...): ``str(e)`` names the file and the error.
    Raised out of :func:`execute` after the running episodes are stopped."""


@dataclass
class Outcome:
    ran: int = 0
    skipped: int = 0
    failed: list[tuple[str, str]] = field(default_factory=list)  # (episode key, one-line reason)
    interrupted: bool = False
    terminated: bool = False  # the interrupt was SIGTERM
    wall_s: float = 0.0


def fmt_duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class Progress:
    """A tqdm bar (episodes done, rate, ETA) on a terminal; elsewhere (CI, cluster logs) a plain line on
    stdout every 5% of the episodes, so logs stay readable and stderr keeps only errors."""

    def __init__(self, total: int, desc: str, enabled: bool = True) -> None:
        self.total, self.desc, self.enabled = total, desc, enabled
        self.n, self.t0, self.next_line = 0, time.monotonic(), 0
        self.tty = sys.stderr.isatty()
        self.bar = None
        if enabled and self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="ep", file=sys.stderr, dynamic_ncols=True,
                            smoothing=0.1)

    def update(self, k: int, failed: int) -> None:
        self.n += k
        if self.bar is not None:
            self.bar.update(k)
            if failed:
                self.bar.set_postfix_str(f"failed {failed}")
        elif self.enabled and k and (self.n >= self.next_line or self.n == self.total):
            self.next_line = self.n + max(1, self.total // 20)
            dt = time.monotonic() - self.t0
            rate = self.n / dt if dt > 0 else 0.0
            eta = (self.total - self.n) / rate if rate > 0 else 0.0
            try:
                print(f"{self.desc}: {self.n}/{self.total} episodes, {60 * rate:.1f}/min, elapsed "
                      f"{fmt_duration(dt)}, ETA {fmt_duration(eta)}"
                      + (f", {failed} failed" if failed else ""),
                      flush=True)
            except OSError:  # stdout closed (e.g. piped into head): keep running, stop printing progress
                self.enabled = False

    def write(self, line: str, file=sys.stderr) -> None:
        if self.bar is not None:
            self.bar.write(line, file=file)
        else:
            print(line, file=file, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def prepare(out: Path, ep: Episode) -> Path:
    """The episode's folder, without the records of an earlier attempt."""
    d = episode_dir(out, ep)
    d.mkdir(parents=True, exist_ok=True)
    (d / FAILED_TXT).unlink(missing_ok=True)
    (d / EPISODE_JSON).unlink(missing_ok=True)
    return d


def settle(out: Path, ep: Episode, res: Attempt, engine: str) -> None:
    """Write what an attempt left: shipped files, then ``episode.json`` or ``failed.txt``."""
    d = episode_dir(out, ep)
    if res.files is not None:
        for stale in RUN_FILES:
            (d / stale).unlink(missing_ok=True)
        for rel, data in res.files.items():
            path = (d / rel).resolve()
            if d.resolve() not in path.parents:  # a file name from a worker must stay inside the folder
                continue
            path.parent.mkdir(parents=True, exist_ok=True)
            write_file(path, data)
    if res.error is not None:
        write_file(d / FAILED_TXT, (res.error + "\n").encode())  # whole or not at all: never an empty record
        return
    write_json(d / EPISODE_JSON, {"episode": ep.key, "engine": engine, "host": res.host, "pid": res.pid,
                                  "episode_s": res.episode_s, "run_id": (res.summary or {}).get("run_id"),
                                  "config": ep.config.to_json()})


def execute(out: Path, todo: list[Episode], pool: Pool, engine: str, desc: str,
            progress: bool = True) -> Outcome:
    """Run ``todo`` on ``pool``, its slots kept full, with a progress bar and a clean stop on Ctrl-C.

    On Ctrl-C scheduling stops at once; the episodes already running are waited for (in a terminal Ctrl-C
    also reaches the runtime's processes, which end within a second; a cluster's are cancelled), and what they
    leave is settled. A second Ctrl-C does not abandon them.

    Raises:
        PoolFailed: The pool cannot run episodes any more (after settling what finished).
    """
    res = Outcome()
    t0 = time.monotonic()
    pending = iter(todo)
    running: dict[Future, Episode] = {}
    stopping = False
    bar = Progress(len(todo), desc, enabled=progress and bool(todo))

    def collect(done: Iterable[Future]) -> None:
        for f in done:
            ep = running.pop(f)
            try:
                a = f.result()
            except CancelledError:
                if stopping:
                    continue
                # Not by us: the pool dropped it (a cluster that lost its scheduler cancels every task).
                a = Attempt(None, "cancelled by the pool before it finished (a lost Dask scheduler?)", 0.0, "?")
            except Exception as e:  # noqa: BLE001 - the pool lost the attempt (a dead worker process)
                a = Attempt(None, f"the worker running it failed: {one_line(e)}", 0.0, "?")
            try:
                settle(out, ep, a, engine)
            except OSError as e:
                if disk_error(e) is None:
                    raise
                raise DiskFailed(disk_error(e)) from None
            if a.disk:  # a full disk fails every later episode too: stop here, saying so once
                raise DiskFailed(a.error)
            if a.error is None:
                res.ran += 1
            elif not stopping:
                res.failed.append((ep.key, a.error))
                bar.write(f"episode {ep.key} failed: {a.error}", file=sys.stderr)
            bar.update(1 if a.error is None else 0, len(res.failed))

    try:
        try:
            while True:
                while len(running) < pool.slots and not stopping:
                    ep = next(pending, None)
                    if ep is None:
                        break
                    running[pool.submit(ep, prepare(out, ep))] = ep
                if not running:
                    break
                done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
                collect(done)
                pool.check()
        except DiskFailed:
            stopping = True
            pool.interrupt()  # the running episodes cannot be written either
            raise
        except KeyboardInterrupt as e:
            stopping = res.interrupted = True
            res.terminated = isinstance(e, Terminated)
            pool.interrupt()
            while running:  # bounded: each engine bounds its episode, a cancelled future resolves at once
                try:
                    done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
                    collect(done)
                except KeyboardInterrupt:
                    continue
    finally:
        bar.close()
        res.wall_s = time.monotonic() - t0
    return res
