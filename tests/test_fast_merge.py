"""The merge of a tick's marks that remembers payloads already merged (Strategy.receive_packed) against the
reference path, message by message (Strategy.receive): the same map, the same teammates in the same order."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from swarm.grid import E, W
from swarm.robot import batch_merge
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategy import int_lists
from tests.test_search_fast import _one_by_one


@pytest.fixture(autouse=True)
def _numpy_merge(monkeypatch):
    """This file tests the numpy merge that remembers payloads (it runs when the compiled kernels are off
    or decline a batch); the one-call C merge, which needs no memory, is tests/test_merge_kernel.py's."""
    monkeypatch.setattr(batch_merge, "merge_on", False)


def _state(s):
    m = s.map
    return m.walls.tobytes(), m.sensed.tobytes(), m.visited.tobytes(), list(s.teammates.items())


def _consistent_walls(rng, w, h):
    """Walls of a w x h maze that agree on both sides of every wall (what honest teammates report)."""
    walls = np.zeros((h, w), dtype=np.int64)
    for y in range(h):
        for x in range(w):
            if x + 1 < w and rng.random() < 0.4:
                walls[y, x] |= E
                walls[y, x + 1] |= W
    return walls


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_repeated_marks_and_lies_merge_as_one_by_one(seed):
    """Robots that stand still or come back (most marks repeat payloads merged before), with a few lies
    (walls the map contradicts, which also change sensed cells on the one-by-one path) and [x, y] marks."""
    rng = np.random.default_rng(seed)
    w, h, n = 6, 5, 16
    truth = _consistent_walls(rng, w, h)
    fast, slow = (DFS(0, n, w, h, np.random.default_rng(0), {}) for _ in range(2))
    pos = [(int(rng.integers(w)), int(rng.integers(h))) for _ in range(n)]
    taken = hits = 0
    for t in range(300):
        fast.t = slow.t = t
        msgs = []
        for src in rng.permutation(np.arange(1, n))[: int(rng.integers(0, n))].tolist():
            if rng.random() < 0.2:
                x, y = pos[src]
                pos[src] = (min(w - 1, max(0, x + int(rng.integers(-1, 2)))), y)
            x, y = pos[src]
            walls = int(truth[y, x]) if rng.random() > 0.01 else int(rng.integers(16))
            body = [x, y, walls] if rng.random() < 0.95 else [x, y]
            msgs.append((src, msgpack.packb(body)))
            if rng.random() < 0.05:
                msgs.append((src, msgpack.packb(body)))  # a sender's mark twice
        rejected = _one_by_one(slow, msgs)
        known = sum(p in fast._merged_marks for _, p in msgs)
        if fast.receive_packed(msgs):
            taken += 1
            hits += known
            assert rejected == 0, "a batch with a bad message must go one by one"
        else:
            assert _one_by_one(fast, msgs) == rejected
        assert _state(fast) == _state(slow)
    assert taken > 200 and hits > 1000  # the path that skips known payloads is the common one


@pytest.mark.parametrize("k", [5, 17, 31, 40])
def test_a_batch_of_many_new_cells_merges_as_one_by_one(k):
    """Few fresh marks go through Python, more than FEW_NEW new cells or more than _FEW_MARKS marks through
    numpy: every size leaves what the reference leaves."""
    w, h = 8, 6
    truth = _consistent_walls(np.random.default_rng(k), w, h)
    cells = np.random.default_rng(k + 1).permutation(w * h)[:k].tolist()
    msgs = [(1 + i % 7, msgpack.packb([c % w, c // w, int(truth[c // w, c % w])]))
            for i, c in enumerate(cells)]
    fast, slow = (DFS(0, 8, w, h, np.random.default_rng(0), {}) for _ in range(2))
    fast.observe(0, 0, 0, int(truth[0, 0]))
    slow.observe(0, 0, 0, int(truth[0, 0]))
    assert fast.receive_packed(msgs) and _one_by_one(slow, msgs) == 0
    assert _state(fast) == _state(slow)


def test_a_sensed_cell_whose_walls_change_forgets_the_merged_marks():
    s, ref = (DFS(0, 4, 6, 5, np.random.default_rng(0), {}) for _ in range(2))
    mark = msgpack.packb([2, 2, 0])
    assert s.receive_packed([(1, mark)])
    _one_by_one(ref, [(1, mark)])
    assert mark in s._merged_marks
    # A (false) mark merged one by one: (3, 2) with a wall to the west gives (2, 2) a wall to the east.
    for r in (s, ref):
        r.merge_cell(2, 3, 2, W)
    assert s.map.resensed == 1 and int(s.map.walls[2, 2]) == E
    # The remembered mark now contradicts the map: refused, as the reference path refuses it.
    assert not s.receive_packed([(1, mark)])
    assert _one_by_one(s, [(1, mark)]) == _one_by_one(ref, [(1, mark)]) == 1
    assert _state(s) == _state(ref)


def test_an_honest_episode_never_resenses():
    s = DFS(0, 4, 6, 5, np.random.default_rng(0), {})
    truth = _consistent_walls(np.random.default_rng(5), 6, 5)
    for t, (x, y) in enumerate((x, y) for y in range(5) for x in range(6)):
        s.observe(t, x, y, int(truth[y, x]))
        assert s.receive_packed([(1, msgpack.packb([x, y, int(truth[y, x])]))])
    assert s.map.resensed == 0


@pytest.mark.parametrize("payload", [b"\x93\x01\x02", b"\x92\x01\xc3", b"\x93\x01\xc0\x02",
                                     b"\x83\x01\x02\x03"])
def test_int_lists_reads_only_fixarrays_of_fixints(payload):
    """A header of another length or type, or an item that is not a one-byte int, is never read as one: it
    is decoded (and here refused)."""
    assert int_lists([(1, payload)], (2, 3)) is None


def test_int_lists_equals_msgpack_on_small_and_large_ints():
    rng = np.random.default_rng(3)
    for _ in range(200):
        k, length = int(rng.integers(1, 10)), int(rng.choice([2, 3]))
        lo, hi = (-32, 128) if rng.random() < 0.7 else (-300, 300)
        lists = rng.integers(lo, hi, (k, length)).tolist()
        out = int_lists([(i, msgpack.packb(v)) for i, v in enumerate(lists)], (2, 3))
        assert out is not None and out.tolist() == lists
