"""The *floor*: a bare Zenoh lockstep barrier, one OS process per role, nothing else.

The project's real lockstep runtime is compared against this. Roles (each its own process, started with
``sys.executable -m experiments.bench_floor --role ...``):

- **world**: hosts the Zenoh router (``router_config`` on ``tcp/127.0.0.1:<free port>``) and publishes one tick
  message ``{"t": t}`` on ``bench/<run>/tick`` (one put that all N robots subscribe to);
- **robot** (N of them, client sessions): on each tick reply with a small msgpack intent on
  ``bench/<run>/reply/<id>``;
- **relay** (one client session, standing in for netem): subscribes ``bench/<run>/reply/*`` and, once it holds
  all N replies for tick t, publishes ``{"t": t}`` on ``bench/<run>/flush``; the world waits for flush(t), then
  publishes tick t+1. With ``--no-relay`` the robots reply straight to the world.

Every publisher is declared once, with ``congestion_control=BLOCK`` (``express`` off by default: measured faster). Readiness: a client declares its liveliness
token ``bench/<run>/alive/<role>/<id>`` only after its publisher's ``matching_status.matching`` is True; the world
waits (bounded) for the relay's and all robots' tokens, runs a warm-up, then measures ticks per second.

Shutdown is in-band so it works with every handler style: the world publishes tick ``t = -1``; each robot
acknowledges it with a reply ``t = -1`` and exits; the relay forwards flush(-1) once it holds all N acks and exits;
the world exits once it has the acknowledgement (bounded wait). Every process also runs a watchdog that ends it
if its deadline passes or its parent dies, so nothing outlives a failed bench.

``python -m experiments.bench_floor --robots 4 16 64 --seconds 3`` prints a small table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import zenoh

from swarm.transport import session as zconf

HOST = "127.0.0.1"
# How the subscribers in each process receive samples:
#   callback: a Python function (zenoh runs it on its own callback thread); replies are sent inside it.
#   direct:   zenoh.handlers.Callback(fn, indirect=False): the function runs on the zenoh network thread.
#   channel:  zenoh.handlers.FifoChannel; the main thread loops on recv().
CLIENT_HANDLERS = ("callback", "direct", "channel")
# The world additionally offers "queue": a callback hands each completed tick to the main thread through a
# queue.SimpleQueue, and the main thread publishes the next tick (what a world with real work per tick does).
WORLD_HANDLERS = ("callback", "direct", "channel", "queue")
# Measured on the 2-core dev machine (3 interleaved runs per setting, relay on): the handler styles are within
# run-to-run noise at 4 robots; at 16 plain callbacks everywhere were best (~570 vs 480-540 ticks/s), "direct"
# (indirect=False) never helped. express=True on the robots' replies *costs* 20-30 % at 16 and 64 robots with the
# relay (each reply is its own TCP write instead of being batched on the router->relay link); with no relay, or
# at 4 robots, it makes no measurable difference. So: callbacks, express off.
DEFAULT_CLIENT_HANDLER = "callback"
DEFAULT_WORLD_HANDLER = "callback"
DEFAULT_EXPRESS = False
DEFAULT_WARMUP = 50
LISTENING = "listening"  # the world's first stdout line, once its router is up
READY_TIMEOUT = 30.0  # world: wait for every token; client: wait for its publisher to match
ACK_TIMEOUT = 5.0  # world: wait for the shutdown acknowledgement
_REPO_ROOT = Path(__file__).resolve().parents[1]

BLOCK = zenoh.CongestionControl.BLOCK


def _keys(run: str) -> dict[str, str]:
    pre = f"bench/{run}"
    return {
        "tick": f"{pre}/tick",
        "reply": f"{pre}/reply",  # + "/<id>"
        "reply_all": f"{pre}/reply/*",
        "flush": f"{pre}/flush",
        "alive": f"{pre}/alive",  # + "/<role>/<id>"
        "alive_all": f"{pre}/alive/**",
    }


def _log(msg: str) -> None:
    print(f"[bench_floor {os.getpid()}] {msg}", file=sys.stderr, flush=True)


def _start_watchdog(deadline: float, what: str) -> threading.Event:
    """End this process (os._exit) if ``deadline`` (monotonic) passes or the parent dies; set the event to disarm."""
    disarm = threading.Event()
    parent = os.getppid()

    def watch() -> None:
        while not disarm.wait(0.25):
            if os.getppid() != parent:
                _log(f"{what}: parent {parent} is gone, exiting")
                os._exit(4)
            if time.monotonic() > deadline:
                _log(f"{what}: deadline passed, exiting")
                os._exit(3)

    threading.Thread(target=watch, name="bench-watchdog", daemon=True).start()
    return disarm


def _wait_matching(pub: zenoh.Publisher, deadline: float, what: str) -> None:
    # The .pyi says `-> bool`, but 1.10.2 returns a MatchingStatus object: read `.matching`.
    while not pub.matching_status.matching:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: publisher {pub.key_expr} found no subscriber in time")
        time.sleep(0.002)


def _subscriber(session: zenoh.Session, key: str, style: str, fn):
    """Declare a subscriber in ``style``; ``fn(sample)`` is called for callback styles (None for channel)."""
    if style == "callback":
        return session.declare_subscriber(key, fn)
    if style == "direct":
        return session.declare_subscriber(key, zenoh.handlers.Callback(fn, indirect=False))
    if style == "channel":
        return session.declare_subscriber(key, zenoh.handlers.FifoChannel(4096))
    raise ValueError(f"unknown handler style {style!r}")


class _Counter:
    """Counts replies per tick; returns True on the reply that completes tick t (all ``n`` present)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.t: int | None = None
        self.seen: set[int] = set()
        self.lock = threading.Lock()

    def add(self, t: int, rid: int) -> bool:
        with self.lock:
            if t != self.t:
                self.t = t
                self.seen = set()
            if rid in self.seen:
                return False
            self.seen.add(rid)
            return len(self.seen) == self.n


# --------------------------------------------------------------------------------------------------- robot


def _role_robot(args: argparse.Namespace) -> int:
    k = _keys(args.run)
    start = time.monotonic()
    disarm = _start_watchdog(start + args.timeout, f"robot {args.id}")
    rid = args.id
    session = zenoh.open(zconf.client_config(zconf.endpoint(HOST, args.port)))
    try:
        pub = session.declare_publisher(f"{k['reply']}/{rid}", congestion_control=BLOCK, express=args.express)
        stopped = threading.Event()
        # A small intent, about what a real robot sends (this one is ~50 bytes).
        intent = {"t": 0, "id": rid, "act": "move", "dir": rid % 4, "pos": [rid, 7], "seen": [3, 1, 4, 1]}
        pack = msgpack.packb
        unpack = msgpack.unpackb

        def on_tick(sample: zenoh.Sample) -> None:
            t = unpack(sample.payload.to_bytes())["t"]
            intent["t"] = t
            pub.put(pack(intent))
            if t < 0:
                stopped.set()

        style = args.handler
        sub = _subscriber(session, k["tick"], style, on_tick if style != "channel" else None)
        _wait_matching(pub, start + READY_TIMEOUT, f"robot {rid}")
        token = session.liveliness().declare_token(f"{k['alive']}/robot/{rid}")
        if style == "channel":
            while True:  # recv() has no timeout: the watchdog bounds it
                t = unpack(sub.recv().payload.to_bytes())["t"]
                intent["t"] = t
                pub.put(pack(intent))
                if t < 0:
                    break
        elif not stopped.wait(max(0.0, start + args.timeout - time.monotonic())):
            _log(f"robot {rid}: no stop before the deadline")
            return 3
        token.undeclare()
        sub.undeclare()
        return 0
    finally:
        session.close()
        disarm.set()


# --------------------------------------------------------------------------------------------------- relay


def _role_relay(args: argparse.Namespace) -> int:
    k = _keys(args.run)
    start = time.monotonic()
    disarm = _start_watchdog(start + args.timeout, "relay")
    session = zenoh.open(zconf.client_config(zconf.endpoint(HOST, args.port)))
    try:
        pub = session.declare_publisher(k["flush"], congestion_control=BLOCK, express=args.express)
        counter = _Counter(args.n)
        stopped = threading.Event()
        pack = msgpack.packb
        unpack = msgpack.unpackb

        def handle(sample: zenoh.Sample) -> bool:
            msg = unpack(sample.payload.to_bytes())
            t = msg["t"]
            if counter.add(t, msg["id"]):
                pub.put(pack({"t": t}))
                if t < 0:
                    return True
            return False

        def on_reply(sample: zenoh.Sample) -> None:
            if handle(sample):
                stopped.set()

        style = args.handler
        sub = _subscriber(session, k["reply_all"], style, on_reply if style != "channel" else None)
        _wait_matching(pub, start + READY_TIMEOUT, "relay")
        token = session.liveliness().declare_token(f"{k['alive']}/relay/0")
        if style == "channel":
            while not handle(sub.recv()):  # bounded by the watchdog
                pass
        elif not stopped.wait(max(0.0, start + args.timeout - time.monotonic())):
            _log("relay: no stop before the deadline")
            return 3
        token.undeclare()
        sub.undeclare()
        return 0
    finally:
        session.close()
        disarm.set()


# --------------------------------------------------------------------------------------------------- world


@dataclass
class _Clock:
    """Decides, as each tick completes, whether to publish the next one; keeps the measurement."""

    warmup: int
    seconds: float
    t0: float = 0.0
    t1: float = 0.0
    ticks: int = 0
    done: threading.Event = field(default_factory=threading.Event)

    def completed(self, t: int) -> bool:
        """Tick ``t`` is complete. Return True to go on with tick t+1."""
        now = time.perf_counter()
        if t == self.warmup - 1:
            self.t0 = now
            return True
        if t >= self.warmup and now - self.t0 >= self.seconds:
            self.t1 = now
            self.ticks = t - self.warmup + 1
            self.done.set()
            return False
        return True


def _role_world(args: argparse.Namespace) -> int:
    k = _keys(args.run)
    start = time.monotonic()
    deadline = start + args.timeout
    disarm = _start_watchdog(deadline, "world")
    n = args.n
    relay = not args.no_relay
    session = zenoh.open(zconf.router_config(zconf.endpoint(HOST, args.port)))
    print(LISTENING, flush=True)  # the parent starts the clients now (saves their 1 s connect-retry backoff)
    try:
        tick_pub = session.declare_publisher(k["tick"], congestion_control=BLOCK, express=args.express)
        pack = msgpack.packb
        unpack = msgpack.unpackb
        clock = _Clock(max(1, args.warmup), args.seconds)
        acked = threading.Event()
        style = args.world_handler
        handoff: queue.SimpleQueue[int] = queue.SimpleQueue()
        counter = _Counter(n)

        def tick_done(t: int) -> None:
            """Called (on a zenoh thread) for each completed tick in the callback styles."""
            if t < 0:
                acked.set()
            elif style == "queue":
                handoff.put(t)
            elif clock.completed(t):
                tick_pub.put(pack({"t": t + 1}))

        if relay:

            def on_barrier(sample: zenoh.Sample) -> None:
                tick_done(unpack(sample.payload.to_bytes())["t"])

            barrier_key = k["flush"]
        else:

            def on_barrier(sample: zenoh.Sample) -> None:
                msg = unpack(sample.payload.to_bytes())
                if counter.add(msg["t"], msg["id"]):
                    tick_done(msg["t"])

            barrier_key = k["reply_all"]
        sub_style = "callback" if style == "queue" else style
        sub = _subscriber(session, barrier_key, sub_style, on_barrier if sub_style != "channel" else None)

        def recv_tick() -> int:
            """Channel style: block (watchdog-bounded) until the next tick completes; return its t."""
            while True:
                sample = sub.recv()
                msg = unpack(sample.payload.to_bytes())
                if relay or counter.add(msg["t"], msg["id"]):
                    return msg["t"]

        # Readiness: every client's token (declared after its publisher matched).
        expected = {f"{k['alive']}/robot/{i}" for i in range(n)}
        if relay:
            expected.add(f"{k['alive']}/relay/0")
        alive: set[str] = set()
        alive_lock = threading.Lock()
        ready = threading.Event()

        def on_alive(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            with alive_lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    alive.add(key)
                else:
                    alive.discard(key)
                if expected <= alive:
                    ready.set()

        live_sub = session.liveliness().declare_subscriber(k["alive_all"], on_alive, history=True)
        if not ready.wait(max(0.0, min(start + READY_TIMEOUT, deadline) - time.monotonic())):
            with alive_lock:
                missing = sorted(expected - alive)
            _log(f"world: {len(missing)} of {len(expected)} clients not ready, e.g. {missing[:4]}")
            return 2
        setup_s = time.monotonic() - start

        remaining = lambda: max(0.0, deadline - time.monotonic())  # noqa: E731
        t = 0
        tick_pub.put(pack({"t": 0}))
        if style in ("callback", "direct"):
            if not clock.done.wait(remaining()):
                _log("world: the measurement did not finish before the deadline")
                return 3
        elif style == "queue":
            while True:
                try:
                    t = handoff.get(timeout=remaining())
                except queue.Empty:
                    _log(f"world: tick {t + 1} did not complete before the deadline")
                    return 3
                if not clock.completed(t):
                    break
                tick_pub.put(pack({"t": t + 1}))
        else:  # channel
            while clock.completed(recv_tick()):
                t += 1
                tick_pub.put(pack({"t": t}))

        elapsed = clock.t1 - clock.t0
        result = {
            "ticks_per_s": clock.ticks / elapsed if elapsed > 0 else 0.0,
            "ticks": clock.ticks,
            "elapsed_s": elapsed,
            "setup_s": setup_s,
            "robots": n,
            "relay": relay,
        }
        print(json.dumps(result), flush=True)

        # In-band shutdown: tick -1, acknowledged by the robots (and forwarded by the relay).
        tick_pub.put(pack({"t": -1}))
        if style == "channel":  # recv() has no timeout: poll (not timed any more) until the ack or a deadline
            ack_deadline = time.monotonic() + min(ACK_TIMEOUT, remaining())
            while not acked.is_set() and time.monotonic() < ack_deadline:
                sample = sub.try_recv()
                if sample is None:
                    time.sleep(0.001)
                    continue
                msg = unpack(sample.payload.to_bytes())
                if msg["t"] < 0 and (relay or counter.add(msg["t"], msg["id"])):
                    acked.set()
        else:
            acked.wait(min(ACK_TIMEOUT, remaining()))
        if not acked.is_set():
            _log("world: no shutdown acknowledgement (result already printed)")
        # Let the clients close their sessions while the router is still up (bounded).
        gone_deadline = time.monotonic() + ACK_TIMEOUT
        while time.monotonic() < gone_deadline:
            with alive_lock:
                if not alive:
                    break
            time.sleep(0.005)
        live_sub.undeclare()
        sub.undeclare()
        return 0
    finally:
        session.close()
        disarm.set()


# --------------------------------------------------------------------------------------------------- parent


@dataclass
class FloorRun:
    """What one bench did: the rate, the world's report, and every process it started (all reaped)."""

    ticks_per_s: float
    report: dict
    pids: list[int]
    returncodes: list[int | None]


def _reap(procs: list[subprocess.Popen], grace: float = 3.0) -> None:
    """Terminate whatever still runs, then kill after ``grace`` s; by pid (Popen), never by name."""
    for p in procs:
        if p.poll() is None:
            try:
                p.terminate()
            except ProcessLookupError:
                pass
    end = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
    for p in procs:
        try:
            p.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - a process that ignores SIGKILL
            pass


def _tail(path: Path, n: int = 1500) -> str:
    try:
        return path.read_text(errors="replace")[-n:]
    except OSError:
        return ""


def run_floor(
    n_robots: int,
    *,
    seconds: float = 3.0,
    relay: bool = True,
    timeout: float = 60.0,
    express: bool = DEFAULT_EXPRESS,
    handler: str = DEFAULT_CLIENT_HANDLER,
    world_handler: str = DEFAULT_WORLD_HANDLER,
    warmup: int = DEFAULT_WARMUP,
) -> FloorRun:
    """Start the world, the relay (unless ``relay=False``) and ``n_robots`` robots; measure; reap everything."""
    if n_robots < 1:
        raise ValueError("n_robots must be >= 1")
    if handler not in CLIENT_HANDLERS or world_handler not in WORLD_HANDLERS:
        raise ValueError(f"handler in {CLIENT_HANDLERS}, world_handler in {WORLD_HANDLERS}")
    run = uuid.uuid4().hex
    port = zconf.free_port(HOST)
    start = time.monotonic()
    deadline = start + timeout
    child_timeout = timeout + 5.0  # the parent gives up first; a child's own watchdog is the backstop
    base = [sys.executable, "-m", "experiments.bench_floor", "--run", run, "--port", str(port)]
    base += ["--timeout", str(child_timeout), "--express" if express else "--no-express"]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_REPO_ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    tmp = Path(tempfile.mkdtemp(prefix="bench_floor_"))
    procs: list[subprocess.Popen] = []
    names: list[str] = []
    files = []

    def spawn(name: str, extra: list[str]) -> subprocess.Popen:
        out = open(tmp / f"{name}.out", "wb")
        err = open(tmp / f"{name}.err", "wb")
        files.extend([out, err])
        p = subprocess.Popen(
            base + extra, stdout=out, stderr=err, stdin=subprocess.DEVNULL, cwd=_REPO_ROOT, env=env
        )
        procs.append(p)
        names.append(name)
        return p

    try:
        world = spawn(
            "world",
            ["--role", "world", "--n", str(n_robots), "--seconds", str(seconds), "--warmup", str(warmup),
             "--world-handler", world_handler] + ([] if relay else ["--no-relay"]),
        )
        # Clients started before the router listens retry only after ~1 s: wait (bounded) for the world.
        while LISTENING not in _tail(tmp / "world.out", 100):
            if world.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"world never listened (rc {world.poll()}): {_tail(tmp / 'world.err')}")
            time.sleep(0.01)
        if relay:
            spawn("relay", ["--role", "relay", "--n", str(n_robots), "--handler", handler])
        for i in range(n_robots):
            spawn(f"robot{i}", ["--role", "robot", "--id", str(i), "--handler", handler]
                  + ([] if relay else ["--no-relay"]))

        while world.poll() is None:
            for name, p in zip(names, procs):
                if p.poll() not in (None, 0):
                    raise RuntimeError(f"{name} exited with {p.returncode}: {_tail(tmp / (name + '.err'))}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"bench did not finish within {timeout} s: {_tail(tmp / 'world.err')}")
            time.sleep(0.05)
        lines = [ln for ln in _tail(tmp / "world.out", 100_000).splitlines() if ln.startswith("{")]
        if world.returncode != 0 or not lines:
            raise RuntimeError(f"world exited with {world.returncode}: {_tail(tmp / 'world.err')}")
        report = json.loads(lines[-1])
        # The clients finish before the world (it waits for their tokens to go); give stragglers a moment.
        for name, p in zip(names, procs):
            try:
                p.wait(timeout=max(0.5, min(10.0, deadline - time.monotonic())))
            except subprocess.TimeoutExpired:
                _log(f"{name} (pid {p.pid}) still running after the world exited; terminating")
                break
    finally:
        _reap(procs)
        for f in files:
            f.close()
        shutil.rmtree(tmp, ignore_errors=True)
    return FloorRun(float(report["ticks_per_s"]), report, [p.pid for p in procs], [p.returncode for p in procs])


def measure_floor(n_robots: int, *, seconds: float = 3.0, relay: bool = True, timeout: float = 60.0,
                  **options) -> float:
    """Ticks per second of the bare barrier with ``n_robots`` robots; starts and reaps all processes.

    ``options`` go to :func:`run_floor` (``express``, ``handler``, ``world_handler``, ``warmup``).
    """
    rate = run_floor(n_robots, seconds=seconds, relay=relay, timeout=timeout, **options).ticks_per_s
    if not (rate > 0 and math.isfinite(rate)):
        raise RuntimeError(f"bench produced no rate ({rate})")
    return rate


# --------------------------------------------------------------------------------------------------- CLI


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.bench_floor", description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 16, 64], help="robot counts for the table")
    ap.add_argument("--seconds", type=float, default=3.0, help="measured duration per run")
    ap.add_argument("--timeout", type=float, default=120.0, help="deadline per run (startup included)")
    ap.add_argument("--warmup", type=int, default=DEFAULT_WARMUP, help="ticks before measuring")
    ap.add_argument("--express", action=argparse.BooleanOptionalAction, default=DEFAULT_EXPRESS)
    ap.add_argument("--handler", choices=CLIENT_HANDLERS, default=DEFAULT_CLIENT_HANDLER,
                    help="how robots and relay receive samples")
    ap.add_argument("--world-handler", choices=WORLD_HANDLERS, default=DEFAULT_WORLD_HANDLER,
                    help="how the world receives barrier completions")
    ap.add_argument("--no-relay", action="store_true", help="only the variant where robots reply to the world")
    ap.add_argument("--relay-only", action="store_true", help="only the variant with the relay hop")
    # Internal: one role of one run (started by run_floor).
    ap.add_argument("--role", choices=("world", "robot", "relay"), help=argparse.SUPPRESS)
    ap.add_argument("--run", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--id", type=int, default=0, help=argparse.SUPPRESS)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.role:
        try:
            return {"world": _role_world, "robot": _role_robot, "relay": _role_relay}[args.role](args)
        except Exception as exc:  # a role's failure: say what, exit non-zero (the parent reports it)
            _log(f"{args.role} failed: {type(exc).__name__}: {exc}")
            return 1
    variants = [("with relay", True), ("no relay", False)]
    if args.no_relay:
        variants = [v for v in variants if not v[1]]
    if args.relay_only:
        variants = [v for v in variants if v[1]]
    opts = dict(express=args.express, handler=args.handler, world_handler=args.world_handler,
                warmup=args.warmup)
    print(f"bare Zenoh lockstep floor: {args.seconds:g} s per run, warm-up {args.warmup} ticks, "
          f"express={args.express}, handlers: clients={args.handler} world={args.world_handler}")
    header = f"{'robots':>6} " + " ".join(f"{'ticks/s (' + name + ')':>22}" for name, _ in variants)
    print(header)
    for n in args.robots:
        cells = []
        for _, relay in variants:
            try:
                rate = measure_floor(n, seconds=args.seconds, relay=relay, timeout=args.timeout, **opts)
                cells.append(f"{rate:>22,.0f}")
            except Exception as exc:
                print(f"  {n} robots, relay={relay}: {type(exc).__name__}: {exc}", file=sys.stderr)
                cells.append(f"{'failed':>22}")
        print(f"{n:>6} " + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
