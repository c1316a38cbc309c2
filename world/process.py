"""The world process: the true maze, the lockstep clock, move arbitration, metrics, Rerun, artifacts.

A thin Zenoh shell around the tick every engine plays (:class:`swarm.lockstep.Lockstep` over
:class:`world.core.World`). world is the authority of the run's configuration
(swarm.config): once everyone has joined it merges the radio settings netem was given by hand, writes
``config.json`` and sends each process its part with tick 0 (netem's in ``pos``, each robot's in its ``obs``).

Tick t (DESIGN section 3): publish ``pos`` (for netem) and ``obs/K`` to every live robot (with netem's
deliveries for it, copied unopened); wait for netem's ``flush`` of t, which carries every live robot's intent
and the next deliveries; arbitrate; publish tick t + 1 first (so robots work while we write), then record the
tick.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import queue
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import zenoh

from swarm import protocol as P
from swarm.config import ConfigError, RunConfig, load_config_maze
from swarm.run_flags import merge_radio, radio_from_given
from swarm.lockstep import Lockstep, run_summary
from swarm.transport import probe
from swarm.transport.access import open_secrets, robot_user
from swarm.transport.runtime import Fatal, Presence, install_sigterm, log, open_session, publisher, wait_matching
from world.artifacts import PARTIAL_RECORDING, RECORDING, RunFiles, incomplete, write_failure
from world.maze import Maze
from world.metrics import metric_columns

ROLE = "world"
LINK_VIEW_MAX = 16  # draw radio links for teams up to this size (64 robots would be 2016 segments a tick)
RECORDED_COMM = ("sent", "delivered", "dropped_range", "dropped_loss")


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("mazeswarm", "eclipse-zenoh", "numpy", "msgpack", "rerun-sdk"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


class WorldNode:
    """The long-lived half of world: its Zenoh publishers and subscribers, presence and id claims. It plays
    episode after episode through the same processes (a :class:`WorldLoop` each); callbacks go to the current
    episode and a message of another episode is dropped and counted."""

    def __init__(self, session: zenoh.Session, keys: P.Keys, robots: int, secrets=None) -> None:
        self.session, self.keys, self.n = session, keys, robots
        self.flush_limit = P.team_message_limit(robots)  # a flush carries every robot's deliveries
        self.secrets = secrets  # swarm.transport.access.Secrets with --auth: a claimed id comes with its credentials
        self.lock = threading.Lock()
        self.episode: WorldLoop | None = None  # the episode being played, if any
        self.started = False  # the first episode started: no more id claims
        self.dropped = {"bad": 0, "stale": 0, "impostor": 0}  # over the node's life; episodes report deltas
        self.pub_obs = [publisher(session, keys.obs(k)) for k in range(robots)]
        self.pub_pos = publisher(session, keys.pos)
        self.pub_done = publisher(session, keys.done)
        self.pub_cut = publisher(session, keys.cut)
        self.subs = [session.declare_subscriber(keys.flush, self._on_flush)]
        self.claimed: dict[str, int] = {}  # Zenoh session id -> robot id handed out (robots started with --id auto)
        self.queryable = session.declare_queryable(keys.claim, self._on_claim)
        self.probe = probe.from_env(ROLE)  # benchmarks: this process's CPU over a window of ticks

    @property
    def publishers(self) -> list[zenoh.Publisher]:
        return [*self.pub_obs, self.pub_pos, self.pub_cut]

    def _on_flush(self, sample: zenoh.Sample) -> None:
        try:
            f = P.decode_flush(sample.payload.to_bytes(), self.flush_limit)
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            ep = self.episode
            if ep is None or f.e != ep.e or not ep.started or f.t != ep.world.t or ep.finished.is_set():
                self.dropped["stale"] += 1
            else:
                ep.on_flush(f)

    def _on_claim(self, query: zenoh.Query) -> None:
        """``--id auto``: hand out the lowest id not yet claimed (the same one again if a robot asks twice)."""
        who = query.payload.to_bytes().decode(errors="replace")[:64] if query.payload is not None else ""
        with self.lock:
            k = self.claimed.get(who)
            if k is None:
                free = sorted(set(range(self.n)) - set(self.claimed.values()))
                if not free or self.started:
                    query.reply_err(P.pack({"v": P.VERSION, "error": "no free robot id"}))
                    return
                k = self.claimed[who] = free[0]
        pw = pair = None
        try:
            if self.secrets is not None:
                pw = self.secrets.password(robot_user(k))
                pair = self.secrets.key_pair(robot_user(k)) if self.secrets.has_tls else None
        except ValueError as e:
            log(ROLE, f"cannot hand out robot {k}: {e}")
            query.reply_err(P.pack({"v": P.VERSION, "error": "no credentials for that robot"}))
            return
        query.reply(self.keys.claim, P.encode_claim(k, pw, *(pair or (None, None))))

    def on_presence(self, role: str, k: int | None, alive: bool) -> None:
        """A liveliness token came or went: a robot that leaves during an episode leaves that episode."""
        if alive or not self.started:
            return
        with self.lock:
            ep = self.episode
        if ep is None:
            return
        if role == "robot" and k is not None:
            ep.robot_left(k)
        elif role == "netem":
            ep.fail("netem left the run")

    def shutdown(self, e: int) -> None:
        """No more episodes: netem and the robots exit."""
        self.pub_done.put(P.encode_done(0, "shutdown", e=max(e, 0), more=False))


class WorldLoop:
    """One episode: the lockstep state machine driven from Zenoh callbacks (the node's lock; the last message
    of a tick advances it)."""

    def __init__(self, node: WorldNode, e: int, maze: Maze, cfg: RunConfig, files: RunFiles, recorder,
                 more: bool = False, tolerate: bool = False) -> None:
        """``more``: another episode may follow (told to netem and the robots in ``done``); ``tolerate``: a robot
        that leaves during the episode leaves it (``--tolerate-robot-failures``) instead of failing it at once."""
        self.node, self.e, self.cfg, self.files, self.recorder, self.more = node, e, cfg, files, recorder, more
        self.tolerate = tolerate
        self.lock = node.lock
        self.maze = maze
        self.n = cfg.robots
        # The tick itself (what each robot senses, arbitration, metrics rows, the end) is swarm.lockstep's, as
        # in the simulator and the env; this class plays it through Zenoh.
        self.lockstep = Lockstep(cfg, maze, keep=False)
        self.world = self.lockstep.world
        self.walls_rows = maze.walls.tolist()  # each observation reads its cell's walls: Python ints, not numpy
        self.finished = threading.Event()
        self.error: str | None = None
        self.intents: dict[int, int] = {}
        self.deliveries: dict[int, bytes] = {}  # netem's opaque blobs for the next tick, per robot
        self.links = b""  # netem's link states of the tick (drawn in the recording for small teams)
        self.flushed: dict[str, int] | None = None
        self.dropped_at_start = dict(node.dropped)
        self.last_progress = time.monotonic()
        self.started = False
        self.reason = ""
        # Real-time clock: tick k runs in [t_start + k * tick_s, t_start + (k + 1) * tick_s); callbacks only
        # arbitrate, the main thread publishes each tick on its boundary and cuts late robots off.
        self.realtime = cfg.clock == "realtime"
        self.tick_s = cfg.tick_ms / 1000.0
        self.pending_publish = False  # arbitration done, the next tick waits for its boundary
        self.cut_sent = False
        self.obs_sent_at = 0.0
        self.latencies_ms: list[float] = []  # obs published -> flush received, per tick
        self.missed_by_robot: dict[int, int] = {}
        self.overruns = 0
        self.t_start = 0.0
        self.writer: queue.SimpleQueue = queue.SimpleQueue()
        self.writer_thread = threading.Thread(target=self._write_guarded, name="writer", daemon=True)
        self.writer_thread.start()

    @property
    def dropped(self) -> dict[str, int]:
        """Messages world dropped during this episode, by reason."""
        return {k: v - self.dropped_at_start.get(k, 0) for k, v in self.node.dropped.items()}

    # -- callbacks (Zenoh threads, under the node's lock) ----------------------------------------------------
    def on_flush(self, f: P.Flush) -> None:
        self.latencies_ms.append((time.monotonic() - self.obs_sent_at) * 1e3)
        self.flushed = f.stats
        self.intents = {k: m for k, m in f.intents.items() if k < self.n and self.world.alive[k]}
        self.deliveries = f.deliveries
        self.links = f.links
        self._maybe_advance()

    def robot_left(self, k: int) -> None:
        """A robot's liveliness token vanished: its process ended, or it stopped answering (hung) for the link
        lease. It fails the episode at once, or with ``tolerate`` it leaves (its visits stay covered)."""
        with self.lock:
            if self.finished.is_set() or not 0 <= k < self.n or not self.world.alive[k]:
                return
            self.world.fail(k)
            if not self.tolerate:
                self.error = (f"robot {k} stopped answering at tick {self.world.t}: its Zenoh link closed (the "
                              f"process ended, or hung longer than the link lease); --tolerate-robot-failures "
                              f"lets the others go on")
                self.node.pub_done.put(P.encode_done(self.world.t, "error", e=self.e, more=False))
                self.finished.set()
                return
            log(ROLE, f"robot {k} left the run at tick {self.world.t}")
            if not self.world.alive.any():
                self._finish("all robots failed")
            else:
                self._maybe_advance()

    # -- the tick ------------------------------------------------------------------------------------------
    def start(self) -> None:
        with self.lock:
            self.started = True
            self.t_start = time.monotonic()
            self._record(self.lockstep.first_row)
            self._publish_tick()

    def _publish_tick(self) -> None:
        w, node, e = self.world, self.node, self.e
        node.probe.tick(w.t)
        cells = w.live_cells()
        first = w.t == 0  # the episode's first tick carries each process's part of the configuration
        node.pub_pos.put(P.encode_pos(w.t, cells, self.netem_setup() if first else None, e=e))
        H, W = w.maze.walls.shape
        empty, deliveries = P.EMPTY_DELIVERIES, self.deliveries
        setups = [P.RobotSetup(**s) for s in self.cfg.robot_setups()] if first else None
        sightings, walls, encode = self.lockstep.sightings, self.walls_rows, P.encode_obs_fields
        t, n = w.t, self.n
        for k, (x, y) in cells.items():
            seen = sightings(k)
            node.pub_obs[k].put(encode(t, k, x, y, walls[y][x], W, H, n, e, deliveries.get(k, empty),
                                       setups[k] if first else None, seen))
        self.deliveries = {}
        self.cut_sent = False
        self.obs_sent_at = self.last_progress = time.monotonic()

    def netem_setup(self) -> P.NetemSetup:
        walls = self.maze.walls.tobytes() if self.cfg.radio.loss_model == "walls" else None
        return P.NetemSetup(**self.cfg.netem_setup(walls))

    def _maybe_advance(self) -> None:
        w = self.world
        if self.flushed is None:
            return
        comm, intents = self.flushed, self.intents
        self.flushed, self.intents = None, {}
        missed = [k for k in w.live_cells() if k not in intents]
        sent_from = w.positions.copy() if self.recorder is not None and self.n <= LINK_VIEW_MAX else None
        for k in missed:  # only on the real-time clock: a late robot stays in place
            self.missed_by_robot[k] = self.missed_by_robot.get(k, 0) + 1
        res = self.lockstep.arbitrate(intents)
        end = self.lockstep.end()
        if end is not None:
            self._finish(end)
        elif self.realtime:
            self.pending_publish = True
        else:
            self._publish_tick()
        self._record(self.lockstep.row(res, comm, len(missed)), comm,
                     (sent_from, self.links) if sent_from is not None else None)

    def _record(self, row: dict, comm: dict[str, int] | None = None, links=None) -> None:
        """Hand the tick to the writer thread: files and Rerun are written while robots compute the next."""
        w = self.world
        comm = {} if comm is None else comm
        self.writer.put((row, w.live_cells(), w.positions.copy(), w.alive.copy(),
                         w.visited.copy() if self.recorder is not None else None, w.coverage, w.overlap, comm,
                         links))

    def _write_loop(self) -> None:
        while (item := self.writer.get()) is not None:
            row, cells, positions, alive, visited, coverage, overlap, comm, links = item
            self.files.tick(row, cells)
            if self.recorder is not None and links is not None:
                segments, delivered = link_segments(links[0], links[1], self.n)
                # Links of the messages sent at tick t - 1, drawn at tick t with the tick's other results.
                self.recorder.log_links(row["tick"], segments, delivered)
            if self.recorder is not None:
                self.recorder.log_tick(row["tick"], positions, alive, visited, coverage, overlap,
                                       {k: comm.get(f"msgs_{k}", 0) for k in RECORDED_COMM})

    def _write_guarded(self) -> None:
        """The writer thread: a write that fails (a full disk, a broken recorder) fails the episode at once,
        naming the file and the error, and the thread keeps taking ticks so :meth:`drain` still returns."""
        try:
            self._write_loop()
        except Exception as e:  # noqa: BLE001 - any writer error fails the run; none may pass silently
            message = write_failure(e, self.files.out)
            self.fail(message)
            with self.lock:  # also when the episode had just finished: its last ticks are not on disk
                self.error = self.error or message
            while self.writer.get() is not None:
                pass

    def drain(self) -> None:
        """Wait until every recorded tick is on disk (call after the run finished, so no tick follows)."""
        with self.lock:
            self.writer.put(None)
        self.writer_thread.join()

    def clock_step(self) -> None:
        """Real-time clock, called often by the main thread: publish ticks on their boundaries, cut deadlines."""
        with self.lock:
            if self.finished.is_set():
                return
            now = time.monotonic()
            boundary = self.t_start + self.world.t * self.tick_s
            if self.pending_publish and now >= boundary:
                if now > boundary + 0.5 * self.tick_s:
                    self.overruns += 1
                self.pending_publish = False
                self._publish_tick()
            elif (not self.pending_publish and not self.cut_sent and self.flushed is None
                  and now >= boundary + 0.8 * self.tick_s):
                # The deadline: netem flushes with what arrived; robots that missed it stay in place.
                self.cut_sent = True
                self.node.pub_cut.put(P.encode_cut(self.world.t, e=self.e))

    def _finish(self, reason: str) -> None:
        if not self.finished.is_set():
            self.reason = reason
            self.node.pub_done.put(P.encode_done(self.world.t, reason, e=self.e, more=self.more))
            self.finished.set()

    def fail(self, message: str) -> None:
        with self.lock:
            self._fail(message)

    def _fail(self, message: str) -> None:
        """(Under the lock.)"""
        if not self.finished.is_set():
            self.error = message
            # After a failed episode nothing more is played here: everyone ends (a persistent swarm restarts).
            self.node.pub_done.put(P.encode_done(self.world.t, "error", e=self.e, more=False))
            self.finished.set()

    def fail_if_stalled(self, args: argparse.Namespace) -> bool:
        """Fail the episode if its tick has waited longer than world waits for it (:func:`tick_limit`); the
        main thread's watch. Read under the lock: the callback that arbitrates a tick advances the tick first
        and stamps its progress only once it has published the next, so outside the lock a tick 0 that took
        longer than a later tick may (a large team's, every agent built) looked like a stalled tick 1, and the
        run failed just as tick 1 went out (the robots then took the 'done' before their tick-1 observation,
        and dropped that as stale)."""
        with self.lock:
            limit = tick_limit(args, self.world.t)
            if self.finished.is_set() or time.monotonic() - self.last_progress <= limit:
                return False
            self._fail(f"tick {self.world.t} stalled for {limit:g} s waiting for {self.missing()}")
            return True

    def missing(self) -> str:
        return "netem's flush (it waits for every live robot's batch)"


def link_segments(positions: np.ndarray, links: bytes, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Segments between robots that had a radio link in a tick (delivered, or in range but lost).

    Out-of-range pairs are not drawn: under CORE's range model there is no link between them.
    """
    if len(links) != n * n:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=bool)
    code = np.frombuffer(links, dtype=np.uint8).reshape(n, n)
    iu, ju = _pairs(n)  # the pairs i < j, row by row (as np.nonzero of the upper triangle lists them)
    both = np.maximum(code[iu, ju], code[ju, iu])  # one segment per pair: delivered in either direction wins
    keep = both >= P.LINK_LOST
    i, j = iu[keep], ju[keep]
    centres = positions.astype(float) + 0.5
    segments = np.stack([centres[i], centres[j]], axis=1)
    return segments, both[keep] == P.LINK_DELIVERED


@functools.lru_cache(maxsize=8)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def fetch_netem_stats(session: zenoh.Session, keys: P.Keys, e: int = 0, timeout: float | None = None,
                      robots: int = 0) -> dict | None:
    """netem's final statistics of episode ``e`` (None if it does not answer for that episode). Its link
    table has a row per pair of the ``robots``: the reply's size bound, and by default the wait (5 s, and 1 s
    per 1,000 pairs: at 64 robots netem builds the table in ~50 ms of CPU, many times that on a loaded
    machine), grow with it."""
    if timeout is None:
        timeout = 5.0 + robots * robots / 1000
    for reply in session.get(keys.netem_stats, timeout=timeout):
        try:
            body = P.unpack_map(reply.ok.payload.to_bytes(), "netem stats", P.team_message_limit(robots))
        except Exception:  # an error reply or garbage: the summary says the stats are missing
            continue
        if body.get("e", 0) == e:
            return body
    return None


def netem_given_radio(session: zenoh.Session, keys: P.Keys, deadline: float) -> tuple[dict, int | None]:
    """The radio settings netem was given by hand (``netem/hello``), and its ``--robots``; asked until the
    deadline, since netem's queryable may still be on its way when its liveliness token arrives."""
    while True:
        for reply in session.get(keys.netem_hello, timeout=max(0.1, min(2.0, deadline - time.monotonic()))):
            try:
                return P.decode_hello(reply.ok.payload.to_bytes())
            except (P.ProtocolError, AttributeError):  # an error reply or garbage: ask again
                continue
        if time.monotonic() > deadline:
            raise Fatal("netem did not answer netem/hello (its radio settings) in time")
        time.sleep(0.05)


def settle_config(cfg: RunConfig, world_radio: dict, netem_radio: dict, netem_robots: int | None) -> RunConfig:
    """The configuration with netem's radio settings merged in (swarm.run_flags.merge_radio).

    Raises:
        Fatal: netem was given a setting world was given differently, or another team size.
    """
    if netem_robots is not None and netem_robots != cfg.robots:
        raise Fatal(f"netem was started for {netem_robots} robots (--robots), the run has {cfg.robots}")
    if not netem_radio:
        return cfg
    try:
        merged = merge_radio(world_radio, netem_radio)
        return cfg.with_radio(radio_from_given(merged, cfg.tick_ms))
    except ConfigError as e:
        raise Fatal(str(e)) from None


def record_config(cfg: RunConfig, run_id: str, record: bool) -> dict:
    """What ``config.json`` holds: the configuration, and beside it the run's id, recording and versions."""
    return {**cfg.to_json(), "run_id": run_id, "record": record, "versions": versions()}


@dataclass(frozen=True)
class Order:
    """One episode to play: its configuration, the radio settings world itself was given (all of them with
    ``--config``; netem's must not contradict them), where its files go, and whether to record it."""

    cfg: RunConfig
    world_radio: dict
    out: Path
    record: bool


def run(args: argparse.Namespace, orders: Iterable[Order], robots: int, conf: zenoh.Config,
        report: Callable[[dict], None] | None = None) -> int:
    """Play ``orders`` one after another through one set of processes (netem and ``robots`` robots).

    One order (``--config`` or the run flags): the processes exit after it, as they always did. With
    ``report`` (``--serve``: a persistent swarm, swarm.launch.Swarm), each episode's outcome is reported
    (``{"episode": e, "ok": bool, "error": str|None}``) and another may follow; the end of ``orders`` ends
    everyone. A failed episode ends the swarm (its launcher starts a new one).
    """
    keys = P.Keys(args.run_id)
    stop = install_sigterm()
    persistent = report is not None
    if args.web_port is not None:
        serve_web_viewer(args)
    played: list[Order] = []  # the episodes whose files are complete: a close that times out may pass then

    def unfinished() -> str | None:
        if not played:
            return "no episode was played"
        return next((f"{o.out}: {why}" for o in played if (why := incomplete(o.out, o.record)) is not None), None)

    with open_session(conf, ROLE, unfinished) as session:
        node = WorldNode(session, keys, robots, open_secrets(args.auth) if args.auth else None)
        token = session.liveliness().declare_token(keys.alive("world"))
        presence = Presence(session, keys, node.on_presence)
        wanted = {("netem", None)} | {("robot", k) for k in range(robots)}
        deadline = time.monotonic() + args.join_timeout
        presence.wait_for(wanted, deadline)
        netem_radio, netem_robots = netem_given_radio(session, keys, deadline)
        wait_matching(node.publishers, deadline, "world")
        log(ROLE, f"all {robots} robots and netem joined; run {args.run_id} starts")
        if persistent:
            report({"ready": True})
        e = -1
        mazes: dict[str, Maze] = {}
        try:
            for e, order in enumerate(orders):
                if stop.is_set():
                    raise Fatal("interrupted")
                missing = wanted - presence.present
                if missing:
                    raise Fatal("the swarm lost " + ", ".join(f"{r}{'' if i is None else f' {i}'}"
                                                            for r, i in sorted(missing, key=str)))
                try:
                    cfg = settle_config(order.cfg, order.world_radio, netem_radio, netem_robots)
                    if cfg.robots != robots:
                        raise Fatal(f"the episode has {cfg.robots} robots, this swarm {robots}")
                    maze = mazes.get(cfg.maze_id) or mazes.setdefault(cfg.maze_id, load_config_maze(cfg))
                except ConfigError as err:
                    raise Fatal(str(err)) from None
                summary, error = play(args, node, e, cfg, maze, order, more=persistent, stop=stop)
                if persistent:
                    report({"episode": e, "ok": error is None, "error": error})
                if error is not None:
                    raise Fatal(error)
                played.append(order)
                if persistent and summary.get("failed"):
                    raise Fatal("robots failed during the episode: " + ", ".join(summary["failed"]))
                log(ROLE, f"episode {e} done at tick {summary['ticks']} ({summary['end']}), "
                          f"{summary['ticks_per_s']} ticks/s, cpu {time.process_time():.2f} s")
        finally:
            if persistent:
                node.shutdown(e)
            presence.undeclare()
            token.undeclare()
    return 0


def play(args: argparse.Namespace, node: WorldNode, e: int, cfg: RunConfig, maze: Maze, order: Order,
         more: bool, stop: threading.Event) -> tuple[dict, str | None]:
    """Play one episode through the node; returns (its summary, the error that ended it or None). Its files
    are complete on return, the summary included."""
    files = RunFiles(order.out, metric_columns(cfg.periods))
    recorder = None
    try:
        files.config(record_config(cfg, args.run_id, order.record))
        if order.record:
            from world.recording import Recorder  # rerun costs ~0.3 s to import: only when recording

            recorder = Recorder(maze.walls, cfg.robots, path=order.out / PARTIAL_RECORDING,
                                recording_id=f"{args.run_id}-{e}" if more else args.run_id, maze_name=maze.name,
                                grpc_port=args.grpc_port, bind_ip=args.viewer_bind)
        loop = WorldLoop(node, e, maze, cfg, files, recorder, more=more, tolerate=args.tolerate_robot_failures)
        with node.lock:
            node.episode, node.started = loop, True
        loop.start()
        while not loop.finished.wait(0.002 if loop.realtime else 0.05):
            if loop.realtime:
                loop.clock_step()
            if stop.is_set():
                loop.fail("interrupted")
            else:
                loop.fail_if_stalled(args)
        wall = time.monotonic() - loop.t_start
        with loop.lock:  # the callback that finished the run still holds it while it queues the last tick
            summary = build_summary(loop, cfg, args.run_id, wall)
            node.episode = None
        loop.drain()
        netem = fetch_netem_stats(node.session, node.keys, e, robots=cfg.robots) if loop.error is None else None
        if netem is not None:
            summary["comm"] = netem.get("totals", {})
            summary["links"] = netem.get("links", [])
            summary["netem_dropped"] = netem.get("dropped", {})
            summary["netem_radio"] = netem.get("profile")
            if netem.get("profile") != cfg.radio.to_dict():  # cannot happen: netem runs by the setup
                loop.error = "netem reports a radio other than the run's configuration"
        elif loop.error is None:
            loop.error = "netem did not answer netem/stats for the episode"
        if loop.error is not None:
            summary["error"] = loop.error
        why = suspect(summary, cfg)
        if why is not None:
            summary["suspect"] = why
            log(ROLE, f"results are suspect: {why}")
        files.summary(summary)
        if args.linger and recorder is not None:
            recorder.flush()
            log(ROLE, f"run over; serving the live viewer {args.linger:g} s more")
            stop.wait(args.linger)
        return summary, loop.error
    finally:
        files.close()
        if recorder is not None:
            recorder.close()
            # Complete now (footer written): only a complete recording carries the final name.
            os.replace(order.out / PARTIAL_RECORDING, order.out / RECORDING)


def tick_limit(args: argparse.Namespace, t: int) -> float:
    """How long world waits for tick ``t``. Tick 0 also waits the join timeout: every robot builds its agent
    then (its strategy's imports included, about half a second of CPU each), so 128 robots on 2 loaded cores
    take longer than any one later tick."""
    return args.tick_timeout + (args.join_timeout if t == 0 else 0.0)


def serve_web_viewer(args: argparse.Namespace) -> None:
    """Serve Rerun's web viewer; it streams the run live from the recorder's gRPC server."""
    import urllib.parse

    import rerun as rr

    rr.serve_web_viewer(web_port=args.web_port, open_browser=False)
    grpc = f"rerun+http://{args.viewer_host}:{args.grpc_port}/proxy"
    log(ROLE, f"live viewer: http://{args.viewer_host}:{args.web_port}/?url={urllib.parse.quote(grpc, safe='')}")


def suspect(summary: dict, cfg: RunConfig) -> str | None:
    """Why a run's results cannot be trusted, or None: world or netem dropped messages that no process of the
    run sends in a healthy run (garbage, a sender speaking for another robot, and in lockstep any message out
    of turn: a forged ``flush`` or batch that got there first can have driven the run). With authentication
    and access control Zenoh refuses such messages before they arrive, so this flags runs without them
    (``--no-auth``) that someone else spoke in, and bugs."""
    kinds = ("bad", "impostor") if cfg.clock == "realtime" else ("bad", "impostor", "stale")  # late = stale
    seen = []
    for who in ("world", "netem"):
        counts = summary.get(f"{who}_dropped") or {}
        seen += [f"{who} dropped {counts[k]} {k}" for k in kinds if counts.get(k)]
    if not seen:
        return None
    return ", ".join(seen) + " messages: something outside the run spoke on its keys"


def build_summary(loop: WorldLoop, cfg: RunConfig, run_id: str, wall: float) -> dict:
    """summary.json of an episode: every engine's part (swarm.lockstep.run_summary) and what only the
    processes have (messages world dropped, tick latencies, missed deadlines, overruns)."""
    s = run_summary(cfg, loop.world, run_id, wall, loop.reason or "error")
    s["world_dropped"] = dict(loop.dropped)
    lat = np.array(loop.latencies_ms) if loop.latencies_ms else np.zeros(1)
    # Measured per-tick latency: observation published -> netem's flush received (both clocks).
    s["tick_latency_ms"] = {"p50": round(float(np.percentile(lat, 50)), 3),
                            "p95": round(float(np.percentile(lat, 95)), 3), "max": round(float(lat.max()), 3)}
    s["missed_deadlines"] = sum(loop.missed_by_robot.values())
    s["missed_by_robot"] = {str(k): v for k, v in sorted(loop.missed_by_robot.items())}
    s["tick_overruns"] = loop.overruns
    return s
