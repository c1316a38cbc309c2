"""The world process: the true maze, the lockstep clock, move arbitration, metrics, Rerun, artifacts.

A thin Zenoh shell around :class:`world.core.World`. world is the authority of the run's configuration
(swarm.config): once everyone has joined it merges the radio settings netem was given by hand, writes
``config.json`` and sends each process its part with tick 0 (netem's in ``pos``, each robot's in its ``obs``).

Tick t (DESIGN section 3): publish ``pos`` (for netem) and ``obs/K`` to every live robot (with netem's
deliveries for it, copied unopened); wait for netem's ``flush`` of t, which carries every live robot's intent
and the next deliveries; arbitrate; publish tick t + 1 first (so robots work while we write), then record the
tick.
"""

from __future__ import annotations

import argparse
import platform
import queue
import threading
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import zenoh

from swarm import protocol as P
from swarm.config import ConfigError, RunConfig, merge_radio, radio_from_given
from swarm.transport.access import Secrets, robot_user
from swarm.transport.runtime import Fatal, Presence, install_sigterm, log, publisher, wait_matching
from world.artifacts import RunFiles
from world.core import World
from world.maze import Maze
from world.metrics import metrics_row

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


class WorldLoop:
    """Lockstep state machine driven from Zenoh callbacks (one lock; the last message of a tick advances it)."""

    def __init__(self, session: zenoh.Session, keys: P.Keys, maze: Maze, cfg: RunConfig, files: RunFiles,
                 recorder, secrets=None) -> None:
        self.session, self.keys, self.cfg, self.files, self.recorder = session, keys, cfg, files, recorder
        self.secrets = secrets  # swarm.transport.access.Secrets with --auth: a claimed id comes with its credentials
        self.maze = maze
        self.n = cfg.robots
        self.max_ticks = cfg.max_ticks
        self.world = World(maze, list(cfg.starts))
        self.lock = threading.Lock()
        self.finished = threading.Event()
        self.error: str | None = None
        self.intents: dict[int, int] = {}
        self.deliveries: dict[int, bytes] = {}  # netem's opaque blobs for the next tick, per robot
        self.links = b""  # netem's link states of the tick (drawn in the recording for small teams)
        self.flushed: dict[str, int] | None = None
        self.dropped = {"bad": 0, "stale": 0, "impostor": 0}
        self.last_progress = time.monotonic()
        self.started = False
        self.reason = ""
        self.pub_obs = [publisher(session, keys.obs(k)) for k in range(self.n)]
        self.pub_pos = publisher(session, keys.pos)
        self.pub_done = publisher(session, keys.done)
        self.pub_cut = publisher(session, keys.cut)
        self.subs = [session.declare_subscriber(keys.flush, self._on_flush)]
        self.claimed: dict[str, int] = {}  # Zenoh session id -> robot id handed out (robots started with --id auto)
        self.queryable = session.declare_queryable(keys.claim, self._on_claim)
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
        self.writer_thread = threading.Thread(target=self._write_loop, name="writer", daemon=True)
        self.writer_thread.start()

    # -- callbacks (Zenoh threads) ------------------------------------------------------------------------
    def _on_flush(self, sample: zenoh.Sample) -> None:
        try:
            t, stats, intents, deliveries, links = P.decode_flush(sample.payload.to_bytes())
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if not self.started or t != self.world.t or self.finished.is_set():
                self.dropped["stale"] += 1
            else:
                self.latencies_ms.append((time.monotonic() - self.obs_sent_at) * 1e3)
                self.flushed = stats
                self.intents = {k: m for k, m in intents.items() if k < self.n and self.world.alive[k]}
                self.deliveries = deliveries
                self.links = links
                self._maybe_advance()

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

    def robot_left(self, k: int) -> None:
        """A robot's liveliness token vanished: it leaves the run (its visits stay covered)."""
        with self.lock:
            if self.finished.is_set() or not 0 <= k < self.n or not self.world.alive[k]:
                return
            self.world.fail(k)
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
            self._record(None, {})
            self._publish_tick()

    def _publish_tick(self) -> None:
        w = self.world
        cells = w.live_cells()
        first = w.t == 0  # the episode's first tick carries each process's part of the configuration
        self.pub_pos.put(P.encode_pos(w.t, cells, self.netem_setup() if first else None))
        H, W = w.maze.walls.shape
        empty, deliveries = P.EMPTY_DELIVERIES, self.deliveries
        setup = P.RobotSetup(**self.cfg.robot_setup()) if first else None
        for k, (x, y) in cells.items():
            obs = P.Observation(t=w.t, robot=k, x=x, y=y, walls=int(w.maze.walls[y, x]), width=W, height=H,
                                n_robots=self.n, setup=setup)
            self.pub_obs[k].put(P.encode_obs(obs, deliveries.get(k, empty)))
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
        res = w.step(intents)
        if w.complete and self.cfg.stop_on_coverage:
            self._finish("coverage")
        elif w.t >= self.max_ticks:
            self._finish("max-ticks")
        elif self.realtime:
            self.pending_publish = True
        else:
            self._publish_tick()
        self._record(res, comm, len(missed), (sent_from, self.links) if sent_from is not None else None)

    def _record(self, res, comm: dict[str, int], missed: int = 0, links=None) -> None:
        """Hand the tick to the writer thread: files and Rerun are written while robots compute the next."""
        w = self.world
        self.writer.put((metrics_row(w, res, comm, missed), w.live_cells(), w.positions.copy(), w.alive.copy(),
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
                self.pub_cut.put(P.encode_cut(self.world.t))

    def _finish(self, reason: str) -> None:
        if not self.finished.is_set():
            self.reason = reason
            self.pub_done.put(P.encode_done(self.world.t, reason))
            self.finished.set()

    def fail(self, message: str) -> None:
        with self.lock:
            if not self.finished.is_set():
                self.error = message
                self.pub_done.put(P.encode_done(self.world.t, "error"))
                self.finished.set()

    def missing(self) -> str:
        return "netem's flush (it waits for every live robot's batch)"


def link_segments(positions: np.ndarray, links: bytes, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Segments between robots that had a radio link in a tick (delivered, or in range but lost).

    Out-of-range pairs are not drawn: under CORE's range model there is no link between them.
    """
    if len(links) != n * n:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=bool)
    code = np.frombuffer(links, dtype=np.uint8).reshape(n, n)
    both = np.maximum(code, code.T)  # one segment per pair: delivered in either direction wins
    i, j = np.nonzero(np.triu(both >= P.LINK_LOST, 1))
    centres = positions.astype(float) + 0.5
    segments = np.stack([centres[i], centres[j]], axis=1)
    return segments, both[i, j] == P.LINK_DELIVERED


def fetch_netem_stats(session: zenoh.Session, keys: P.Keys, timeout: float = 5.0) -> dict | None:
    for reply in session.get(keys.netem_stats, timeout=timeout):
        try:
            return P.unpack_map(reply.ok.payload.to_bytes(), "netem stats")
        except Exception:  # an error reply or garbage: the summary says the stats are missing
            return None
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
    """The configuration with netem's radio settings merged in (swarm.config.merge_radio).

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


def run(args: argparse.Namespace, cfg: RunConfig, world_radio: dict, maze: Maze, conf: zenoh.Config) -> int:
    """Serve one run. ``world_radio``: the radio settings world itself was given (all of them with
    ``--config``), which netem's must not contradict."""
    keys = P.Keys(args.run_id)
    out = Path(args.out)
    stop = install_sigterm()
    files = RunFiles(out)
    recorder = None
    if args.record:
        from world.recording import Recorder  # rerun costs ~0.3 s to import: only when recording

        recorder = Recorder(maze.walls, cfg.robots, path=out / "recording.rrd", recording_id=args.run_id,
                            maze_name=maze.name, grpc_port=args.grpc_port, bind_ip=args.viewer_bind)
        if args.web_port is not None:
            serve_web_viewer(args)
    code = 1
    try:
        with zenoh.open(conf) as session:
            loop = WorldLoop(session, keys, maze, cfg, files, recorder,
                             Secrets(Path(args.auth)) if args.auth else None)
            token = session.liveliness().declare_token(keys.alive("world"))

            def on_presence(role: str, k: int | None, alive: bool) -> None:
                if alive or not loop.started:
                    return
                if role == "robot" and k is not None:
                    loop.robot_left(k)
                elif role == "netem":
                    loop.fail("netem left the run")

            presence = Presence(session, keys, on_presence)
            deadline = time.monotonic() + args.join_timeout
            presence.wait_for({("netem", None)} | {("robot", k) for k in range(cfg.robots)}, deadline)
            cfg = loop.cfg = settle_config(cfg, world_radio, *netem_given_radio(session, keys, deadline))
            files.config(record_config(cfg, args.run_id, args.record))
            wait_matching(loop.pub_obs + [loop.pub_pos] + ([loop.pub_cut] if loop.realtime else []), deadline,
                          "world")
            log(ROLE, f"all {cfg.robots} robots and netem joined; run {args.run_id} starts")
            loop.start()
            while not loop.finished.wait(0.002 if loop.realtime else 0.05):
                if loop.realtime:
                    loop.clock_step()
                if stop.is_set():
                    loop.fail("interrupted")
                elif time.monotonic() - loop.last_progress > args.tick_timeout:
                    loop.fail(f"tick {loop.world.t} stalled for {args.tick_timeout:g} s waiting for {loop.missing()}")
            wall = time.monotonic() - loop.t_start
            with loop.lock:  # the callback that finished the run still holds it while it queues the last tick
                summary = build_summary(loop, cfg, args.run_id, wall)
            loop.drain()
            netem = fetch_netem_stats(session, keys) if loop.error is None else None
            if netem is not None:
                summary["comm"] = netem.get("totals", {})
                summary["links"] = netem.get("links", [])
                summary["netem_dropped"] = netem.get("dropped", {})
                summary["netem_radio"] = netem.get("profile")
                if netem.get("profile") != cfg.radio.to_dict():  # cannot happen: netem runs by the setup
                    loop.error = "netem reports a radio other than the run's configuration"
            if loop.error is not None:
                summary["error"] = loop.error
            files.summary(summary)
            if args.linger and recorder is not None:
                recorder.flush()
                log(ROLE, f"run over; serving the live viewer {args.linger:g} s more")
                stop.wait(args.linger)
            presence.undeclare()
            token.undeclare()
            if loop.error is not None:
                raise Fatal(loop.error)
            log(ROLE, f"done at tick {loop.world.t} ({loop.reason}), {loop.world.t / max(wall, 1e-9):.0f} ticks/s, "
                      f"cpu {time.process_time():.2f} s")
            code = 0
    finally:
        files.close()
        if recorder is not None:
            recorder.close()
    return code


def serve_web_viewer(args: argparse.Namespace) -> None:
    """Serve Rerun's web viewer; it streams the run live from the recorder's gRPC server."""
    import urllib.parse

    import rerun as rr

    rr.serve_web_viewer(web_port=args.web_port, open_browser=False)
    grpc = f"rerun+http://{args.viewer_host}:{args.grpc_port}/proxy"
    log(ROLE, f"live viewer: http://{args.viewer_host}:{args.web_port}/?url={urllib.parse.quote(grpc, safe='')}")


def build_summary(loop: WorldLoop, cfg: RunConfig, run_id: str, wall: float) -> dict:
    w = loop.world
    s = w.summary()
    s.update({"run_id": run_id, "strategy": cfg.strategy, "strategy_id": cfg.strategy_id, "maze": cfg.maze,
              "maze_id": cfg.maze_id, "robots": cfg.robots, "loss": cfg.loss, "range": cfg.range, "seed": cfg.seed,
              "max_ticks": cfg.max_ticks, "profile": cfg.profile})
    s["end"] = loop.reason or "error"
    s["wall_s"] = round(wall, 3)
    s["ticks_per_s"] = round(w.t / wall, 1) if wall > 0 else None
    s["world_dropped"] = dict(loop.dropped)
    s["clock"], s["tick_ms"] = cfg.clock, cfg.tick_ms
    s["deterministic"] = cfg.deterministic
    lat = np.array(loop.latencies_ms) if loop.latencies_ms else np.zeros(1)
    # Measured per-tick latency: observation published -> netem's flush received (both clocks).
    s["tick_latency_ms"] = {"p50": round(float(np.percentile(lat, 50)), 3),
                            "p95": round(float(np.percentile(lat, 95)), 3), "max": round(float(lat.max()), 3)}
    s["missed_deadlines"] = sum(loop.missed_by_robot.values())
    s["missed_by_robot"] = {str(k): v for k, v in sorted(loop.missed_by_robot.items())}
    s["tick_overruns"] = loop.overruns
    return s
