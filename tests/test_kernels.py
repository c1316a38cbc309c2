"""The compiled kernels (swarm.robot.kernels) give the bits of their pure fallbacks, and the learners' other
fast paths give the bits of the code they replace: the value sweeps against the numpy sweep, the goal
distances against the Python FIFO, commrl's repelling field against stamping one stencil after the other,
its message's clipping against numpy's, and whole episodes with the kernels off against the golden digests
(which the default path, kernels on, is held to by tests/test_golden.py)."""

from __future__ import annotations

import os

import msgpack
import numpy as np
import pytest

from swarm.robot import kernels, search
from swarm.robot.knowledge import KnownMap
from swarm.robot.strategies import commrl
from swarm.robot.strategies.commrl import CommRL, sweep, sweep_numpy
from tests.test_golden import GOLDEN, TICKS
from tests.test_hot_paths import play
from tests.test_search_fast import _one_by_one, _state
from world.maze import load_maze


def _table(rng, n, received=True):
    """An action-major Q table as the learners keep it: -1e9 for blocked actions, values elsewhere."""
    Qa = rng.normal(0, 3, (4, n))
    Qa[rng.random((4, n)) < 0.3] = -commrl.BIG
    if received:
        Qa[:, rng.random(n) < 0.1] = rng.choice([0.0, -0.0, 1.5, -65504.0], 4)[:, None]
    return Qa


def _pairs(rng, n):
    li = np.sort(rng.choice(4 * n, int(rng.integers(1, 3 * n)), replace=False))
    nl = rng.integers(0, n, li.size)
    return li, nl


@pytest.mark.parametrize("seed", range(12))
def test_the_compiled_sweep_is_the_numpy_sweep_bit_for_bit(compiled, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    Qa = _table(rng, n)
    li, nl = _pairs(rng, n)
    R = rng.normal(0, 1, li.size)
    R[rng.random(li.size) < 0.2] = 0.0  # +0.0 rewards tie V's zeros: the sum must not care
    cont = rng.random(li.size) < 0.7 if seed % 2 else None
    alpha, gamma = (0.5, 0.95) if seed < 6 else (float(rng.random()), float(rng.random()))
    sweeps = int(rng.integers(0, 30))
    nxt = nl if cont is None else np.where(cont, nl, n)
    ref, fast = Qa.copy(), Qa.copy()
    sweep_numpy(ref, li, nxt, R, alpha, gamma, sweeps)
    assert kernels.sweep(fast, nxt, li, R, alpha, gamma, 1.0 - alpha, sweeps)
    assert fast.tobytes() == ref.tobytes()
    both = Qa.copy()
    sweep(both, li, nl, R, alpha, gamma, sweeps, cont)  # the dispatcher the learners call
    assert both.tobytes() == ref.tobytes()


def test_the_compiled_sweep_declines_what_could_change_a_bit_and_numpy_runs(compiled):
    rng = np.random.default_rng(3)
    n = 50
    li, nl = _pairs(rng, n)
    for bad in ("negative zero reward", "nan reward", "inf in the table"):
        Qa = _table(rng, n, received=False)
        R = rng.normal(0, 1, li.size)
        if bad == "negative zero reward":
            R[0] = -0.0
        elif bad == "nan reward":
            R[1] = np.nan
        else:
            Qa[2, 3] = np.inf
        before = Qa.copy()
        assert not kernels.sweep(Qa, nl, li, R, 0.5, 0.95, 0.5, 12), bad
        assert Qa.tobytes() == before.tobytes(), "a declined sweep changes nothing"
        ref = Qa.copy()
        sweep_numpy(ref, li, nl, R, 0.5, 0.95, 12)
        sweep(Qa, li, nl, R, 0.5, 0.95, 12)
        assert Qa.tobytes() == ref.tobytes(), bad


def test_with_the_kernels_off_the_sweep_is_numpy():
    kernels.set_enabled(False)
    try:
        assert kernels.load() is None and kernels.reason
        rng = np.random.default_rng(5)
        Qa = _table(rng, 40)
        li, nl = _pairs(rng, 40)
        R = rng.normal(0, 1, li.size)
        assert not kernels.sweep(Qa.copy(), nl, li, R, 0.5, 0.95, 0.5, 3)
        ref, got = Qa.copy(), Qa.copy()
        sweep_numpy(ref, li, nl, R, 0.5, 0.95, 3)
        sweep(got, li, nl, R, 0.5, 0.95, 3)
        assert got.tobytes() == ref.tobytes()
    finally:
        kernels.set_enabled(True)


def _random_map(rng, maze_like):
    if maze_like:
        walls2d = load_maze(str(rng.choice(["2013japan", "japan2016hef"]))).walls
        H, W = walls2d.shape
        walls = walls2d.ravel().astype(np.uint8)
    else:
        W, H = (int(v) for v in rng.integers(1, 40, 2))
        walls = rng.integers(0, 16, W * H).astype(np.uint8)
    sensed = rng.random(W * H) < rng.random()
    return W, H, walls, sensed


@pytest.mark.parametrize("maze_like", [False, True])
def test_compiled_goal_distances_equal_the_fifo_reference(compiled, maze_like):
    rng = np.random.default_rng(11 + maze_like)
    for _ in range(40):
        W, H, walls, sensed = _random_map(rng, maze_like)
        sources = rng.choice(W * H, int(rng.integers(0, 12)), replace=True).astype(np.int64)
        want = search.bfs_to_sources_reference(walls.tolist(), sensed.tolist(), W, H, sources.tolist())
        assert kernels.distances_to_sources(walls, sensed, W, H, sources).tolist() == want
        m = KnownMap(W, H)
        m.walls[:] = walls.reshape(H, W)
        m.sensed[:] = sensed.reshape(H, W)
        assert kernels.map_distances(m, sources).tolist() == want
        m.sensed[:] = ~m.sensed  # the same map object, changed in place: the new contents count
        want2 = search.bfs_to_sources_reference(walls.tolist(), (~sensed).tolist(), W, H, sources.tolist())
        assert kernels.map_distances(m, sources).tolist() == want2


def test_a_source_off_the_map_goes_to_the_reference(compiled):
    W, H = 4, 3
    walls, sensed = np.zeros(W * H, dtype=np.uint8), np.ones(W * H, dtype=bool)
    with pytest.raises(IndexError):
        search.distances_to_sources(walls, sensed, W, H, np.array([W * H + 5]))
    with pytest.raises(IndexError):
        kernels.distances_to_sources(walls, sensed, W, H, np.array([W * H + 5]))


def _commrl(W=12, H=9, n_robots=8, **params):
    return CommRL(0, n_robots, W, H, np.random.default_rng(1), params)


@pytest.mark.parametrize("seed", range(6))
def test_the_repelling_field_is_the_stencils_stamped_one_by_one(either, seed):
    rng = np.random.default_rng(seed)
    s = _commrl(**({"intent": float(rng.choice([0.0, 1.0, 0.37]))} if seed else {}))
    W, H = s.map.width, s.map.height
    for t in range(8):
        s.t = t
        for k in range(int(rng.integers(0, 12))):
            s.teammates[int(rng.integers(1, 20))] = (int(rng.integers(0, W)), int(rng.integers(0, H)),
                                                     int(rng.integers(max(0, t - 4), t + 1)))
            s._intents[int(rng.integers(1, 20))] = (int(rng.integers(0, W)), int(rng.integers(0, H)),
                                                    int(rng.integers(max(0, t - 4), t + 1)))
            if rng.random() < 0.2:
                s.teammates.pop(int(rng.integers(1, 20)), None)
        assert s._repel().tobytes() == s._repel_reference().tobytes()
    s.teammates[99] = (W + 1, -1, s.t)  # a centre off the map (no message puts one there): stamped one by one
    assert s._repel().tobytes() == s._repel_reference().tobytes()


def test_the_message_clips_as_numpy_does():
    for v in (0.0, -0.0, 1.25, -70000.0, 70000.0, 65504.0, -65504.0, float("nan"), 1e-300):
        assert np.array(commrl._clip16(v)).tobytes() == np.array(np.clip(v, -commrl.F16_MAX,
                                                                         commrl.F16_MAX)).tobytes()


LEARNERS = sorted(c for c in GOLDEN if c[0].startswith(("commrl", "memory-greedy")))


@pytest.mark.parametrize("case", LEARNERS, ids=lambda c: "-".join(map(str, c)))
def test_with_the_kernels_off_every_learner_keeps_its_recorded_bits(case):
    """The fallback is pinned too: where no compiler is found, the same trajectories."""
    sid, maze, loss, seed, robots = case
    kernels.set_enabled(False)
    try:
        assert play(dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed), TICKS) == GOLDEN[case]
    finally:
        kernels.set_enabled(True)


def _commrl_batches(rng, W, H, share_intent):
    """commrl records as receive_packed sees them (msgpack bin), some malformed: bad marks, cells off the
    map, NaN or +inf values, -inf on the grid without walls, a value off the grid, two records of one cell."""
    maze = rng.integers(0, 16, (H, W))
    for _ in range(150):
        msgs = []
        for _ in range(int(rng.integers(0, 9))):
            src = int(rng.integers(1, 8))
            x, y = int(rng.integers(W)), int(rng.integers(H))
            w = int(maze[y, x])
            legal = np.array([not w & b for b in commrl.BITS]) & s_inside(W, H, x, y)
            q = rng.choice([0.0, -0.0, 1.5, -2.25, 70000.0, 3.0], 4)
            inside = None if rng.random() < 0.8 else s_inside(W, H, x, y)
            record = bytearray(commrl.encode(x, y, q, legal, inside))
            r = rng.random()
            if r < 0.03:
                record[4] = 3  # no such mark
            elif r < 0.06:
                record[0:2] = (W + 2).to_bytes(2, "little")
            elif r < 0.09:
                record[5:7] = np.array([np.nan], dtype="<f2").tobytes()
            elif r < 0.12:
                record[7:9] = np.array([np.inf], dtype="<f2").tobytes()
            elif r < 0.15:
                i = 5 + 2 * int(rng.integers(4))
                record[i:i + 2] = np.array([-np.inf], dtype="<f2").tobytes()
            record = bytes(record)
            if share_intent:
                record = commrl.encode_target(record, None if rng.random() < 0.3 else
                                              (int(rng.integers(W + 1)), int(rng.integers(H))))
            payload = msgpack.packb(record, use_bin_type=True)
            msgs.append((src, payload))
        yield msgs


def s_inside(W, H, x, y):
    return np.array([y > 0, x < W - 1, y < H - 1, x > 0])


@pytest.mark.parametrize("params", [{}, {"share_intent": True}, {"share_q": False}, {"share_walls": False}])
def test_the_compiled_commrl_merge_is_the_numpy_merge(compiled, params):
    rng = np.random.default_rng(len(str(params)))
    W, H = 6, 5
    fast, slow, one = (CommRL(0, 8, W, H, np.random.default_rng(0), params) for _ in range(3))
    for s in (fast, slow, one):
        s.observe(0, 2, 2, 0b0101)
        s._refresh_model()
    taken = 0
    for t, msgs in enumerate(_commrl_batches(rng, W, H, bool(params.get("share_intent")))):
        fast.t = slow.t = one.t = t
        kernels.set_enabled(True)
        got = fast.receive_packed(msgs)
        kernels.set_enabled(False)
        want = slow.receive_packed(msgs)
        kernels.set_enabled(True)
        assert got == want
        rejected = _one_by_one(one, msgs)
        if got:
            taken += 1
            assert rejected == 0
        else:
            assert _one_by_one(fast, msgs) == _one_by_one(slow, msgs) == rejected
        assert _state(fast) == _state(slow) == _state(one)
    assert taken > 20


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_rewards_are_decides_numpy_lines(compiled, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    dist = rng.integers(-1, 60, n).astype(np.float64)
    nl, src = rng.integers(0, n, 3 * n), rng.integers(0, n, 3 * n)
    visited = rng.random(n) < 0.5
    repel = np.where(rng.random(n) < 0.3, rng.random(n), 0.0)
    alpha_r, beta_r, revisit = ((1.0, -0.5, 0.2) if seed == 0 else
                                tuple(float(v) for v in rng.choice([-1.5, -0.0, 0.0, 0.3, 7.0], 3)))
    inv = np.where(dist >= 0, 1.0 / np.maximum(dist + 1.0, 1.0), 0.0)
    inv_n = inv[nl]
    want = alpha_r * (inv_n - inv[src]) + beta_r * (1.0 - inv_n)
    want -= revisit * visited[nl]
    want -= repel[nl]
    got = kernels.commrl_rewards(dist, nl, src, visited, repel, alpha_r, beta_r, revisit)
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("maze_like", [False, True])
def test_compiled_frontier_distances_are_the_search_from_the_frontier(compiled, maze_like):
    rng = np.random.default_rng(21 + maze_like)
    for _ in range(30):
        W, H, walls, sensed = _random_map(rng, maze_like)
        m = KnownMap(W, H)
        m.walls[:] = walls.reshape(H, W)
        m.sensed[:] = sensed.reshape(H, W)
        m.visited[:] = (rng.random(W * H) < 0.6).reshape(H, W)
        nl = rng.integers(0, W * H, int(rng.integers(0, 3 * W * H)))
        mine = rng.random(W * H) < 0.4
        for own in (mine, None):
            goals = np.zeros(W * H, dtype=bool)
            goals[nl[~m.visited.ravel()[nl]]] = True
            if own is not None:
                goals &= own
            want = search.bfs_to_sources_reference(walls.tolist(), sensed.tolist(), W, H,
                                                   np.flatnonzero(goals).tolist())
            assert kernels.frontier_distances(m, nl, own).tolist() == want


def _split_reference(width, height, starts, periods=None):
    """The sub-maze split as first written: one row of squared distances per robot, the first minimum."""
    ys, xs = np.divmod(np.arange(width * height), width)
    k2 = [1] * len(starts) if periods is None else [int(k) ** 2 for k in periods]
    d2 = np.stack([((xs - sx) ** 2 + (ys - sy) ** 2) * w for (sx, sy), w in zip(starts, k2)])
    return np.argmin(d2, axis=0)


@pytest.mark.parametrize("W, H, n", [(16, 16, 4), (32, 32, 64), (7, 5, 3), (1, 9, 5), (64, 64, 256)])
def test_the_shared_sub_maze_split_is_the_split_each_robot_computed(W, H, n):
    from swarm.grid import start_cells

    starts = start_cells(W, H, n)
    assert (commrl.sub_maze_owner(W, H, n) == _split_reference(W, H, starts)).all()
    periods = [1 + i % 3 for i in range(n)]
    assert (commrl.owner_of_starts(W, H, starts, periods) == _split_reference(W, H, starts, periods)).all()
    assert (commrl.owner_of_starts(W, H, starts[::-1]) == _split_reference(W, H, starts[::-1])).all()
    assert not commrl.sub_maze_owner(W, H, n).flags.writeable  # shared by the robots: nobody may change it


_LOAD = "from swarm.robot import kernels; print(kernels.load() is not None, kernels.reason)"


def test_processes_starting_together_build_one_library(tmp_path):
    """Robots start at once: one builds the library under the lock, the others wait for it and load it."""
    import subprocess
    import sys

    env = {**os.environ, "MAZESWARM_KERNEL_CACHE": str(tmp_path), "MAZESWARM_KERNELS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", _LOAD], env=env, stdout=subprocess.PIPE, text=True)
             for _ in range(4)]
    outs = [p.communicate(timeout=120)[0].split() for p in procs]
    if outs[0][0] == "False":
        pytest.skip(f"no compiled kernels here: {' '.join(outs[0][1:])}")
    assert all(o == ["True", "None"] for o in outs), outs
    assert len(list(tmp_path.glob("kernels-*.so"))) == 1
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob("*.c"))


def test_without_a_compiler_the_kernels_are_off_and_say_why(tmp_path):
    import subprocess
    import sys

    env = {**os.environ, "MAZESWARM_KERNEL_CACHE": str(tmp_path), "CC": str(tmp_path / "no-such-cc"),
           "MAZESWARM_KERNELS": "1"}
    out = subprocess.run([sys.executable, "-c", _LOAD], env=env, stdout=subprocess.PIPE, text=True,
                         timeout=120).stdout
    assert out.startswith("False no compiled kernels (FileNotFoundError"), out
    assert not list(tmp_path.glob("kernels-*.so"))


def test_a_compiler_that_rejects_the_source_is_said_on_stderr(tmp_path):
    import subprocess
    import sys

    false = tmp_path / "bad-cc"
    false.write_text("#!/bin/sh\necho 'kernels.c:1: error: something' >&2\nexit 1\n")
    false.chmod(0o755)
    env = {**os.environ, "MAZESWARM_KERNEL_CACHE": str(tmp_path / "cache"), "CC": str(false),
           "MAZESWARM_KERNELS": "1"}
    p = subprocess.run([sys.executable, "-c", _LOAD], env=env, capture_output=True, text=True, timeout=120)
    assert p.stdout.startswith(f"False {kernels.BUILD_FAILED}"), p.stdout
    assert "kernels.c:1: error: something" in p.stderr and "numpy fallback" in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_a_cache_other_users_can_write_is_refused(tmp_path):
    """A library loaded from a folder another user can write (a shared /tmp) would run their code."""
    import subprocess
    import sys

    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    env = {**os.environ, "MAZESWARM_KERNEL_CACHE": str(shared), "MAZESWARM_KERNELS": "1"}
    out = subprocess.run([sys.executable, "-c", _LOAD], env=env, stdout=subprocess.PIPE, text=True,
                         timeout=120).stdout
    assert out.startswith("False no compiled kernels (their cache"), out
    assert "writable by other users" in out
    assert not list(shared.glob("kernels-*.so"))


def test_the_compiled_model_refresh_is_the_numpy_refresh(compiled):
    rng = np.random.default_rng(8)
    W, H = 9, 7
    fast, slow = (_commrl(W, H) for _ in range(2))
    fast.Q[:] = rng.normal(0, 2, (W * H, 4)).round(1)
    slow.Q[:] = fast.Q
    for step in range(40):
        cells = rng.choice(W * H, int(rng.integers(0, 6)), replace=False)
        walls = rng.integers(0, 16, cells.size).astype(np.uint8)
        pushed = int(rng.integers(W * H))
        for s in (fast, slow):
            for c, w in zip(cells.tolist(), walls.tolist()):
                s.map.walls.reshape(-1)[c] = w  # as a merge (or a contradicting mark) leaves them
                s.map.sensed.reshape(-1)[c] = True
            if step % 7 == 3:
                s.Q[pushed] = -commrl.BIG  # a row some update pushed to the blocked value
        kernels.set_enabled(True)
        fast._refresh_model()
        kernels.set_enabled(False)
        slow._refresh_model()
        kernels.set_enabled(True)
        for name in ("_Qa", "_legal_a", "_known", "_walls_seen", "_li", "_src_l", "_nxt_l"):
            a, b = getattr(fast, name), getattr(slow, name)
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (step, name)


def test_memory_greedys_refresh_in_c_is_its_models_refresh(compiled):
    from swarm.robot.strategies.memory_greedy import MemoryGreedy

    rng = np.random.default_rng(9)
    W, H = 8, 6
    fast, slow = (MemoryGreedy(0, 4, W, H, np.random.default_rng(0), {}) for _ in range(2))
    fast.Q[:] = rng.normal(0, 2, (W * H, 4)).round(1)
    slow.Q[:] = fast.Q
    for step in range(30):
        cells = rng.choice(W * H, int(rng.integers(0, 5)), replace=False)
        walls = rng.integers(0, 16, cells.size).astype(np.uint8)
        for s in (fast, slow):
            s.map.walls.reshape(-1)[cells] = walls
            s.map.sensed.reshape(-1)[cells] = True
        kernels.set_enabled(True)
        fast._refresh()
        kernels.set_enabled(False)
        slow._refresh()
        kernels.set_enabled(True)
        assert fast._Qa.tobytes() == slow._Qa.tobytes(), step
        for name in ("known", "_legal_a", "_walls_seen", "li", "src_l", "nxt_l"):
            a, b = getattr(fast.model, name), getattr(slow.model, name)
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (step, name)
