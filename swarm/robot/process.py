"""``python -m swarm.robot --id K``: one robot, its own OS process.

Each tick it waits for world's observation (which carries netem's deliveries to it for that tick, unopened by
world), runs the agent loop (sense, merge, decide) and publishes one message to netem: its radio batch and its
intent (netem hands the intent to world). It knows nothing else: no maze file, no other robot's state except
what arrives through netem. Its strategy, the strategy's parameters and the seed arrive with its tick-0
observation (its part of the run's configuration, swarm.config); ``--strategy``, if given, is only checked
against them.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time

import zenoh

from swarm import protocol as P
from swarm.flag_types import Parser, int_range, non_negative
from swarm.robot import wire
from swarm.robot.agent import Agent, StrategyFailure, agent_from_setup
from swarm.robot.strategies import StrategyError, load, resolve
from swarm.transport import access, probe
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.runtime import (
    WATCH_S,
    EpisodeEnd,
    Fatal,
    Presence,
    die_with_parent,
    install_sigterm,
    log,
    publisher,
    wait_matching,
)


class RobotLoop(EpisodeEnd):
    """One robot's state machine, driven from Zenoh callbacks under one lock. It lives as long as the process and
    plays episode after episode (a persistent swarm): the tick-0 observation of a newer episode carries that
    episode's setup, and the robot starts afresh with a new agent (nothing carries over)."""

    def __init__(self, session: zenoh.Session, keys: P.Keys, robot_id: int, expect: str | None = None) -> None:
        """``expect``: the strategy id this robot was told to run (``--strategy``), checked against the run's."""
        self.id, self.expect = robot_id, expect
        self.agent: Agent | None = None
        self.lock = threading.Lock()
        self.e = -1  # the episode being played (-1: none yet)
        self.over = False  # the current episode's 'done' arrived: wait for the next one
        self.t = 0
        self.dropped = {"bad": 0, "stale": 0}
        self.first_stale: str | None = None  # why the first stale observation was, for the log
        self.finished = threading.Event()  # no more episodes (or an error): the process exits
        self.error: str | None = None
        self.last_progress = time.monotonic()
        self.busy_since: float | None = None  # when the tick being computed arrived (None: not computing)
        self.building_since: float | None = None  # when the agent being built began (None: not building)
        self.pub_out = publisher(session, keys.out(robot_id))
        self.probe = probe.from_env(f"robot {robot_id}")  # benchmarks: CPU over a window of ticks
        self.subs = [session.declare_subscriber(keys.obs(robot_id), self._on_obs),
                     session.declare_subscriber(keys.done, self._on_done)]

    @property
    def waiting_for_ticks(self) -> bool:
        """Inside an episode, or before the first: the idle timeout applies (not between episodes)."""
        return self.e < 0 or not self.over

    def _on_obs(self, sample: zenoh.Sample) -> None:
        timing = self.probe.measuring  # a benchmark's window: split this thread's tick (swarm.transport.probe)
        c0 = time.thread_time() if timing else 0.0
        try:
            data = sample.payload.to_bytes()
            if timing:
                c1 = time.thread_time()
                self.probe.phase("payload", c1 - c0)
            obs, inbox = wire.decode_obs(data)  # the deliveries left packed (an Inbox) for the merge
            if timing:
                self.probe.phase("decode", time.thread_time() - c1)
        except P.ProtocolError:
            with self.lock:
                self.dropped["bad"] += 1
            return
        with self.lock:
            if obs.robot != self.id or self.finished.is_set():
                self._stale(obs)
            elif obs.episode > self.e and obs.setup is not None:
                self._begin(obs)
                if self.agent is not None:
                    self._step(obs, inbox)
            # t > self.t happens only on the real-time clock, after this robot missed a deadline: catch up.
            elif obs.episode != self.e or self.over or self.agent is None or obs.t < self.t:
                self._stale(obs)
            else:
                self._step(obs, inbox)
        if timing:
            self.probe.phase("callback", time.thread_time() - c0)

    def _stale(self, obs: P.Observation) -> None:
        """Count an observation this robot cannot play, and keep the first one's circumstances for its log."""
        self.dropped["stale"] += 1
        if self.first_stale is None:
            self.first_stale = (f"first stale observation: robot {obs.robot} episode {obs.episode} tick {obs.t} "
                                f"(setup {'yes' if obs.setup is not None else 'no'}), while at episode {self.e} "
                                f"tick {self.t}, over {self.over}, agent {'yes' if self.agent else 'no'}, "
                                f"finished {self.finished.is_set()}")
            log(f"robot {self.id}", self.first_stale)  # once: a healthy lockstep run has none

    def _begin(self, obs: P.Observation) -> None:
        """Start the observation's episode with a new agent built from its setup."""
        # Progress first: the watch (run's main loop) gives a robot inside an episode only its idle timeout
        # since the last progress, and before the first episode the join timeout too. A robot that joined
        # long before the last of a large team (256 robots on 2 cores) had waited past its idle timeout for
        # tick 0, and was declared stalled the moment tick 0 arrived.
        self.last_progress = time.monotonic()
        self.e, self.over, self.t, self.agent = obs.episode, False, 0, None
        self.building_since = self.last_progress
        try:
            self.agent = self._agent(obs)
        except (StrategyError, StrategyFailure, ValueError, TypeError) as e:
            self.error = " ".join(str(e).split())
            self.finished.set()
        except (Exception, SystemExit) as e:  # noqa: BLE001 (the plug-in's own code: a failure, never a hang)
            self.error = " ".join(f"strategy {obs.setup.strategy} failed while starting: "
                                  f"{type(e).__name__}: {e}".split())
            self.finished.set()
        finally:  # progress first: the watch reads these without the lock (RobotLoop.overdue)
            self.last_progress = time.monotonic()
            self.building_since = None

    def overdue(self, now: float, idle_timeout: float, step_timeout: float,
                join_timeout: float) -> tuple[str, float, float] | None:
        """What the watch (the main thread) must end this robot for, if anything: ``("stuck", since, bound)``
        when the strategy has been computing one tick longer than ``step_timeout``, or building its agent longer
        than ``step_timeout + join_timeout`` (world's wait for tick 0); ``("idle", since, bound)`` when no tick
        has come for the idle bound. Building an agent is not idleness: under a large team's tick 0 on 2 cores
        one build can take minutes of wall time. The wait for the first tick, and for the second, is longer
        by the join timeout, as world's wait for tick 0 is: tick 0 is when the whole team builds its agents,
        so a robot that finished tick 0 first waits for the last one's."""
        busy, building = self.busy_since, self.building_since
        if busy is not None and now - busy > step_timeout:
            return "stuck", busy, step_timeout
        if building is not None:
            bound = step_timeout + join_timeout
            return ("stuck", building, bound) if now - building > bound else None
        idle = idle_timeout + (join_timeout if self.e < 0 or self.t <= 1 else 0.0)
        if busy is None and self.waiting_for_ticks and now - self.last_progress > idle:
            return "idle", self.last_progress, idle
        return None

    def _step(self, obs: P.Observation, inbox) -> None:
        self.probe.tick(obs.t)
        self.busy_since = time.monotonic()
        timing = self.probe.measuring
        c0 = time.thread_time() if timing else 0.0
        try:
            move, out = self.agent.step(obs, inbox)
        except StrategyFailure as e:  # a strategy bug ends this robot loudly, not lost in a Zenoh thread
            self.error = str(e)
            self.finished.set()
            return
        except (Exception, SystemExit) as e:  # noqa: BLE001 (a bug of the loop itself: ends the robot, named)
            self.error = " ".join(f"robot loop failed at tick {obs.t}: {type(e).__name__}: {e}".split())
            self.finished.set()
            return
        finally:  # progress first: the watch reads these without the lock (RobotLoop.overdue)
            self.last_progress = time.monotonic()
            self.busy_since = None
        if timing:
            c1 = time.thread_time()
            self.probe.phase("step", c1 - c0)
        batch = P.encode_batch(obs.t, self.id, out, move, e=self.e)
        if timing:
            c2 = time.thread_time()
            self.probe.phase("encode", c2 - c1)
        self.pub_out.put(batch)
        if timing:
            self.probe.phase("put", time.thread_time() - c2)
        self.t = obs.t + 1
        self.last_progress = time.monotonic()


    def _agent(self, obs: P.Observation) -> Agent:
        """The agent the run's configuration asks for (strategy loaded here, by its spec)."""
        s = obs.setup
        cls = load(s.strategy)
        if cls.id != s.strategy_id:
            raise StrategyError(f"strategy {s.strategy!r} is {cls.id} here, the run's is {s.strategy_id} "
                                f"(another version installed on this host?)")
        if self.expect is not None and self.expect != cls.id:
            raise StrategyError(f"robot {self.id} was started with --strategy {self.expect}, the run uses {cls.id}")
        return agent_from_setup(self.id, obs.n_robots, obs.width, obs.height, cls, s)


def claim_id(session: zenoh.Session, keys: P.Keys, timeout: float, stop: threading.Event) -> P.Claim:
    """``--id auto``: ask world for the lowest free robot id (containers scaled with ``--scale robot=N``), and
    with ``--auth`` that robot's credentials."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not stop.is_set():
        for reply in session.get(keys.claim, payload=str(session.zid()).encode(), timeout=2.0):
            try:
                return P.decode_claim(reply.ok.payload.to_bytes())
            except (P.ProtocolError, AttributeError, TypeError):  # an error reply: no free id (yet)
                continue
        time.sleep(0.2)  # world is not up yet, or every id is taken: ask again until the deadline
    raise Fatal(f"no robot id from world within {timeout:g} s (is world up, with room for another robot?)")


def run(args: argparse.Namespace, conf: zenoh.Config, reconfigure=None) -> int:
    """Run one robot. With ``--id auto`` and ``--auth``, ``conf`` is the claimant's: the robot claims its id
    (and credentials) with it, then ``reconfigure(claim)`` gives the config of its own session."""
    keys = P.Keys(args.run_id)
    stop = install_sigterm()
    if args.id == "auto" and args.auth is not None:
        with zenoh.open(conf) as claimant:
            claim = claim_id(claimant, keys, args.join_timeout, stop)
        if claim.password is None:
            raise Fatal("world handed out an id without a password: is world running with --auth?")
        args.id = claim.robot
        log(f"robot {args.id}", "claimed its id and credentials from world")
        conf = reconfigure(claim)
    with zenoh.open(conf) as session:
        if args.id == "auto":
            args.id = claim_id(session, keys, args.join_timeout, stop).robot
            log(f"robot {args.id}", "claimed its id from world")
        loop = RobotLoop(session, keys, args.id, args.strategy)
        world_gone = threading.Event()
        Presence(session, keys, lambda role, k, alive: world_gone.set() if role == "world" and not alive else None)
        wait_matching([loop.pub_out], time.monotonic() + args.join_timeout, f"robot {args.id}", stop)
        token = session.liveliness().declare_token(keys.alive("robot", args.id))
        while not loop.finished.wait(WATCH_S):
            if stop.is_set():
                raise Fatal("interrupted")
            due = loop.overdue(time.monotonic(), args.idle_timeout, args.step_timeout, args.join_timeout)
            if due is not None and due[0] == "stuck":
                stuck(args, loop, due[1], due[2])
            # World's 'done' and its liveliness token travel apart: a token gone first is normal at the end.
            # (While the strategy computes, 'done' waits for the loop's lock: its step ends or times out first.)
            if world_gone.is_set() and loop.busy_since is None and not loop.finished.wait(3.0):
                raise Fatal("lost world: its liveliness token vanished (world ended, or this process's own links "
                            "closed because it was stopped or hung longer than the link lease)")
            if due is not None:  # idle: no tick for the bound (RobotLoop.overdue)
                raise Fatal(f"no tick {loop.t} from world and netem for {due[2]:g} s")
        if loop.error:
            raise Fatal(loop.error)
        token.undeclare()
    rejected = loop.agent.rejected if loop.agent else 0
    log(f"robot {args.id}", f"done at tick {loop.t}, cpu {time.process_time():.2f} s, dropped {loop.dropped}, "
                            f"rejected radio messages {rejected}")
    return 0


def stuck(args: argparse.Namespace, loop: RobotLoop, since: float, bound: float) -> None:
    """The strategy has been computing one tick longer than world waits for a tick (``--step-timeout``, the
    run's ``--tick-timeout``), or building its agent longer than world waits for tick 0. Say so and end the
    process at once: the strategy's code holds a Zenoh callback thread that nothing can interrupt, and
    closing the session would wait for it."""
    strategy = loop.agent.strategy_id if loop.agent is not None else "?"
    doing = f"computing tick {loop.t}" if loop.agent is not None else "starting (building its agent)"
    limit = (f"--step-timeout {args.step_timeout:g} s" if bound == args.step_timeout else
             f"--step-timeout {args.step_timeout:g} s + --join-timeout {args.join_timeout:g} s")
    log(f"robot {args.id}", f"error: strategy {strategy} of robot {args.id} is stuck: still {doing} after "
                            f"{time.monotonic() - since:.1f} s ({limit})")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(1)


def robot_id(text: str) -> int | str:
    return "auto" if text == "auto" else int_range(0, 4095)(text)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m swarm.robot", description="One robot of a mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--id", type=robot_id, required=True, help="robot id 0..N-1, or 'auto' to get one from world")
    p.add_argument("--strategy", default=None,
                   help="the strategy this robot expects to run (any --strategy form); the run's configuration "
                        "decides, this only checks it (default: accept the run's)")
    p.add_argument("--idle-timeout", type=non_negative, default=60.0,
                   help="seconds without a tick from world and netem before giving up (default 60)")
    p.add_argument("--step-timeout", type=non_negative, default=30.0,
                   help="seconds the strategy may spend on one tick before this robot fails (default 30, "
                        "world's --tick-timeout; the launcher passes the run's)")
    args = p.parse_args(argv)
    user = access.CLAIMANT if args.id == "auto" else access.robot_user(args.id)
    conf = zenoh_config(p, args, user=user)
    if args.strategy is not None:
        try:
            args.strategy = resolve(args.strategy)
        except StrategyError as e:
            p.error(str(e))
    die_with_parent()
    try:
        return run(args, conf, lambda c: zenoh_config(
            p, args, user=access.robot_user(c.robot), password=c.password,
            key_pair=(c.key, c.cert) if c.key is not None else None))
    except Fatal as e:
        log(f"robot {args.id}", f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
