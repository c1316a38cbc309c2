"""The communication family (swarm.robot.comm): comm=every changes nothing, event sends only on news and
heartbeats, repeat repairs a lost mark, voi trades expected ticks against bytes, wrapped messages are
understood on both receive paths, and both engines agree."""

from __future__ import annotations

import msgpack
import pytest

from swarm import conformance
from swarm.config import resolve_run
from swarm.grid import BROADCAST
from swarm.protocol import Observation
from swarm.robot import comm
from swarm.robot.agent import Agent
from swarm.robot.strategies import load, names
from swarm.robot.strategy import check_params
from swarm.sim import simulate

TALKERS = [s for s in names() if "comm" in load(s).PARAMS]
#: What a built-in needs besides the family to run at all (marl-v1: its policy file).
NEEDS = {"marl-v1": {"policy": "experiments/policies/marl-v1.npz"}}


def test_every_builtin_that_talks_declares_the_family():
    assert set(names()) - set(TALKERS) == {"idle-v1", "reference-v1"}
    for sid in TALKERS:
        assert {"comm", "heartbeat", "repeat", "price"} <= set(load(sid).PARAMS), sid


@pytest.mark.parametrize("sid", TALKERS)
def test_defaults_are_not_recorded_and_explicit_defaults_change_nothing(sid):
    cls = load(sid)
    recorded = check_params(cls, {"comm": "every", "repeat": 0, "heartbeat": 10, "price": 0.1})
    assert not {"comm", "repeat", "heartbeat", "price"} & set(recorded)
    assert recorded == check_params(cls, {})
    need = NEEDS.get(sid, {})
    cfg = resolve_run("2013japan", sid, params={**need, "comm": "every"})
    assert "comm" not in cfg.strategy_params
    base = resolve_run("2013japan", sid, params=need).strategy
    assert cfg.strategy == base and (sid not in NEEDS or base != sid)
    event = resolve_run("2013japan", sid, params={**need, "comm": "event"}).strategy
    assert event != base and "comm=event" in event


@pytest.mark.parametrize("sid", ["dfs", "frontier", "commrl", "nearest"])
def test_comm_every_is_the_same_run(sid):
    a = simulate("2015apec", sid, loss=0.1, seed=7, max_ticks=120)
    b = simulate("2015apec", sid, loss=0.1, seed=7, max_ticks=120, params={"comm": "every", "repeat": 0})
    assert a.rows == b.rows and a.trajectories == b.trajectories
    assert a.summary["comm"] == b.summary["comm"]


def gate(mode="event", heartbeat=5, repeat=0, price=0.1):
    return comm.Gate(mode, heartbeat, repeat, price, BROADCAST)


def test_event_sends_on_new_cells_intent_changes_and_heartbeats_only():
    g = gate(heartbeat=5)
    out = [(BROADCAST, [0, 0, 9])]
    sent = []
    # ticks 0-2: new cells; 3-9 standing on a known cell; intent changes at 7.
    cells = [(0, 0), (1, 0), (2, 0)] + [(2, 0)] * 7
    intents = [None] * 7 + [(5, 5)] * 3
    for t, ((x, y), it) in enumerate(zip(cells, intents)):
        if g.outgoing(t, (x, y, 9), it, [(BROADCAST, [x, y, 9])], {}):
            sent.append(t)
    assert sent == [0, 1, 2, 7]  # heartbeat due at 2 + 5 = 7 anyway; at 7 also the intent change
    g = gate(heartbeat=3)
    sent = [t for t in range(10) if g.outgoing(t, (0, 0, 9), None, out, {})]
    assert sent == [0, 3, 6, 9]


def test_repeat_carries_the_last_new_cells_and_unwraps_to_the_exact_base_bytes():
    g = gate(mode="every", repeat=2)
    msgs = [g.outgoing(t, (t, 0, 1), None, [(BROADCAST, [t, 0, 1])], {}) for t in range(4)]
    assert msgs[0] == [(BROADCAST, [0, 0, 1])]  # nothing to repeat yet: the plain message
    # packed marks, 2 bytes each: (y * 16 + x) * 16 + walls
    assert msgs[3] == [(BROADCAST, [[3, 0, 1], bytes([0, 0x11, 0, 0x21])])]
    payload = msgpack.packb(msgs[3][0][1])
    kept, reps, bad = comm.unwrap_payloads([(2, payload)], 16)
    assert kept == [(2, msgpack.packb([3, 0, 1]))] and reps == {0: [(1, 0, 1), (2, 0, 1)]} and bad == 0
    # without walls (share_walls false) the marks are int triples, walls -1
    g = gate(mode="every", repeat=1)
    g.outgoing(0, (0, 0, -1), None, [(BROADCAST, [0, 0])], {})
    assert g.outgoing(1, (1, 0, -1), None, [(BROADCAST, [1, 0])], {}) == [(BROADCAST, [[1, 0], [0, 0, -1]])]
    kept, reps, bad = comm.unwrap_payloads([(2, msgpack.packb([[1, 0], [0, 0, -1]]))], 16)
    assert kept == [(2, msgpack.packb([1, 0]))] and reps == {0: [(0, 0, -1)]}
    # a malformed repeat part drops the message, counted
    for junk in ([[3, 0, 1], [1, 0]], [[3, 0, 1], [1, 0, 99]], [[3, 0, 1], [1, 0, True]], [[3, 0, 1], b"abc"],
                 [[3, 0, 1], bytes(66)]):
        kept, reps, bad = comm.unwrap_payloads([(2, msgpack.packb(junk))], 16)
        assert (kept, reps, bad) == ([], {}, 1), junk
    # [x, y] of fixints is never taken for a wrapped message
    plain = [(1, msgpack.packb([3, 4]))]
    assert comm.unwrap_payloads(plain, 16) == (plain, {}, 0)


def test_voi_sends_when_the_saving_beats_price_times_bytes():
    far = {1: (15, 15, 0), 2: (15, 0, 0), 3: (0, 15, 0)}
    assert comm.expected_saving((0, 0), far) == pytest.approx(2 * 30 / 31 + 2 * (2 * 15 / 16))
    cheap, dear = gate("voi", 100, 0, 0.1), gate("voi", 100, 0, 10.0)
    out = [(BROADCAST, [1, 0, 9])]
    assert cheap.outgoing(0, (0, 0, 9), None, out, far)  # first tick: heartbeat due
    assert dear.outgoing(0, (0, 0, 9), None, out, far)
    assert cheap.outgoing(1, (1, 0, 9), None, out, far)
    assert not dear.outgoing(1, (1, 0, 9), None, out, far)  # 5.6 ticks < 10 x 4 bytes: held back
    late = dear.outgoing(100, (2, 0, 9), None, [(BROADCAST, [2, 0, 9])], far)  # heartbeat: the pending cell rides
    assert late == [(BROADCAST, [[2, 0, 9], bytes([0, 0x19])])]


def agent(sid="nearest", **params):
    return Agent(0, 4, 16, 16, sid, seed=1, params=params)


def obs(t, x, y, walls=9):
    return Observation(t=t, robot=0, x=x, y=y, walls=walls, width=16, height=16, n_robots=4)


@pytest.mark.parametrize("sid", ["dfs", "nearest", "frontier"])
def test_repeat_repairs_a_lost_mark_on_both_receive_paths(sid):
    """Robot 1's mark of (5, 5) is lost; its next message repeats it and robot 0 marks the cell explored,
    with its walls, whether the tick's messages go the vectorised way or one by one."""
    sender = Agent(1, 4, 16, 16, sid, seed=1, params={"repeat": 2})
    s = sender.strategy
    s.observe(0, 5, 5, 3)
    _, lost = sender.act(Observation(t=0, robot=1, x=5, y=5, walls=3, width=16, height=16, n_robots=4))
    s.observe(1, 5, 6, 2)
    _, second = sender.act(Observation(t=1, robot=1, x=5, y=6, walls=2, width=16, height=16, n_robots=4))
    assert comm.split(msgpack.unpackb(second[0][1]), 16)[1][0] == (5, 5, 3)
    for packed in (True, False):
        r = agent(sid)
        if not packed:
            r.strategy.receive_packed = lambda msgs: False  # force the message-by-message path
        r.sense(obs(1, 0, 0), [(1, second[0][1])])
        m = r.strategy.map
        assert m.visited[5, 5] and m.sensed[5, 5] and m.walls[5, 5] == 3, (sid, packed)
        assert m.visited[6, 5] and r.strategy.teammates[1][:2] == (5, 6)  # the position is the base's
        assert r.rejected == 0 and r.received == 1
    del lost


def test_without_repeat_a_lost_mark_stays_lost():
    sender = Agent(1, 4, 16, 16, "nearest", seed=1)
    s = sender.strategy
    s.observe(0, 5, 5, 3)
    sender.act(Observation(t=0, robot=1, x=5, y=5, walls=3, width=16, height=16, n_robots=4))  # lost
    s.observe(1, 5, 6, 2)
    _, second = sender.act(Observation(t=1, robot=1, x=5, y=6, walls=2, width=16, height=16, n_robots=4))
    r = agent()
    r.sense(obs(1, 0, 0), [(1, second[0][1])])
    assert not r.strategy.map.visited[5, 5]


def test_a_repeat_contradicting_own_walls_is_ignored_and_a_garbage_repeat_is_counted():
    r = agent("dfs")
    r.sense(obs(0, 5, 5, walls=3), [])
    bad_walls = msgpack.packb([[5, 6, 2], [5, 5, 12]])
    garbage = msgpack.packb([[5, 6, 2], [5, 5]])
    r.sense(obs(1, 5, 5, walls=3), [(1, bad_walls), (2, garbage)])
    m = r.strategy.map
    assert m.walls[5, 5] == 3 and m.visited[6, 5] and r.rejected == 1 and r.received == 1


@pytest.mark.parametrize("sid", ["dfs", "frontier", "commrl", "memory-greedy", "nearest", "auction"])
def test_event_sends_fewer_messages_and_still_covers(sid):
    every = simulate("2013japan", sid, loss=0.1, seed=1)
    event = simulate("2013japan", sid, loss=0.1, seed=1, params={"comm": "event", "repeat": 2})
    assert event.summary["comm"]["msgs_tx"] < every.summary["comm"]["msgs_tx"]
    assert event.summary["ticks_to_99"] is not None
    assert sum(a.rejected for a in event.agents) == 0


@pytest.mark.parametrize("params", [{"comm": "event", "repeat": 2}, {"comm": "voi", "price": 1.5,
                                                                       "heartbeat": 30}])
@pytest.mark.parametrize("sid", ["frontier", "commrl"])
def test_conformance_with_the_family(sid, params):
    rep = conformance.check_strategy(sid, "2013japan", loss=0.1, seed=1, max_ticks=1000, params=params)
    assert rep.ok, str(rep)


def test_a_policy_strategy_talks_less_too():
    """marl-v1 keeps an attribute of its own named like nothing in the family: the gate runs on it."""
    pytest.importorskip("torch")
    rep = conformance.check_strategy("marl-v1", "2011minos", loss=0.1, seed=1, max_ticks=1000,
                                     params={**NEEDS["marl-v1"], "comm": "event"})
    assert rep.ok, str(rep)


@pytest.mark.e2e
def test_runtime_equals_simulator_with_comm_event(tmp_path):
    from tests.conftest import read_csv, run_swarm
    from world.maze import load_maze
    from world.metrics import METRIC_COLUMNS

    params = {"comm": "event", "repeat": 2, "heartbeat": 4}
    run_swarm(tmp_path, maze="2011minos", strategy="frontier", loss=0.08, seed=11, record=False, params=params)
    res = simulate(load_maze("2011minos"), "frontier", loss=0.08, seed=11, params=params)
    fmt = lambda v: repr(v) if isinstance(v, float) else str(v)  # noqa: E731
    assert read_csv(tmp_path / "metrics.csv") == [{c: fmt(r[c]) for c in METRIC_COLUMNS} for r in res.rows]

