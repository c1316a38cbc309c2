"""The netem process: carries every robot-to-robot message and applies the emulated radio.

A thin Zenoh shell around :class:`netem.core.Radio`. For tick t it needs world's ``pos`` (who is live and
where) and the ``out/K`` message of every live robot (its radio batch and its intent); then it decides every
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

from netem.core import PROFILES, Radio, RadioProfile
from swarm import protocol as P
from swarm import seeding
from swarm.transport.runtime import Fatal, Presence, install_sigterm, log, on_done, publisher, wait_matching

ROLE = "netem"


class NetemLoop:
    def __init__(self, session: zenoh.Session, keys: P.Keys, n: int, radio: Radio, realtime: bool = False,
                 robot_session: zenoh.Session | None = None) -> None:
        self.keys, self.n, self.radio = keys, n, radio
        self.lock = threading.Lock()
        self.t = 0  # the tick whose batches we are collecting
        self.cells: dict[int, tuple[int, int]] | None = None
        self.batches: dict[int, list[tuple[int, bytes]]] = {}
        self.intents: dict[int, int] = {}
        self.gone: set[int] = set()
        self.dropped = {"bad": 0, "stale": 0, "impostor": 0}
        self.finished = threading.Event()
        self.pub_flush = publisher(session, keys.flush)
        # Robots' batches arrive on the robot-facing session when netem has one (--auth; netem.__main__).
        self.subs = [(robot_session or session).declare_subscriber(keys.out_all, self._on_batch),
                     session.declare_subscriber(keys.pos, self._on_pos),
                     session.declare_subscriber(keys.done, on_done(self.finished, self.dropped)),
]
        if realtime:  # in lockstep nothing may cut a tick short: a 'cut' there would break determinism
            self.subs.append(session.declare_subscriber(keys.cut, self._on_cut))
        self.missed = 0  # real-time clock: live robots whose batch missed a tick's deadline
        self.queryable = session.declare_queryable(keys.netem_stats, self._on_stats)

    def _on_pos(self, sample: zenoh.Sample) -> None:
        try:
            t, cells = P.decode_pos(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if t != self.t or self.cells is not None or any(k >= self.n for k in cells):
                self.dropped["stale"] += 1
                return
            self.cells = {k: c for k, c in cells.items() if k not in self.gone}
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
            t, r, msgs, move = P.decode_batch(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if k is None or r != k or k >= self.n:
                self.dropped["impostor"] += 1
            elif t != self.t or k in self.batches:
                self.dropped["stale"] += 1
            else:
                self.batches[k] = msgs
                self.intents[k] = move
                self._maybe_flush()

    def _on_cut(self, sample: zenoh.Sample) -> None:
        """Real-time clock: world says tick t's deadline passed; flush with the batches that made it."""
        try:
            t = P.decode_cut(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if t == self.t and self.cells is not None:
                self._maybe_flush(force=True)

    def _maybe_flush(self, force: bool = False) -> None:
        cells = self.cells
        if cells is None or (not force and any(k not in self.batches for k in cells)):
            return
        t = self.t
        self.missed += sum(1 for k in cells if k not in self.batches)
        stats = self.radio.submit(t, cells, {k: v for k, v in self.batches.items() if k in cells})
        due = self.radio.deliveries(t + 1, set(cells))
        blobs = {k: P.encode_deliveries(msgs) for k, msgs in due.items()}
        intents = {k: self.intents[k] for k in cells if k in self.intents}
        self.t, self.cells, self.batches, self.intents = t + 1, None, {}, {}
        self.pub_flush.put(P.encode_flush(t, stats, intents, blobs, self.radio.last_links.tobytes()))

    def _on_stats(self, query: zenoh.Query) -> None:
        with self.lock:
            body = {"v": P.VERSION, "t": self.t, "totals": dict(self.radio.totals),
                    "links": self.radio.link_table(), "dropped": dict(self.dropped), "missed": self.missed,
                    "profile": self.radio.profile.to_dict()}
        query.reply(self.keys.netem_stats, P.pack(body))


def run(args: argparse.Namespace, conf: zenoh.Config, profile: RadioProfile | None = None,
        walls: np.ndarray | None = None, robot_conf: zenoh.Config | None = None) -> int:
    """Serve one run. ``profile`` is the resolved radio (netem.config.profile_from_args; without it, the
    ``--profile`` with ``--loss``/``--range``), ``walls`` the maze's walls for the ``walls`` loss model.
    ``robot_conf``: a second session that listens for robots under access control (netem.__main__)."""
    keys = P.Keys(args.run_id)
    if profile is None:
        base = PROFILES[args.profile]
        profile = RadioProfile(**{**base.to_dict(), "loss": args.loss, "range_px": args.range})
    radio = Radio(args.robots, profile, seeding.stream(args.seed, seeding.NETEM), walls)
    stop = install_sigterm()
    with zenoh.open(conf) as session, (zenoh.open(robot_conf) if robot_conf is not None else nullcontext()) as rs:
        loop = NetemLoop(session, keys, args.robots, radio, realtime=args.clock == "realtime", robot_session=rs)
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
            if world_gone.is_set() and not loop.finished.wait(1.0):
                raise Fatal("world left the run")
        # world queries our statistics after 'done': keep serving until it has gone (bounded).
        end = time.monotonic() + args.linger
        while ("world", None) in presence.present and time.monotonic() < end and not stop.is_set():
            time.sleep(0.02)
        token.undeclare()
        log(ROLE, f"done; {radio.totals['msgs_delivered']} of {radio.totals['msgs_sent']} deliveries made, cpu {time.process_time():.2f} s")
    return 0
