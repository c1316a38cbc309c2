"""Zenoh plumbing shared by the world, netem and robot processes (the I/O edge; no run logic here)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

import zenoh

from swarm import protocol as P
from swarm.protocol import Keys

BLOCK = zenoh.CongestionControl.BLOCK
#: How often a robot's main thread wakes to check its bounds (SIGTERM, a stuck step, world gone, the idle
#: timeout) while Zenoh's callback thread plays the ticks. Every wake-up costs its process CPU (about 50 us on
#: 2 loaded cores, for the thread switch and the GIL): at 0.05 s that was ~25 us per tick of each of 64
#: robots at 40 ticks/s, 1.6 ms of CPU a tick for the team. Every bound it checks is seconds long.
WATCH_S = 0.25


class Fatal(RuntimeError):
    """A condition that ends the process with a one-line message and exit status 1."""


def log(role: str, msg: str) -> None:
    print(f"[{role}] {msg}", file=sys.stderr, flush=True)


def publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """Lockstep traffic must never be silently dropped under load: BLOCK, not Zenoh's default DROP."""
    return session.declare_publisher(key, congestion_control=BLOCK)


def wait_matching(pubs: Iterable[zenoh.Publisher], deadline: float, what: str,
                  stop: threading.Event | None = None) -> None:
    """Wait (bounded) until every publisher has a matching subscriber.

    A put sent before the remote subscriber's declaration has reached us is lost (the declaration race), so
    no process announces itself before its publishers match.
    """
    pending = list(pubs)
    while pending:
        pending = [p for p in pending if not p.matching_status.matching]
        if not pending:
            return
        if stop is not None and stop.is_set():
            raise Fatal("interrupted while joining")
        if time.monotonic() > deadline:
            raise Fatal(f"timed out waiting for subscribers of {', '.join(str(p.key_expr) for p in pending)} ({what})")
        time.sleep(0.002)


@contextmanager
def open_session(conf: zenoh.Config, role: str,
                 close_may_time_out: Callable[[], str | None] | None = None) -> Iterator[zenoh.Session]:
    """``with zenoh.open(conf) as session``, except for a close that times out after the work is done.

    Closing a session undeclares everything and closes every link, with Zenoh's own bound (10 s): with
    hundreds of links on loaded cores that bound can pass. When the body ended normally and
    ``close_may_time_out()`` returns None (world: every episode's files are complete and checked), such a
    timeout is logged and passes; otherwise it is the process's error (Fatal naming what was incomplete). An
    exception of the body always wins over one of the close, which is only logged then. Any other error of
    the close is raised as it is.
    """
    session = zenoh.open(conf)
    try:
        yield session
    except BaseException:
        try:
            session.close()
        except zenoh.ZError as e:
            log(role, f"closing the Zenoh session after an error also failed: {e}")
        raise
    try:
        session.close()
    except zenoh.ZError as e:
        if "timed out" not in str(e) or close_may_time_out is None:
            raise
        why = close_may_time_out()
        if why is not None:
            raise Fatal(f"closing the Zenoh session timed out ({e}) and the run is not complete: {why}") from None
        log(role, f"closing the Zenoh session timed out ({e}); the run's files were complete and checked "
                  f"before it: ignored")


class Presence:
    """Tracks the liveliness tokens of a run (``alive/<role>[/<id>]``) and calls back on changes."""

    def __init__(self, session: zenoh.Session, keys: Keys,
                 on_change: Callable[[str, int | None, bool], None] | None = None) -> None:
        self.keys = keys
        self.present: set[tuple[str, int | None]] = set()
        self._cond = threading.Condition()
        self._on_change = on_change
        self._sub = session.liveliness().declare_subscriber(keys.alive_all, self._cb, history=True)

    def _cb(self, sample: zenoh.Sample) -> None:
        who = self.keys.parse_alive(str(sample.key_expr))
        if who is None:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._cond:
            if alive:
                self.present.add(who)
            else:
                self.present.discard(who)
            self._cond.notify_all()
        if self._on_change is not None:
            self._on_change(who[0], who[1], alive)

    def wait_for(self, wanted: set[tuple[str, int | None]], deadline: float) -> None:
        with self._cond:
            while not wanted <= self.present:
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = ", ".join(f"{r}{'' if i is None else ' ' + str(i)}" for r, i in sorted(
                        wanted - self.present, key=lambda w: (w[0], -1 if w[1] is None else w[1])))
                    raise Fatal(f"timed out waiting for {missing} to join the run")
                self._cond.wait(min(left, 0.1))

    def undeclare(self) -> None:
        self._sub.undeclare()


#: Set by the launcher for its children (swarm.launch.supervisor._spawn): its pid.
LAUNCHER_PID = "MAZESWARM_LAUNCHER_PID"


def die_with_parent() -> None:
    """Linux: have the kernel SIGKILL this process when its parent (the launcher) dies: no orphans.

    A launcher killed while this process was still starting (before the prctl) would never signal it, so a
    process whose launcher named itself exits here if it was already reparented.
    """
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    launcher = os.environ.get(LAUNCHER_PID, "")
    if launcher.isdigit() and os.getppid() != int(launcher):
        raise SystemExit(f"the launcher (pid {launcher}) ended before this process started")


def install_sigterm() -> threading.Event:
    """SIGTERM/SIGINT set the returned event so a process can close its files before exiting."""
    stop = threading.Event()

    def handler(signum, frame):  # noqa: ARG001
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return stop


class EpisodeEnd:
    """World's ``done`` as netem and every robot take it: the episode ``e`` is over, and without ``more`` the
    process's last episode is (a garbled message is dropped and counted). The subclass holds ``lock``,
    ``dropped``, ``e``, ``over`` and ``finished``."""

    lock: threading.Lock
    dropped: dict[str, int]
    e: int
    over: bool
    finished: threading.Event

    def _on_done(self, sample: zenoh.Sample) -> None:
        try:
            d = P.decode_done(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if d.e == self.e:
                self.over = True
            if not d.more:
                self.finished.set()
