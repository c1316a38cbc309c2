"""The robot's watch (its main thread, swarm.robot.process.RobotLoop.overdue): building an agent is not
idleness, and the wait for the first two ticks is as long as world's wait for tick 0. With 256 robots on 2
cores tick 0 (every agent built) took 55 s: a robot whose own build, or whose wait for the last robot's, took
longer than its idle timeout gave up with "no tick 0 (1) from world and netem", though nothing was wrong."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
import uuid
from types import SimpleNamespace

import pytest
import zenoh

from swarm import protocol as P
from swarm.config import load_config_maze, resolve_run
from swarm.lockstep import Lockstep
from swarm.robot.process import RobotLoop
from swarm.transport.session import endpoint, free_port, peer_config
from tests.conftest import REPO
from tests.slow_strategies import START_S

IDLE, STEP, JOIN = 1.0, 30.0, 200.0


@pytest.fixture
def loop():
    with zenoh.open(peer_config(listen=[endpoint("127.0.0.1", free_port())])) as session:
        lp = RobotLoop(session, P.Keys(uuid.uuid4().hex[:12]), 0)
        try:
            yield lp
        finally:
            for sub in lp.subs:
                sub.undeclare()


def test_building_an_agent_is_not_idleness_but_is_bounded(loop):
    seen = {}

    def build(obs):
        now = time.monotonic()
        seen["minutes later"] = loop.overdue(now + 120.0, IDLE, STEP, JOIN)
        seen["past the bound"] = loop.overdue(now + STEP + JOIN + 1.0, IDLE, STEP, JOIN)
        return object()

    loop._agent = build
    loop._begin(SimpleNamespace(episode=0))
    assert loop.agent is not None and loop.error is None
    assert seen["minutes later"] is None
    kind, _, bound = seen["past the bound"]
    assert (kind, bound) == ("stuck", STEP + JOIN)
    assert loop.building_since is None
    assert loop.overdue(time.monotonic(), IDLE, STEP, JOIN) is None


def test_the_first_two_ticks_are_waited_for_as_long_as_world_waits_for_tick_0(loop):
    now = time.monotonic()
    assert loop.overdue(now + IDLE + JOIN - 1.0, IDLE, STEP, JOIN) is None  # before the first tick
    assert loop.overdue(now + IDLE + JOIN + 1.0, IDLE, STEP, JOIN)[0] == "idle"
    loop.e, loop.t, loop.last_progress = 0, 1, now  # tick 0 played: the team's tick 0 may still take long
    assert loop.overdue(now + IDLE + JOIN - 1.0, IDLE, STEP, JOIN) is None
    loop.t = 2  # from tick 1 on, the idle timeout alone
    assert loop.overdue(now + IDLE - 0.5, IDLE, STEP, JOIN) is None
    assert loop.overdue(now + IDLE + 1.0, IDLE, STEP, JOIN) == ("idle", now, IDLE)
    loop.busy_since = now  # computing: the step timeout applies, not the idle one
    assert loop.overdue(now + IDLE + 1.0, IDLE, STEP, JOIN) is None
    assert loop.overdue(now + STEP + 1.0, IDLE, STEP, JOIN) == ("stuck", now, STEP)


@pytest.mark.e2e
def test_a_robot_slower_to_start_than_its_idle_timeout_plays_its_tick():
    """A real robot process, with world's and netem's side played here over Zenoh: its agent takes
    START_S to build, three times its idle timeout; it still sends its tick-0 batch, and ends on 'done'."""
    run_id = uuid.uuid4().hex[:12]
    keys = P.Keys(run_id)
    cfg = resolve_run("2013japan", "tests/slow_strategies.py:SlowStart", robots=1, max_ticks=5)
    maze = load_config_maze(cfg)
    ls = Lockstep(cfg, maze, keep=False)
    (x, y), = ls.world.live_cells().values()
    H, W = maze.walls.shape
    obs0 = P.encode_obs_fields(0, 0, x, y, maze.walls.tolist()[y][x], W, H, 1, 0, P.EMPTY_DELIVERIES,
                               P.RobotSetup(**cfg.robot_setups()[0]), ls.sightings(0))
    ep = endpoint("127.0.0.1", free_port())
    batches: list[P.Batch] = []
    got, joined = threading.Event(), threading.Event()

    def on_batch(sample):
        batches.append(P.decode_batch(sample.payload.to_bytes()))
        got.set()

    with zenoh.open(peer_config(listen=[ep])) as session:
        subs = [session.declare_subscriber(keys.out(0), on_batch),
                session.liveliness().declare_subscriber(keys.alive("robot", 0), lambda s: joined.set(),
                                                        history=True)]
        pub_obs, pub_done = session.declare_publisher(keys.obs(0)), session.declare_publisher(keys.done)
        robot = subprocess.Popen([sys.executable, "-m", "swarm.robot", "--run-id", run_id, "--id", "0",
                                  "--connect", ep, "--idle-timeout", str(START_S / 3), "--join-timeout", "60"],
                                 cwd=REPO, stderr=subprocess.PIPE, text=True)
        try:
            assert joined.wait(60), "the robot did not join"
            deadline = time.monotonic() + 10
            while not pub_obs.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.01)
            pub_obs.put(obs0)
            assert got.wait(START_S + 60), "no tick-0 batch from the robot"
            pub_done.put(P.encode_done(1, "max-ticks", e=0, more=False))
            _, err = robot.communicate(timeout=60)
        finally:
            if robot.poll() is None:
                robot.kill()
                robot.wait(10)
            for s in subs:
                s.undeclare()
    assert [(b.e, b.t, b.robot) for b in batches] == [(0, 0, 0)]
    assert robot.returncode == 0, err
    assert "done at tick 1" in err
