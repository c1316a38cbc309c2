"""The netem process: carries every robot-to-robot message and applies the emulated radio.

A thin Zenoh shell around :class:`netem.core.Radio`. Its radio, seed, team size and clock arrive with world's
tick-0 ``pos`` (the run's configuration, swarm.config); until then netem only answers ``netem/hello`` with the
radio settings it was given by hand. For tick t it needs world's ``pos`` (who is live and where) and the ``out/K`` message of every live robot (its radio batch and its intent); then it decides every
delivery and publishes ``flush`` t to world, carrying the intents untouched and, per robot, the opaque blob of
deliveries due at t + 1, which world copies unopened into that robot's next observation (swarm.protocol).
netem never reads or alters a payload.
"""

from __future__ import annotations

import argparse
import threading
import time
from contextlib import nullcontext

import numpy as np
import zenoh

from netem.core import Radio, RadioProfile
from swarm import protocol as P
from swarm import seeding
from swarm.protocol import MAX_TEAM
from swarm.transport import probe
from swarm.transport.runtime import (
    EpisodeEnd,
    Fatal,
    Presence,
    install_sigterm,
    log,
    open_session,
    publisher,
    wait_matching,
)

ROLE = "netem"


class NetemLoop(EpisodeEnd):
    """netem's state machine, driven from Zenoh callbacks under one lock. It lives as long as the process and
    plays episode after episode (a persistent swarm): each tick-0 ``pos`` of a newer episode carries that
    episode's setup and starts it afresh (new radio, counters, tick 0)."""

    def __init__(self, session: zenoh.Session, keys: P.Keys, given: dict, robots: int | None = None,
                 robot_session: zenoh.Session | None = None) -> None:
        """``given``: the radio settings netem was given by hand (for ``netem/hello``); ``robots``: its
        ``--robots``, if any (the team the access list admits), checked against the run's."""
        self.keys, self.given, self.expected_robots = keys, given, robots
        self.n = robots or MAX_TEAM  # until the first setup: an upper bound for batches arriving early
        self.lock = threading.Lock()
        self.e = -1  # the episode being played (-1: none yet)
        self.over = False  # the current episode's 'done' arrived
        self.radio: Radio | None = None  # built from the episode's setup
        self.realtime = False
        self.error: str | None = None
        self.t = 0  # the tick whose batches we are collecting
        self.cells: dict[int, tuple[int, int]] | None = None
        self.batches: dict[int, list[tuple[int, bytes]]] = {}
        self.intents: dict[int, int] = {}
        self.early: dict[int, tuple[list[tuple[int, bytes]], int]] = {}  # next episode's tick-0 batches
        self.gone: set[int] = set()
        self.dropped = {"bad": 0, "stale": 0, "impostor": 0}  # over the process's life
        self.dropped_at_start = dict(self.dropped)
        self.missed = 0  # real-time clock: live robots whose batch missed a tick's deadline, this episode
        self.finished = threading.Event()  # no more episodes: the process exits
        self.pub_flush = publisher(session, keys.flush)
        self.probe = probe.from_env(ROLE)  # benchmarks: this process's CPU over a window of ticks
        # Robots' batches arrive on the robot-facing session when netem has one (--auth; netem.__main__).
        self.subs = [(robot_session or session).declare_subscriber(keys.out_all, self._on_batch),
                     session.declare_subscriber(keys.pos, self._on_pos),
                     session.declare_subscriber(keys.done, self._on_done),
                     session.declare_subscriber(keys.cut, self._on_cut)]
        self.queryables = [session.declare_queryable(keys.netem_stats, self._on_stats),
                           session.declare_queryable(keys.netem_hello, self._on_hello)]

    def _on_hello(self, query: zenoh.Query) -> None:
        query.reply(self.keys.netem_hello, P.encode_hello(self.given, self.expected_robots))

    def _setup(self, setup: P.NetemSetup, e: int) -> None:
        """Start episode ``e`` with its part of the run's configuration (under the lock)."""
        if self.expected_robots is not None and setup.robots != self.expected_robots:
            raise ValueError(f"netem was started for {self.expected_robots} robots (--robots), the run has "
                             f"{setup.robots}")
        profile = RadioProfile(**setup.radio)
        walls = None
        if setup.walls is not None and setup.size is not None:
            w, h = setup.size
            walls = np.frombuffer(setup.walls, dtype=np.uint8).reshape(h, w)
        self.radio = Radio(setup.robots, profile, seeding.stream(setup.seed, seeding.NETEM), walls,
                           setup.ranges)
        self.e, self.over, self.t, self.cells = e, False, 0, None
        self.n = setup.robots
        self.realtime = setup.clock == "realtime"
        self.missed = 0
        self.dropped_at_start = dict(self.dropped)
        early, self.early = self.early, {}
        self.batches = {k: msgs for k, (msgs, _) in early.items() if k < self.n}
        self.intents = {k: move for k, (_, move) in early.items() if k < self.n}
        self.dropped["impostor"] += sum(1 for k in early if k >= self.n)  # ids the run does not have

    def _on_pos(self, sample: zenoh.Sample) -> None:
        try:
            pos = P.decode_pos(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if pos.setup is not None and pos.e > self.e:
                try:
                    self._setup(pos.setup, pos.e)
                except (TypeError, ValueError) as e:  # a radio RadioProfile rejects: this run cannot go on
                    self.error = f"bad setup from world: {' '.join(str(e).split())}"
                    self.finished.set()
                    return
            elif pos.setup is not None or pos.e != self.e or self.radio is None or self.over:
                self.dropped["stale"] += 1
                return
            if pos.t != self.t or self.cells is not None or any(k >= self.n for k in pos.cells):
                self.dropped["stale"] += 1
                return
            self.cells = {k: c for k, c in pos.cells.items() if k not in self.gone}
            self._maybe_flush()

    def robot_left(self, k: int) -> None:
        """A robot's liveliness token vanished: stop waiting for its batches (world drops it too)."""
        with self.lock:
            self.gone.add(k)
            if self.cells is not None and k in self.cells:
                del self.cells[k]
                self._maybe_flush()

    def _on_batch(self, sample: zenoh.Sample) -> None:
        k = P.key_index(str(sample.key_expr))
        try:
            b = P.decode_batch(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if k is None or b.robot != k or k >= self.n:
                self.dropped["impostor"] += 1
            elif b.e == self.e and not self.over and b.t == self.t and k not in self.batches:
                self.batches[k] = b.msgs
                self.intents[k] = b.move
                self._maybe_flush()
            elif b.e == self.e + 1 and b.t == 0 and k not in self.early:
                # The next episode's first batch overtook world's tick-0 pos (another link): keep it.
                self.early[k] = (b.msgs, b.move)
            else:
                self.dropped["stale"] += 1

    def _on_cut(self, sample: zenoh.Sample) -> None:
        """Real-time clock: world says tick t's deadline passed; flush with the batches that made it."""
        try:
            c = P.decode_cut(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            # In lockstep nothing may cut a tick short: a 'cut' there would break determinism.
            if not self.realtime or c.e != self.e:
                self.dropped["stale"] += 1
            elif c.t == self.t and self.cells is not None:
                self._maybe_flush(force=True)

    def _maybe_flush(self, force: bool = False) -> None:
        cells = self.cells
        if cells is None or (not force and any(k not in self.batches for k in cells)):
            return
        t = self.t
        self.probe.tick(t)
        self.missed += sum(1 for k in cells if k not in self.batches)
        stats = self.radio.submit(t, cells, {k: v for k, v in self.batches.items() if k in cells})
        items, index = self.radio.due(t + 1, set(cells))
        packed = [P.pack_delivery(src, payload) for src, payload in items]  # a broadcast is packed once
        blobs = {k: P.join_deliveries([packed[i] for i in got]) for k, got in index.items()}
        intents = {k: self.intents[k] for k in cells if k in self.intents}
        self.t, self.cells, self.batches, self.intents = t + 1, None, {}, {}
        self.pub_flush.put(P.encode_flush(t, stats, intents, blobs, self.radio.last_links.tobytes(), e=self.e))

    def _on_stats(self, query: zenoh.Query) -> None:
        with self.lock:
            if self.radio is None:
                query.reply_err(P.pack({"v": P.VERSION, "error": "no run set up yet"}))
                return
            dropped = {k: v - self.dropped_at_start.get(k, 0) for k, v in self.dropped.items()}
            body = {"v": P.VERSION, "e": self.e, "t": self.t, "totals": dict(self.radio.totals),
                    "links": self.radio.link_table(), "dropped": dropped, "missed": self.missed,
                    "profile": self.radio.profile.to_dict()}
        query.reply(self.keys.netem_stats, P.pack(body))


def run(args: argparse.Namespace, conf: zenoh.Config, given: dict, robot_conf: zenoh.Config | None = None) -> int:
    """Serve one run (one episode, or many for a persistent swarm). ``given``: the radio settings netem was given by hand (swarm.run_flags.radio_given).
    ``robot_conf``: a second session that listens for robots under access control (netem.__main__)."""
    keys = P.Keys(args.run_id)
    stop = install_sigterm()
    # A close that times out (hundreds of robot links on loaded cores) after netem's last episode ended normally
    # passes: world has its statistics by then, or has gone (swarm.transport.runtime.open_session).
    done = lambda: None  # noqa: E731
    with open_session(conf, ROLE, done) as session, \
            (open_session(robot_conf, ROLE, done) if robot_conf is not None else nullcontext()) as rs:
        loop = NetemLoop(session, keys, given, args.robots, robot_session=rs)
        world_gone = threading.Event()

        def on_presence(role: str, k: int | None, alive: bool) -> None:
            if role == "world" and not alive:
                world_gone.set()
            elif role == "robot" and k is not None and not alive:
                loop.robot_left(k)

        presence = Presence(session, keys, on_presence)
        robot_presence = Presence(rs, keys, on_presence) if rs is not None else None  # noqa: F841 (kept alive)
        deadline = time.monotonic() + args.join_timeout
        wait_matching([loop.pub_flush], deadline, "netem", stop)
        token = session.liveliness().declare_token(keys.alive(ROLE))
        while not loop.finished.wait(0.05):
            if stop.is_set():
                raise Fatal("interrupted")
            # World's 'done' and its liveliness token travel apart: a token gone first is normal at the end.
            if world_gone.is_set() and not loop.finished.wait(3.0):
                raise Fatal("lost world: its liveliness token vanished (world ended, or this process's own links "
                            "closed because it was stopped or hung longer than the link lease)")
        if loop.error is not None:
            raise Fatal(loop.error)
        # world queries our statistics after 'done': keep serving until it has gone (bounded).
        team = loop.n if loop.radio is not None else 0
        linger = args.linger if args.linger is not None else 10.0 + team * team / 1000  # world.process waits as long
        end = time.monotonic() + linger
        while ("world", None) in presence.present and time.monotonic() < end and not stop.is_set():
            time.sleep(0.02)
        token.undeclare()
        totals = loop.radio.totals if loop.radio is not None else {"msgs_delivered": 0, "msgs_sent": 0}
        log(ROLE, f"done; {totals['msgs_delivered']} of {totals['msgs_sent']} deliveries made, "
                  f"cpu {time.process_time():.2f} s")
    return 0
