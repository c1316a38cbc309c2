"""The one-call merge of a tick's messages (swarm.robot.batch_merge: merge_messages, merge_marks_xyw;
swarm.robot.kernels: commrl_receive, and memory-greedy's mg_replay) against the reference, message by
message: exact equality of the map, the teammates (their order included), the targets, commrl's intents
and Q-table, on random batches that include malformed, contradictory, duplicated, truncated, bool-typed,
oversized and non-canonically encoded messages, with the kernels on and off."""

from __future__ import annotations

import copy
import pickle
import zlib

import msgpack
import numpy as np
import pytest

from swarm.protocol import Observation
from swarm.robot import batch_merge, kernels
from swarm.robot.agent import Agent
from swarm.robot.knowledge import KnownMap
from swarm.robot.strategies.commrl import CommRL, encode
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategies.frontier import Frontier
from swarm.robot.strategies.memory_greedy import MemoryGreedy
from tests.test_search_fast import _one_by_one, _state

pytestmark = pytest.mark.skipif(kernels.load() is None, reason=f"no compiled kernels ({kernels.reason})")


@pytest.fixture(params=["merge kernels", "merge kernels off", "all kernels off"])
def mode(request):
    kernels.set_enabled(request.param != "all kernels off")
    batch_merge.merge_on = request.param == "merge kernels"
    yield request.param
    kernels.set_enabled(True)
    batch_merge.merge_on = True




def _packed_equals_one_by_one(fast, slow, msgs) -> bool:
    rejected = _one_by_one(slow, msgs)
    if fast.receive_packed(msgs):
        assert rejected == 0, "a batch with a bad message must go one by one"
        taken = True
    else:
        assert _one_by_one(fast, msgs) == rejected
        taken = False
    assert _state(fast) == _state(slow)
    return taken


def _int(v: int, rng) -> bytes:
    """``v`` msgpack-encoded, now and then in a longer form than msgpack's own (a sender may)."""
    if 0 <= v < 256 and rng.random() < 0.05:
        return bytes((0xCC, v))
    if -128 <= v < 128 and rng.random() < 0.03:
        return bytes((0xD0, v & 0xFF))
    return msgpack.packb(v)


def _maze(rng, W, H):
    """Random walls whose sides agree (each inner side a wall with probability 1/3, the border walled)."""
    walls = np.zeros((H, W), dtype=np.int64)
    walls[0, :] |= 1
    walls[-1, :] |= 4
    walls[:, 0] |= 8
    walls[:, -1] |= 2
    east = rng.random((H, W - 1)) < 1 / 3
    south = rng.random((H - 1, W)) < 1 / 3
    walls[:, :-1] |= 2 * east
    walls[:, 1:] |= 8 * east
    walls[:-1, :] |= 4 * south
    walls[1:, :] |= 1 * south
    return walls


def _batches(rng, W, H, kind, n_batches=150):
    """Random batches: mostly true marks of one maze, some contradictory, duplicated, malformed, truncated,
    bool-typed, oversized or garbage; sizes up to beyond a context's first buffers."""
    maze = _maze(rng, W, H)
    for _ in range(n_batches):
        msgs = []
        size = int(rng.integers(0, 90)) if rng.random() < 0.2 else int(rng.integers(0, 12))
        # commrl's records of one cell in one batch go one by one (share_q): mostly distinct cells
        distinct = rng.permutation(W * H).tolist()
        for i in range(size):
            src = int(rng.integers(1, 8))
            x = int(rng.integers(-1, W + 1)) if rng.random() < 0.03 else int(rng.integers(W))
            y = int(rng.integers(H))
            if kind == "commrl" and i < len(distinct) and rng.random() < 0.97:
                x, y = distinct[i] % W, distinct[i] // W
            w = int(maze[y % H, x % W]) if rng.random() < 0.9 else int(rng.integers(-2, 18))
            if kind in ("dfs", "memory-greedy"):
                body = [x, y, w] if rng.random() < 0.95 else [x, y]
            elif kind == "frontier":
                tx, ty = (int(rng.integers(W)), int(rng.integers(H))) if rng.random() < 0.7 else (-1, -1)
                if rng.random() < 0.02:
                    tx = W + 3
                body = [x, y, w, tx, ty, int(rng.integers(-1, 300))]
            else:
                q = rng.normal(size=4).round(2)
                legal = np.array([not w & b for b in (1, 2, 4, 8)]) if 0 <= w <= 15 else np.ones(4, bool)
                payload = msgpack.packb(encode(x % W, y, q, legal), use_bin_type=True)
                body = None
            if body is not None:
                r = rng.random()
                if r < 0.02:
                    body[1] = True  # a bool is not an int here
                elif r < 0.03:
                    body = body + [1]  # a list of another length
                payload = bytes((0x90 | len(body),)) + b"".join(_int(v, rng) for v in body)
                if rng.random() < 0.005:
                    payload = msgpack.packb(list(range(300)))  # oversized
            if rng.random() < 0.02:
                payload = payload[:-1]
            elif rng.random() < 0.01:
                payload = payload + b"\x00"  # extra bytes after the message
            msgs.append((src, payload))
            if rng.random() < 0.05:
                msgs.append((src, payload))  # duplicated
        yield msgs


_MAKE = {"dfs": (DFS, {}), "frontier": (Frontier, {}), "commrl": (CommRL, {}),
         "commrl-noq": (CommRL, {"share_q": "false"}), "memory-greedy": (MemoryGreedy, {}),
         "memory-greedy-intent": (MemoryGreedy, {"share_intent": "true"})}


@pytest.mark.parametrize("kind", sorted(_MAKE))
@pytest.mark.parametrize("size", [(6, 5), (20, 17)])
def test_the_one_call_merge_is_the_one_by_one_merge(kind, size, mode, monkeypatch):
    used = []
    for module, name in ((batch_merge, "merge_messages"), (kernels, "commrl_receive")):
        def counted(*args, inner=getattr(module, name)):
            out = inner(*args)
            used.append(out is not None)
            return out
        monkeypatch.setattr(module, name, counted)
    rng = np.random.default_rng(zlib.crc32(f"{kind} {size}".encode()))
    W, H = size
    make, params = _MAKE[kind]
    fast, slow = (make(0, 8, W, H, np.random.default_rng(0), dict(params)) for _ in range(2))
    wire = {"commrl-noq": "commrl", "memory-greedy-intent": "frontier"}.get(kind, kind)
    if kind == "memory-greedy-intent":
        assert fast.share_intent
    taken = 0
    for t, msgs in enumerate(_batches(rng, W, H, wire)):
        fast.t = slow.t = t
        taken += _packed_equals_one_by_one(fast, slow, msgs)
    assert taken > 10  # the vectorised path is a common one (commrl's duplicate cells go one by one)
    if mode == "merge kernels":
        assert sum(used) > 10  # and the kernels' call is its common way
    else:
        assert not any(used)


def _random_marks(rng, W, H, k):
    maze = _maze(rng, W, H)
    xs = rng.integers(-1, W + 1, k) if rng.random() < 0.1 else rng.integers(0, W, k)
    ys = rng.integers(0, H, k)
    ws = np.where(rng.random(k) < 0.98, maze[ys % H, xs % W], rng.integers(-2, 18, k))
    ws = np.where(rng.random(k) < 0.2, -1, ws)
    return np.stack([xs, ys, ws], axis=1).astype(np.int64)


def test_merge_marks_xyw_is_the_numpy_merge():
    """The map's part alone: the same answer and the same arrays as KnownMap.merge_marks' numpy steps, on
    random maps (some cells sensed) and random marks, many of them inconsistent."""
    rng = np.random.default_rng(7)
    merged = 0
    for _ in range(400):
        W, H = int(rng.integers(2, 12)), int(rng.integers(2, 12))
        a, b = KnownMap(W, H), KnownMap(W, H)
        truth = _maze(rng, W, H)
        for _ in range(int(rng.integers(0, W * H))):
            x, y = int(rng.integers(W)), int(rng.integers(H))
            for m in (a, b):
                m.sense(x, y, int(truth[y, x]))
        marks = _random_marks(rng, W, H, int(rng.integers(0, 40)))
        got = batch_merge.merge_marks_xyw(a, marks)
        xs, ys, ws = marks[:, 0], marks[:, 1], marks[:, 2]
        inside = ((xs >= 0) & (xs < W) & (ys >= 0) & (ys < H) & (ws >= -1) & (ws <= 15)).all()
        want = bool(inside) and b.merge_marks(ys * W + xs, ws)
        assert got is want
        merged += want
        assert a.walls.tobytes() == b.walls.tobytes() and a.sensed.tobytes() == b.sensed.tobytes()
        assert a.visited.tobytes() == b.visited.tobytes()
    assert 40 < merged < 360


def test_a_copied_or_unpickled_map_merges_into_its_own_arrays():
    m = KnownMap(5, 4)
    assert batch_merge.merge_messages(m, [msgpack.packb([1, 1, 3])], batch_merge.MARKS) is not None
    for other in (copy.deepcopy(m), pickle.loads(pickle.dumps(m))):
        before = m.visited.copy()
        assert batch_merge.merge_messages(other, [msgpack.packb([2, 2, 0])], batch_merge.MARKS) is not None
        assert other.visited[2, 2] and (m.visited == before).all()


def test_a_copied_commrl_merges_into_its_own_table():
    a = CommRL(0, 4, 6, 5, np.random.default_rng(0), {})
    msg = msgpack.packb(encode(2, 2, np.array([0.5, 0.25, -1.0, 2.0]), np.ones(4, bool)), use_bin_type=True)
    assert a.receive_packed([(1, msg)])
    b = copy.deepcopy(a)
    Q = a.Q.copy()
    assert b.receive_packed([(2, msgpack.packb(encode(3, 3, np.array([1.0, 1.0, 1.0, 1.5]), np.ones(4, bool)),
                                                  use_bin_type=True))])
    assert (a.Q == Q).all() and not a.map.visited[3, 3] and b.map.visited[3, 3]


def _agent_state(agent):
    return _state(agent.strategy) + (agent.received, agent.rejected)


@pytest.mark.parametrize("strategy,params", [("dfs", {"comm": "event", "repeat": "4"}),
                                             ("frontier", {"comm": "event", "repeat": "4"}),
                                             ("commrl", {"comm": "voi", "repeat": "2"}),
                                             ("memory-greedy", {})])
def test_an_agent_merges_the_same_with_and_without_the_merge_kernels(strategy, params):
    """Whole agents over an episode's worth of inboxes (wrapped comm messages included): the same state,
    received and rejected counts, tick after tick."""
    rng = np.random.default_rng(11)
    W, H, n = 8, 7, 6
    wire = {"memory-greedy": "dfs"}.get(strategy, strategy)
    agents = {}
    for on in (True, False):
        agents[on] = Agent(0, n, W, H, strategy, 3, dict(params))
    maze = _maze(rng, W, H)
    batches = list(_batches(rng, W, H, wire, n_batches=60))
    try:
        for t, msgs in enumerate(batches):
            inbox = []
            for src, payload in msgs:
                src = src % n
                if rng.random() < 0.3:  # a wrapped message: the base and repeated packed marks
                    reps = b"".join(((int(c) * 16 + int(maze.reshape(-1)[c])).to_bytes(2, "big"))
                                    for c in rng.integers(0, W * H, int(rng.integers(1, 4))))
                    payload = b"\x92" + payload + msgpack.packb(reps, use_bin_type=True)
                inbox.append((src, payload))
            x, y = t % W, (t // W) % H
            obs = Observation(t=t, robot=0, x=x, y=y, walls=int(maze[y, x]), width=W, height=H, n_robots=n)
            for on, agent in agents.items():
                batch_merge.merge_on = on
                agent.sense(obs, inbox)
            assert _agent_state(agents[True]) == _agent_state(agents[False])
    finally:
        batch_merge.merge_on = True
    assert agents[True].received > 100


def _replay_numpy(Qa, li, nl, taken, occ, blocked, t, fresh, revisit, refused, ml, visited, own, known, pen,
                  alpha, gamma, sweeps):
    """MemoryGreedy._learn's replay lines in numpy (the reference of kernels.mg_replay)."""
    from swarm.robot.strategies.commrl import sweep_numpy

    n = Qa.shape[1]
    R = np.where(taken[nl], revisit, fresh)
    if occ is not None:
        R = np.where(occ[nl], refused, R)
    if blocked is not None:
        R = np.where(blocked[li] > t, refused, R)
    if ml:
        R = R - ml * (visited & ~own)[nl]
    if pen is not None:
        R = R - pen[nl]
    cont = (visited & known)[nl]
    sweep_numpy(Qa, li, np.where(cont, nl, n), R, alpha, gamma, sweeps)


def test_memory_greedys_replay_kernel_is_the_numpy_replay():
    rng = np.random.default_rng(3)
    owner = type("Owner", (), {})()
    done = 0
    for case in range(300):
        n = int(rng.integers(1, 60))
        Qa = rng.normal(size=(4, n)).round(1)
        Qa[rng.random((4, n)) < 0.2] = -1e9
        k = int(rng.integers(0, 4 * n + 1))
        li = np.sort(rng.choice(4 * n, k, replace=False)).astype(np.int64)
        nl = rng.integers(0, n, k).astype(np.int64)
        visited, own, known, taken = (rng.random(n) < 0.5 for _ in range(4))
        occ = rng.random(n) < 0.2 if rng.random() < 0.5 else None
        blocked = rng.integers(0, 10, 4 * n).astype(np.int64) if rng.random() < 0.5 else None
        pen = rng.normal(size=n).round(1) if rng.random() < 0.5 else None
        choices = [0.0, -0.0, 1.0, -0.5, 2.5]
        fresh, revisit, refused, ml = (float(rng.choice(choices)) for _ in range(4))
        if rng.random() < 0.05:
            fresh = float("nan")
        alpha, gamma, sweeps = float(rng.choice([0.1, 0.5, 1.0])), float(rng.choice([0.0, 0.9])), int(
            rng.integers(1, 6))
        a, b = Qa.copy(), Qa.copy()
        args = (li, nl, taken, occ, blocked, 5, fresh, revisit, refused, ml, visited, own, known, pen, alpha,
                gamma, sweeps)
        if kernels.mg_replay(owner, a, *args):
            done += 1
        else:
            assert (a.view(np.int64) == Qa.view(np.int64)).all()  # declined: nothing changed
            _replay_numpy(a, *args)
        _replay_numpy(b, *args)
        assert a.tobytes() == b.tobytes(), case
    assert done > 100
