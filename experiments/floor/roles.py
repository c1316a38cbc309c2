"""The floor's processes, ``python -m experiments.floor.roles ROLE ...``, started by experiments.floor.driver.

Same topology (experiments.floor): ``world``, ``netem``, ``robot``. Relay floor: ``relay-world`` (hosts the
router), ``relay``, ``relay-robot``. Each plays ticks 0..``--last-tick`` in lockstep and calls the probe
(swarm.transport.probe) on each tick, as the runtime's processes do, so ``MAZESWARM_PROBE`` measures the same
window in both. world then publishes ``done`` and the others exit on it; every wait is bounded
(``--join-timeout``, ``--idle-timeout``) and each process dies with its parent.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

import zenoh

from swarm import protocol as P
from swarm.config import ConfigError, load_config_maze, resolve_run
from swarm.flag_types import Parser, int_range, non_negative, probability
from swarm.grid import BROADCAST, STAY
from swarm.robot import kernels, wire
from swarm.transport import access, probe, session
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.flags import netem_zenoh_configs as netem_configs
from swarm.transport.runtime import (
    WATCH_S,
    Fatal,
    Presence,
    die_with_parent,
    install_sigterm,
    log,
    publisher,
    wait_matching,
)

PROG = "python -m experiments.floor.roles"
ROLES = ("world", "netem", "robot", "relay-world", "relay", "relay-robot")
# world.__main__'s setting (hand the GIL to Zenoh callbacks quickly): the floor's world runs with it too.
WORLD_SWITCH_INTERVAL = 1e-4


class Lockstep:
    """What every role shares: the tick it waits for, a lock, the end, and the probe."""

    def __init__(self, role: str) -> None:
        self.role = role
        self.lock = threading.Lock()
        self.t = 0
        self.finished = threading.Event()
        self.error: str | None = None
        self.dropped = 0  # undecodable or out-of-turn messages (none in a healthy floor)
        self.last_progress = time.monotonic()
        self.probe = probe.from_env(role)
        self.world_gone = threading.Event()  # set by watch()

    def progressed(self) -> None:
        self.last_progress = time.monotonic()

    def on_done(self, sample: zenoh.Sample) -> None:
        try:
            P.decode_done(sample.payload.to_bytes())
        except P.ProtocolError:
            self.dropped += 1
            return
        self.finished.set()

    def watch(self, s: zenoh.Session, keys: P.Keys) -> Presence:
        """Watch the run's liveliness tokens: world's going away (before its ``done``) ends this process."""

        def changed(role: str, k: int | None, alive: bool) -> None:
            if role == "world" and not alive:
                self.world_gone.set()

        return Presence(s, keys, changed)

    def serve(self, stop: threading.Event, args: argparse.Namespace) -> None:
        """Wait (bounded) for the end: ``done``, an error, SIGTERM, world's token gone (see :meth:`watch`; its
        ``done`` may trail it by a moment) or no progress for ``--idle-timeout`` s (before tick 0: world waits
        up to ``--join-timeout`` for everyone, so that much longer)."""
        while not self.finished.wait(WATCH_S):  # the runtime robot's main thread's rhythm
            idle_timeout = args.idle_timeout + (0.0 if self.t > 0 else args.join_timeout)
            if stop.is_set():
                raise Fatal("interrupted")
            if self.world_gone.is_set() and not self.finished.wait(1.0):
                raise Fatal("world left before the end")
            if time.monotonic() - self.last_progress > idle_timeout:
                raise Fatal(f"no progress at tick {self.t} for {idle_timeout:g} s")
        if self.error:
            raise Fatal(self.error)


# ------------------------------------------------------------------------------------------ same topology

class FloorWorld(Lockstep):
    """world without the world: publishes tick t (``pos`` and every ``obs/K``, the runtime's encoders and
    sizes, the maze's real walls) and, on netem's ``flush`` of t, tick t + 1."""

    def __init__(self, s: zenoh.Session, keys: P.Keys, cfg, walls, last: int) -> None:
        super().__init__("world")
        self.cfg, self.last, self.n = cfg, last, cfg.robots
        self.cells = {k: (int(x), int(y)) for k, (x, y) in enumerate(cfg.starts)}
        self.walls = {k: int(walls[y, x]) for k, (x, y) in self.cells.items()}
        self.size = (int(walls.shape[1]), int(walls.shape[0]))
        self.pub_obs = [publisher(s, keys.obs(k)) for k in range(self.n)]
        self.pub_pos = publisher(s, keys.pos)
        self.pub_done = publisher(s, keys.done)
        self.sub = s.declare_subscriber(keys.flush, self._on_flush)

    def publish(self, deliveries: dict[int, bytes]) -> None:
        t = self.t
        self.probe.tick(t)
        first = t == 0  # tick 0 carries the setups, as the runtime's does (its decoders insist)
        netem_setup = P.NetemSetup(**self.cfg.netem_setup()) if first else None
        self.pub_pos.put(P.encode_pos(t, self.cells, netem_setup))
        setups = [P.RobotSetup(**s) for s in self.cfg.robot_setups()] if first else None
        W, H = self.size
        empty, n, encode = P.EMPTY_DELIVERIES, self.n, P.encode_obs_fields  # the runtime world's encoder
        for k, (x, y) in self.cells.items():
            self.pub_obs[k].put(encode(t, k, x, y, self.walls[k], W, H, n, 0, deliveries.get(k, empty),
                                       setups[k] if first else None))

    def start(self) -> None:
        with self.lock:
            self.publish({})

    def _on_flush(self, sample: zenoh.Sample) -> None:
        try:
            f = P.decode_flush(sample.payload.to_bytes(), P.team_message_limit(self.n))
        except P.ProtocolError:
            self.dropped += 1
            return
        with self.lock:
            if f.t != self.t or self.finished.is_set():
                self.dropped += 1
            elif f.t >= self.last:
                self.pub_done.put(P.encode_done(f.t + 1, "max-ticks"))
                self.finished.set()
            else:
                self.t += 1
                self.progressed()
                self.publish(f.deliveries)


class FloorNetem(Lockstep):
    """netem without the radio: once it holds ``pos`` and every live robot's ``out/K`` of tick t it publishes
    ``flush`` t. Its contents are fixed at tick 0, in the runtime's shape: each robot's deliveries are the
    batches of the first (1 - loss) (N - 1) teammates, the stats have the radio's keys, the link states are
    N x N."""

    def __init__(self, s: zenoh.Session, robot_session: zenoh.Session | None, keys: P.Keys) -> None:
        super().__init__("netem")
        self.cells: dict[int, tuple[int, int]] | None = None
        self.batches: dict[int, list[tuple[int, bytes]]] = {}
        self.intents: dict[int, int] = {}
        self.loss = 0.0
        self.shape: tuple[dict, dict[int, bytes], bytes] | None = None
        self.pub_flush = publisher(s, keys.flush)
        self.subs = [(robot_session or s).declare_subscriber(keys.out_all, self._on_batch),
                     s.declare_subscriber(keys.pos, self._on_pos),
                     s.declare_subscriber(keys.done, self.on_done)]

    def _on_pos(self, sample: zenoh.Sample) -> None:
        try:
            pos = P.decode_pos(sample.payload.to_bytes())
        except P.ProtocolError:
            self.dropped += 1
            return
        with self.lock:
            if pos.t != self.t or self.cells is not None:
                self.dropped += 1
                return
            if pos.setup is not None:
                self.loss = float(pos.setup.radio.get("loss", 0.0))
            self.cells = pos.cells
            self._maybe_flush()

    def _on_batch(self, sample: zenoh.Sample) -> None:
        k = P.key_index(str(sample.key_expr))
        try:
            b = P.decode_batch(sample.payload.to_bytes())
        except P.ProtocolError:
            self.dropped += 1
            return
        with self.lock:
            if k is None or b.robot != k or b.t != self.t or k in self.batches:
                self.dropped += 1
            else:
                self.batches[k] = b.msgs
                self.intents[k] = b.move
                self._maybe_flush()

    def _maybe_flush(self) -> None:
        cells = self.cells
        if cells is None or any(k not in self.batches for k in cells):
            return
        t = self.t
        self.probe.tick(t)
        if self.shape is None:
            self.shape = flush_shape(sorted(cells), self.batches, self.loss)
        stats, blobs, links = self.shape
        self.pub_flush.put(P.encode_flush(t, stats, self.intents, blobs, links))
        self.t, self.cells, self.batches, self.intents = t + 1, None, {}, {}
        self.progressed()


def flush_shape(ids: list[int], batches: dict[int, list[tuple[int, bytes]]], loss: float
                ) -> tuple[dict[str, int], dict[int, bytes], bytes]:
    """A flush's contents of the runtime's sizes: every robot hears the batches of the first
    round((1 - loss) (N - 1)) of its teammates (all in range, as at the default range on a 16x16 maze)."""
    n = len(ids)
    heard = round((1.0 - loss) * (n - 1))
    blobs, links = {}, bytearray(n * n)
    delivered = bytes_delivered = 0
    for k in ids:
        others = [j for j in ids if j != k]
        got = others[:heard]
        msgs = [(j, payload) for j in got for _, payload in batches[j]]
        blobs[k] = P.encode_deliveries(msgs)
        delivered += len(msgs)
        bytes_delivered += sum(len(p) for _, p in msgs)
        for j in others:
            links[j * n + k] = P.LINK_DELIVERED if j in got else P.LINK_LOST
    tx = sum(len(batches[k]) for k in ids)
    bytes_tx = sum(len(p) for k in ids for _, p in batches[k])
    sent = tx * (n - 1)
    stats = {"msgs_sent": sent, "msgs_delivered": delivered, "msgs_dropped_range": 0,
             "msgs_dropped_loss": sent - delivered, "bytes_sent": bytes_tx * (n - 1),
             "bytes_delivered": bytes_delivered, "bytes_dropped_range": 0,
             "bytes_dropped_loss": bytes_tx * (n - 1) - bytes_delivered, "msgs_tx": tx, "bytes_tx": bytes_tx,
             "msgs_in_flight": 0, "bytes_in_flight": 0}  # steady state: as many arrive as leave
    return stats, blobs, bytes(links)


class FloorRobot(Lockstep):
    """A robot without a mind: on ``obs/K`` of tick t it publishes ``out/K`` t, broadcasting its cell as dfs
    does and staying put."""

    def __init__(self, s: zenoh.Session, keys: P.Keys, k: int) -> None:
        super().__init__(f"robot {k}")
        self.id = k
        kernels.load()  # the compiled decode (swarm.robot.wire): the runtime's robot loads it with its agent
        self.payload: bytes | None = None
        self.pub_out = publisher(s, keys.out(k))
        self.subs = [s.declare_subscriber(keys.obs(k), self._on_obs),
                     s.declare_subscriber(keys.done, self.on_done)]

    def _on_obs(self, sample: zenoh.Sample) -> None:
        timing = self.probe.measuring  # the runtime robot's split of its tick (swarm.robot.process), no step
        c0 = time.thread_time() if timing else 0.0
        try:
            data = sample.payload.to_bytes()
            if timing:
                c1 = time.thread_time()
                self.probe.phase("payload", c1 - c0)
            # as the runtime's robot decodes it (swarm.robot.wire): the observation read in one C call, the
            # deliveries' framing checked where they lie; the runtime's merge of them is its strategy's step
            obs, _inbox = wire.decode_obs(data)
            if timing:
                self.probe.phase("decode", time.thread_time() - c1)
        except P.ProtocolError:
            self.dropped += 1
            return
        with self.lock:
            if obs.robot != self.id or obs.t != self.t:
                self.dropped += 1
                return
            self.probe.tick(obs.t)
            if self.payload is None:
                self.payload = P.pack([obs.x, obs.y])  # what dfs broadcasts (its cell)
            sending = self.probe.measuring  # (the window may have begun at this tick: not the callback's)
            c1 = time.thread_time() if sending else 0.0
            batch = P.encode_batch(obs.t, self.id, [(BROADCAST, self.payload)], STAY, e=obs.episode)
            if sending:
                c2 = time.thread_time()
                self.probe.phase("encode", c2 - c1)
            self.pub_out.put(batch)
            if sending:
                self.probe.phase("put", time.thread_time() - c2)
            self.t = obs.t + 1
            self.progressed()
        if timing:
            self.probe.phase("callback", time.thread_time() - c0)


def _world(p: Parser, args: argparse.Namespace, stop: threading.Event) -> int:
    keys = P.Keys(args.run_id)
    try:
        cfg = resolve_run(args.maze, robots=args.robots, loss=args.loss, max_ticks=args.last_tick + 1,
                          stop_on_coverage=False)
        walls = load_config_maze(cfg).walls
    except ConfigError as e:
        p.error(str(e))
    conf = zenoh_config(p, args, user="world", listener="world", robots=args.robots)
    sys.setswitchinterval(WORLD_SWITCH_INTERVAL)
    with zenoh.open(conf) as s:
        w = FloorWorld(s, keys, cfg, walls, args.last_tick)
        token = s.liveliness().declare_token(keys.alive("world"))
        presence = Presence(s, keys)
        others = {("netem", None)} | {("robot", k) for k in range(args.robots)}
        deadline = time.monotonic() + args.join_timeout
        presence.wait_for(others, deadline)
        wait_matching([*w.pub_obs, w.pub_pos], deadline, "world")
        w.progressed()
        w.start()
        w.serve(stop, args)
        _wait_gone(presence, others, args.join_timeout)
        token.undeclare()
    log("world", f"done at tick {w.t}, dropped {w.dropped}")
    return 0


def _wait_gone(presence: Presence, others: set, timeout: float) -> None:
    """Keep the session up until the others closed theirs (bounded): they exit on ``done``."""
    end = time.monotonic() + timeout
    while presence.present & others and time.monotonic() < end:
        time.sleep(0.005)


def _netem(p: Parser, args: argparse.Namespace, stop: threading.Event) -> int:
    keys = P.Keys(args.run_id)
    conf, robot_conf = netem_configs(p, args)
    with zenoh.open(conf) as s, (zenoh.open(robot_conf) if robot_conf is not None else _Null()) as rs:
        n = FloorNetem(s, rs, keys)
        n.watch(s, keys)
        wait_matching([n.pub_flush], time.monotonic() + args.join_timeout, "netem", stop)
        token = s.liveliness().declare_token(keys.alive("netem"))
        n.progressed()
        n.serve(stop, args)
        token.undeclare()
    log("netem", f"done at tick {n.t}, dropped {n.dropped}")
    return 0


class _Null:
    def __enter__(self):
        return None

    def __exit__(self, *exc) -> None:
        return None


def _robot(p: Parser, args: argparse.Namespace, stop: threading.Event) -> int:
    keys = P.Keys(args.run_id)
    conf = zenoh_config(p, args, user=access.robot_user(args.id))
    with zenoh.open(conf) as s:
        r = FloorRobot(s, keys, args.id)
        r.watch(s, keys)
        wait_matching([r.pub_out], time.monotonic() + args.join_timeout, f"robot {args.id}", stop)
        token = s.liveliness().declare_token(keys.alive("robot", args.id))
        r.progressed()
        r.serve(stop, args)
        token.undeclare()
    return 0


# ------------------------------------------------------------------------------------------ relay floor
# Keys: the tick goes out on ``pos`` (every robot subscribes), replies on ``out/K``, the relay's on ``flush``.

class RelayWorld(Lockstep):
    def __init__(self, s: zenoh.Session, keys: P.Keys, last: int) -> None:
        super().__init__("world")
        self.last = last
        self.pub_tick = publisher(s, keys.pos)
        self.pub_done = publisher(s, keys.done)
        self.sub = s.declare_subscriber(keys.flush, self._on_flush)

    def publish(self) -> None:
        self.probe.tick(self.t)
        self.pub_tick.put(P.pack({"v": P.VERSION, "t": self.t}))

    def _on_flush(self, sample: zenoh.Sample) -> None:
        try:
            t = P.unpack_map(sample.payload.to_bytes(), "flush")["t"]
        except (P.ProtocolError, KeyError):
            self.dropped += 1
            return
        with self.lock:
            if t != self.t or self.finished.is_set():
                self.dropped += 1
            elif t >= self.last:
                self.pub_done.put(P.encode_done(t + 1, "max-ticks"))
                self.finished.set()
            else:
                self.t += 1
                self.progressed()
                self.publish()


class Relay(Lockstep):
    """Publishes ``flush`` t once it holds all N replies of tick t."""

    def __init__(self, s: zenoh.Session, keys: P.Keys, n: int) -> None:
        super().__init__("netem")
        self.n = n
        self.seen: set[int] = set()
        self.pub_flush = publisher(s, keys.flush)
        self.subs = [s.declare_subscriber(keys.out_all, self._on_reply),
                     s.declare_subscriber(keys.done, self.on_done)]

    def _on_reply(self, sample: zenoh.Sample) -> None:
        try:
            m = P.unpack_map(sample.payload.to_bytes(), "reply")
            t, k = m["t"], m["id"]
        except (P.ProtocolError, KeyError):
            self.dropped += 1
            return
        with self.lock:
            if t != self.t or k in self.seen:
                self.dropped += 1
                return
            self.seen.add(k)
            if len(self.seen) == self.n:
                self.probe.tick(t)
                self.pub_flush.put(P.pack({"v": P.VERSION, "t": t}))
                self.t, self.seen = t + 1, set()
                self.progressed()


class RelayRobot(Lockstep):
    """Replies to each tick with a small intent (about what a robot sends, ~50 bytes)."""

    def __init__(self, s: zenoh.Session, keys: P.Keys, k: int) -> None:
        super().__init__(f"robot {k}")
        self.intent = {"v": P.VERSION, "t": 0, "id": k, "act": "move", "dir": k % 4, "pos": [k, 7],
                       "seen": [3, 1, 4, 1]}
        self.pub_out = publisher(s, keys.out(k))
        self.subs = [s.declare_subscriber(keys.pos, self._on_tick),
                     s.declare_subscriber(keys.done, self.on_done)]

    def _on_tick(self, sample: zenoh.Sample) -> None:
        try:
            t = P.unpack_map(sample.payload.to_bytes(), "tick")["t"]
        except (P.ProtocolError, KeyError):
            self.dropped += 1
            return
        with self.lock:
            self.probe.tick(t)
            self.intent["t"] = t
            self.pub_out.put(P.pack(self.intent))
            self.t = t + 1
            self.progressed()


def _relay_session(args: argparse.Namespace, p: Parser) -> zenoh.Config:
    if len(args.listen) == 1 and not args.connect:
        return session.router_config(args.listen[0])
    if len(args.connect) == 1 and not args.listen:
        return session.client_config(args.connect[0])
    p.error("the relay floor's world takes one --listen, its clients one --connect")


def _relay_world(p: Parser, args: argparse.Namespace, stop: threading.Event) -> int:
    keys = P.Keys(args.run_id)
    with zenoh.open(_relay_session(args, p)) as s:
        w = RelayWorld(s, keys, args.last_tick)
        presence = Presence(s, keys)
        token = s.liveliness().declare_token(keys.alive("world"))
        others = {("netem", None)} | {("robot", k) for k in range(args.robots)}
        deadline = time.monotonic() + args.join_timeout
        presence.wait_for(others, deadline)
        wait_matching([w.pub_tick], deadline, "world")
        w.progressed()
        with w.lock:
            w.publish()
        w.serve(stop, args)
        _wait_gone(presence, others, args.join_timeout)
        token.undeclare()
    return 0


def _relay_client(make, p: Parser, args: argparse.Namespace, stop: threading.Event) -> int:
    keys = P.Keys(args.run_id)
    with zenoh.open(_relay_session(args, p)) as s:
        c = make(s, keys)
        c.watch(s, keys)
        pub = c.pub_flush if isinstance(c, Relay) else c.pub_out
        wait_matching([pub], time.monotonic() + args.join_timeout, c.role, stop)
        token = s.liveliness().declare_token(keys.alive("netem") if isinstance(c, Relay)
                                             else keys.alive("robot", args.id))
        c.progressed()
        c.serve(stop, args)
        token.undeclare()
    return 0


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="One process of the lockstep floor (experiments.floor).")
    p.add_argument("role", choices=ROLES, help="which process: world, netem, robot (the runtime's topology) "
                                               "or relay-world, relay, relay-robot (the relay floor)")
    add_run_identity(p)
    p.add_argument("--robots", type=int_range(1, P.MAX_TEAM), default=None,
                   help="team size (world, netem, relay)")
    p.add_argument("--id", type=int_range(0, P.MAX_TEAM - 1), default=0, help="robot id (robot roles)")
    p.add_argument("--last-tick", type=int_range(1, 1 << 30), default=1000,
                   help="world: the last tick to play; done follows its flush")
    p.add_argument("--maze", default="2013japan",
                   help="world: the maze whose walls and size the observations carry")
    p.add_argument("--loss", type=probability, default=0.05,
                   help="world: the radio loss in netem's setup (the share of teammates a delivery lacks)")
    p.add_argument("--idle-timeout", type=non_negative, default=30.0,
                   help="seconds without a tick before a process gives up")
    args = p.parse_args(argv)
    if args.role in ("world", "netem", "relay-world", "relay") and args.robots is None:
        p.error(f"the {args.role} role needs --robots N")
    die_with_parent()
    stop = install_sigterm()
    roles = {"world": _world, "netem": _netem, "robot": _robot, "relay-world": _relay_world,
             "relay": lambda p, a, s: _relay_client(lambda ses, k: Relay(ses, k, a.robots), p, a, s),
             "relay-robot": lambda p, a, s: _relay_client(lambda ses, k: RelayRobot(ses, k, a.id), p, a, s)}
    try:
        return roles[args.role](p, args, stop)
    except Fatal as e:
        log(args.role, f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
