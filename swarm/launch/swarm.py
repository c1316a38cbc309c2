"""A persistent swarm: world, netem and the robot processes started once, then episode after episode.

Starting the six processes of a 4-robot run costs about 2 s on a 2-core machine, most of an episode of a
sweep. A :class:`Swarm` starts them once per team size and plays each episode through them: world runs with
``--serve`` and reads one order per episode (its configuration, output folder, recording) on its stdin; the
episode's first messages carry each process's part of the configuration (swarm.config), and every process
re-initialises everything that depends on it (world: maze, metrics, files; netem: radio, counters, streams;
robots: their agents). The files of an episode are the same as a fresh run's of the same configuration
(``tests/test_swarm.py``: metrics.csv and trajectories.csv byte for byte, summary.json and config.json up to
the run id and timings).

A process that dies, hangs or fails an episode fails that episode only (:class:`RunFailed`); the swarm then
stops every process it started and the next :meth:`Swarm.run` starts a fresh one::

    with Swarm(robots=4, log_dir=Path("runs/x/swarm-logs")) as swarm:
        for cfg in configs:
            summary = swarm.run(cfg, Path("runs/x") / cfg.maze)
"""

from __future__ import annotations

import json
import os
import queue
import subprocess
import threading
import time
import uuid
from pathlib import Path

from swarm.config import RunConfig
from swarm.launch import timeouts
from swarm.launch.supervisor import (
    Child,
    RunFailed,
    _spawn,
    _wait_listening,
    credentials_for,
    describe,
    stop_children,
)
from swarm.transport.session import endpoint, free_port
from world.artifacts import PARTIAL_RECORDING, RECORDING

#: Files an episode writes; removed before it is played so a failed episode leaves no stale ones.
EPISODE_FILES = ("summary.json", "metrics.csv", "trajectories.csv", "config.json", RECORDING, PARTIAL_RECORDING)


class Swarm:
    """World, netem and ``robots`` robot processes that play many episodes (see the module docstring).

    Args:
        robots: Team size of the processes (an episode of another size restarts them with its size).
        log_dir: Where the processes' logs go (one file per process, appended to by each new start).
        host: Loopback address the processes listen on.
        auth: Zenoh authentication and access control with fresh credentials for each start.
        tls: Mutual TLS on every link (needs ``auth``).
        lease_ms: Zenoh link lease (a hung process counts as gone after this long; None: grows with the team,
            swarm.launch.timeouts).
        tick_timeout: Fail an episode whose lockstep tick waits this long for a live robot.
        join_timeout: Bound on the processes finding each other at start (None: grows with the team).
    """

    def __init__(self, robots: int, log_dir: Path, *, host: str = "127.0.0.1", auth: bool = True,
                 tls: bool = False, lease_ms: int | None = None, tick_timeout: float = 30.0,
                 join_timeout: float | None = None) -> None:
        if tls and not auth:
            raise ValueError("tls needs authentication: its certificates live with the run's credentials")
        self.robots, self.log_dir, self.host = robots, Path(log_dir), host
        self.auth, self.tls = auth, tls
        self.lease_ms = lease_ms if lease_ms is not None else timeouts.lease_ms(robots, tick_timeout=tick_timeout)
        self.tick_timeout = tick_timeout
        self.join_timeout = join_timeout if join_timeout is not None else timeouts.join_timeout(robots)
        self.children: list[Child] = []
        self.run_id = ""
        self.starts = 0  # how many times the processes were started (1 + restarts)
        self.episodes = 0  # episodes played by the current processes
        self._lines: queue.SimpleQueue[str | None] = queue.SimpleQueue()

    # -- life ------------------------------------------------------------------------------------------
    @property
    def alive(self) -> bool:
        return bool(self.children) and all(c.proc.poll() is None for c in self.children)

    def start(self) -> None:
        """Start the processes and wait (bounded) until world reports that everyone joined.

        Raises:
            RunFailed: A process exited or the join took longer than ``join_timeout``.
        """
        self.stop()
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.run_id = uuid.uuid4().hex[:12]
        self.starts += 1
        self.episodes = 0
        proto = "tls" if self.tls else "tcp"
        wport, nport = free_port(self.host), free_port(self.host)
        wep, nep = endpoint(self.host, wport, proto), endpoint(self.host, nport, proto)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        env.pop("RERUN_RECORDING_ID", None)
        common = ["--run-id", self.run_id, "--join-timeout", repr(self.join_timeout), "--lease-ms",
                  str(self.lease_ms)]
        # Fresh credentials for every start, in memory only, each process handed its own on an inherited
        # memfd (as swarm.run does). A restart starts every process again, so nothing need outlive a start:
        # the launcher drops them once handed over, and no secret is ever on disk.
        secrets = None
        if self.auth:
            from swarm.transport.access import make_secrets

            secrets = make_secrets(self.robots, tls=self.tls)
        try:
            world = _spawn("world", ["-m", "world", *common, "--listen", wep, "--serve", "--robots",
                                     str(self.robots), "--tick-timeout", repr(self.tick_timeout)],
                           self.log_dir, env, control=True, credentials=credentials_for(secrets, "world"))
            self.children = [world]
            self._lines = queue.SimpleQueue()
            threading.Thread(target=self._read_world, args=(world, self._lines), name="world-stdout",
                             daemon=True).start()
            _wait_listening(world, self.host, wport)
            self.children.append(_spawn("netem", ["-m", "netem", *common, "--listen", nep, "--connect", wep,
                                                  "--robots", str(self.robots)], self.log_dir, env,
                                        credentials=credentials_for(secrets, "netem")))
            _wait_listening(self.children[1], self.host, nport)
            for k in range(self.robots):
                self.children.append(_spawn(f"robot {k}", ["-m", "swarm.robot", *common, "--id", str(k),
                                                           "--connect", wep, "--connect", nep,
                                                           # a strategy stuck on one tick names itself
                                                           "--step-timeout", repr(self.tick_timeout)],
                                            self.log_dir, env,
                                            credentials=credentials_for(secrets, f"robot {k}")))
            secrets = None  # every process holds its own now
            reply = self._answer(time.monotonic() + self.join_timeout + 10.0, "joining")
            if not reply.get("ready"):
                raise RunFailed(f"world answered {reply!r} instead of ready")
        except BaseException:
            self.stop()
            raise

    @staticmethod
    def _read_world(world: Child, lines: queue.SimpleQueue) -> None:
        for line in world.proc.stdout:
            lines.put(line)
        lines.put(None)  # world closed its stdout: it exited

    def stop(self) -> None:
        """End every process this swarm started (by pid); their credentials, only ever in memory, go with them."""
        if self.children:
            world = self.children[0]
            try:
                if world.proc.stdin is not None and not world.proc.stdin.closed:
                    world.proc.stdin.close()  # the end of orders: world tells everyone to exit
            except OSError:
                pass
            end = time.monotonic() + 5.0
            for c in self.children:  # a clean exit first, then signals for whatever is left
                try:
                    c.proc.wait(timeout=max(0.0, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    break
            stop_children(self.children)
            if world.proc.stdout is not None:
                world.proc.stdout.close()
        self.children = []

    def interrupt(self) -> None:
        """End the running processes now (SIGTERM by pid; safe from another thread): world fails the episode
        being played ("interrupted"), :meth:`run` raises :class:`RunFailed` and stops the rest."""
        for c in list(self.children):
            if c.proc.poll() is None:
                c.proc.terminate()

    close = stop

    def __enter__(self) -> Swarm:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- episodes --------------------------------------------------------------------------------------
    def run(self, cfg: RunConfig, out: Path, record: bool = False, timeout: float = 600.0) -> dict:
        """Play one episode into ``out``; its summary. Starts the processes if they are not running.

        An episode with another team size than the running processes' restarts them with that size (the
        processes are started once per team size).

        Raises:
            RunFailed: The episode failed (a process died or hung, a tick stalled, the episode exceeded
                ``timeout``); the processes are stopped and the next call starts new ones.
        """
        if cfg.robots != self.robots:
            self.stop()
            self.robots = cfg.robots
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for name in EPISODE_FILES:
            (out / name).unlink(missing_ok=True)
        if not self.alive:
            self.start()
        order = {"config": cfg.to_json(), "out": str(out.resolve()), "record": record}
        try:
            self.children[0].proc.stdin.write(json.dumps(order) + "\n")
            self.children[0].proc.stdin.flush()
            reply = self._answer(time.monotonic() + timeout, f"episode in {out}")
        except BaseException as e:
            self.stop()
            if isinstance(e, (BrokenPipeError, OSError)):
                raise RunFailed(f"world is gone ({self._cause()})") from None
            raise
        self.episodes += 1
        if not reply.get("ok"):
            self.stop()
            raise RunFailed(reply.get("error") or f"world answered {reply!r}")
        try:
            return json.loads((out / "summary.json").read_text())
        except (OSError, ValueError) as e:
            self.stop()
            raise RunFailed(f"no summary.json in {out}: {e}") from None

    def _answer(self, deadline: float, what: str) -> dict:
        """world's next JSON line, while watching every process (bounded by ``deadline``)."""
        while True:
            try:
                line = self._lines.get(timeout=0.02)
            except queue.Empty:
                line = ""
            if line is None:
                raise RunFailed(f"world exited while {what}: {self._cause()}")
            if line.strip():
                try:
                    return json.loads(line)
                except ValueError:
                    raise RunFailed(f"world wrote a line that is not JSON: {line.strip()[:200]!r}") from None
            for c in self.children[1:]:
                if c.proc.poll() is not None:
                    raise RunFailed(f"{what}: {describe(c)}")
            if time.monotonic() > deadline:
                raise RunFailed(f"{what} exceeded its time; world log: {self.children[0].log_path}")

    def _cause(self) -> str:
        for c in self.children[:2]:  # world or netem first: the robots follow them
            if c.proc.poll() not in (None, 0):
                return describe(c)
        world = self.children[0] if self.children else None
        return describe(world) if world is not None else "no processes"
