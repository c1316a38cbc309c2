"""Large teams: the join timeout and the Zenoh link lease grow with the team (swarm.launch.timeouts), every
launcher hands them to every process, and a robot waits for its first tick as long as world waits for the
team to join."""

from __future__ import annotations

import subprocess
import sys
import uuid

import pytest
import zenoh

from swarm import protocol as P
from swarm.launch import Swarm, run, spec_of, timeouts
from swarm.transport.session import DEFAULT_LEASE_MS, endpoint, free_port, peer_config
from tests.conftest import REPO


def test_small_teams_keep_the_old_bounds():
    for n in (1, 4, 8):
        assert timeouts.join_timeout(n, cpus=2) == timeouts.MIN_JOIN_S == 60.0
        assert timeouts.join_timeout(18, cpus=2) == 60.0
        assert timeouts.lease_ms(n, cpus=2) == DEFAULT_LEASE_MS == 2000


def test_the_bounds_grow_with_processes_per_cpu():
    # (N + 2) / CPUs processes per CPU: 6 s of join and 400 ms of lease each, above the floors.
    assert timeouts.join_timeout(64, cpus=2) == 198.0
    assert timeouts.join_timeout(128, cpus=2) == 390.0
    assert timeouts.lease_ms(32, cpus=2) == 6800
    assert timeouts.lease_ms(64, cpus=2) == 13200
    assert timeouts.lease_ms(128, cpus=2) == 15000  # half the default tick timeout
    assert timeouts.join_timeout(128, cpus=16) == 60.0  # more CPUs: the same team starts faster
    joins = [timeouts.join_timeout(n, cpus=2) for n in range(1, 300)]
    leases = [timeouts.lease_ms(n, cpus=2) for n in range(1, 300)]
    assert joins == sorted(joins) and leases == sorted(leases)


def test_the_lease_stays_under_half_the_tick_timeout():
    # A hung robot's link must close (and the robot leave) before world gives up on the tick.
    assert timeouts.lease_ms(128, cpus=2, tick_timeout=10.0) == 5000
    assert timeouts.lease_ms(128, cpus=2, tick_timeout=100.0) == 26000
    assert timeouts.lease_ms(1000, cpus=1) == 15000
    assert timeouts.lease_ms(128, cpus=2, tick_timeout=1.0) == DEFAULT_LEASE_MS  # never below the default


@pytest.mark.parametrize("bad", [{"robots": -1}, {"robots": 4, "cpus": 0}])
def test_nonsense_is_refused(bad):
    with pytest.raises(ValueError):
        timeouts.join_timeout(**bad)


def _flag(args: list[str], name: str) -> str:
    return args[args.index(name) + 1]


@pytest.mark.e2e
def test_a_run_hands_its_teams_bounds_to_every_process(tmp_path):
    started = []
    summary = run(spec_of(tmp_path / "run", maze="2013japan", strategy="dfs", robots=3, max_ticks=5,
                          record=False, timeout=120.0), started=started)
    assert summary["ticks"] >= 1
    assert [c.name for c in started] == ["world", "netem", "robot 0", "robot 1", "robot 2"]
    for c in started:
        assert _flag(c.proc.args, "--lease-ms") == str(timeouts.lease_ms(3))
        assert float(_flag(c.proc.args, "--join-timeout")) == timeouts.join_timeout(3)
    # Given by hand, they win.
    started = []
    run(spec_of(tmp_path / "given", maze="2013japan", strategy="dfs", robots=2, max_ticks=3, record=False,
                timeout=120.0, lease_ms=4321, join_timeout=77.0), started=started)
    assert {_flag(c.proc.args, "--lease-ms") for c in started} == {"4321"}
    assert {float(_flag(c.proc.args, "--join-timeout")) for c in started} == {77.0}


def test_a_persistent_swarm_takes_its_teams_bounds(tmp_path):
    s = Swarm(64, tmp_path)  # nothing starts until start()
    assert (s.lease_ms, s.join_timeout) == (timeouts.lease_ms(64), timeouts.join_timeout(64))
    s = Swarm(64, tmp_path, lease_ms=3000, join_timeout=5.0)
    assert (s.lease_ms, s.join_timeout) == (3000, 5.0)


@pytest.mark.e2e
def test_a_robot_waits_for_its_first_tick_as_long_as_world_waits_for_the_team():
    """A robot whose netem is there (its batches match) but whose first tick never comes gives up after
    its idle timeout plus the join timeout, and says so in one line."""
    run_id = uuid.uuid4().hex[:12]
    ep = endpoint("127.0.0.1", free_port())
    keys = P.Keys(run_id)
    with zenoh.open(peer_config(listen=[ep])) as session:
        sub = session.declare_subscriber(keys.out(0), lambda _sample: None)  # netem's side: the robot matches
        try:
            robot = subprocess.run([sys.executable, "-m", "swarm.robot", "--run-id", run_id, "--id", "0",
                                    "--connect", ep, "--idle-timeout", "0.5", "--join-timeout", "2"],
                                   cwd=REPO, capture_output=True, text=True, timeout=60)
        finally:
            sub.undeclare()
    assert robot.returncode == 1
    assert "error: no tick 0 from world and netem for 2.5 s" in robot.stderr


def test_world_waits_for_tick_0_as_long_as_for_the_join_too():
    """Tick 0 is when every robot builds its agent (imports included): 128 robots on 2 cores take longer."""
    from argparse import Namespace

    from world.process import tick_limit

    args = Namespace(tick_timeout=30.0, join_timeout=timeouts.join_timeout(128, cpus=2))
    assert tick_limit(args, 0) == 30.0 + 390.0
    assert tick_limit(args, 1) == tick_limit(args, 500) == 30.0


@pytest.mark.e2e
def test_each_robot_is_told_its_strategy_so_it_imports_it_before_joining(tmp_path):
    started = []
    spec = spec_of(tmp_path / "run", maze="2013japan", strategy="frontier", robots=2, max_ticks=3, record=False,
                   timeout=120.0)
    run(spec, started=started)
    robots = [c for c in started if c.name.startswith("robot ")]
    assert spec.config.strategy_spec == "frontier-v1"
    assert len(robots) == 2 and {_flag(c.proc.args, "--strategy") for c in robots} == {"frontier-v1"}


def test_a_robot_that_waited_long_for_tick_0_is_not_stalled_when_it_comes():
    """The robot's watch allows its idle timeout since the last progress once an episode has begun: the
    beginning itself is progress, or a robot that joined long before the last of a large team would be
    declared stalled the moment its tick 0 arrived (as happened with 256 robots on 2 cores)."""
    import time
    from types import SimpleNamespace

    from swarm.robot.process import RobotLoop

    with zenoh.open(peer_config(listen=[endpoint("127.0.0.1", free_port())])) as session:
        loop = RobotLoop(session, P.Keys(uuid.uuid4().hex[:12]), 0)
        try:
            loop.last_progress -= 1000.0  # joined 1000 s ago, waiting for the team
            loop._agent = lambda obs: object()
            loop._begin(SimpleNamespace(episode=0))
            assert loop.e == 0 and loop.agent is not None and loop.error is None
            assert time.monotonic() - loop.last_progress < 60.0
        finally:
            for sub in loop.subs:
                sub.undeclare()
