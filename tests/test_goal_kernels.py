"""dfs-v3's decision in C (swarm.robot.kernels_goal_c) against its Python code: exact equality of one tick's
move, messages, heading, random stream and every piece of state from many random maps and states, and of
whole episodes (every robot-tick's move and message, digested as tests.test_hot_paths.play does) played
with the compiled decision, with the Python decision, and with every kernel off."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from swarm.grid import DIRS
from swarm.robot import kernels
from swarm.robot.strategies import dfs_v3
from swarm.robot.strategies.dfs_v3 import DFSv3
from tests.test_fast_walk import random_walls
from tests.test_golden_large import MIXED
from tests.test_hot_paths import play

pytestmark = pytest.mark.skipif(kernels.load() is None, reason=f"no compiled kernels: {kernels.reason}")

STATE = ("_move", "_blocked", "_refused", "_avoid", "_refused_until", "_goal", "_progress")


def _python_path(monkeypatch) -> None:
    """Every DFSv3 made from now on decides in Python (its searches still compiled)."""
    monkeypatch.setattr(DFSv3, "_compiled", lambda self: False)


def _kernels_off(monkeypatch) -> None:
    """Every kernel off in this process, as MAZESWARM_KERNELS=0 leaves them."""
    monkeypatch.setattr(kernels, "_lib", None)
    monkeypatch.setattr(kernels, "_tried", True)


def _counting(monkeypatch) -> list[int]:
    """Counts the compiled decisions taken (so a test comparing both paths sees the compiled one ran)."""
    calls = [0]
    real = dfs_v3._Compiled.decide

    def decide(self, *args):
        calls[0] += 1
        return real(self, *args)

    monkeypatch.setattr(dfs_v3._Compiled, "decide", decide)
    return calls


def _state(s: DFSv3) -> dict:
    if isinstance(s._c, dfs_v3._Compiled):
        return {k: v for k, v in s._c.export(s).items() if k in STATE}
    return {k: getattr(s, k) for k in STATE}


def _random_strategy(rng: np.random.Generator, compiled: bool, seed: int,
                     params: dict) -> tuple[DFSv3, int, int, int]:
    """A dfs-v3 robot in the middle of a random episode: a random map it half knows, teammates around it,
    last tick's move and the counters, refusals, avoided cells and a kept goal at random."""
    W, H = (int(v) for v in rng.integers(2, 12, 2))
    n_robots = int(rng.integers(2, 9))
    s = DFSv3(0, n_robots, W, H, np.random.default_rng(seed), params)
    if not compiled:
        s._c = False
    truth = random_walls(rng, W, H, 0.25)
    m = s.map
    p_sense, p_visit = rng.random(), rng.random()
    for c in range(W * H):
        if rng.random() < p_sense:
            m.sense(c % W, c // W, int(truth[c]))
            if rng.random() < p_visit:
                m.mark(c % W, c // W)
    x, y = int(rng.integers(W)), int(rng.integers(H))
    t = int(rng.integers(1, 60))
    s.observe(t, x, y, int(truth[y * W + x]))
    if rng.random() < 0.1:
        s.t = t - 1  # decide called for another tick than it observed: refusals count from its own tick
    for j in range(1, n_robots):
        if rng.random() < 0.6:
            dx, dy = [(0, 1), (1, 0), (0, -1), (-1, 0), (0, 0), (2, 1)][int(rng.integers(6))]
            tx, ty = min(max(x + dx, 0), W - 1), min(max(y + dy, 0), H - 1)
        else:
            tx, ty = int(rng.integers(W)), int(rng.integers(H))
        s.teammates[j] = (tx, ty, t if rng.random() < 0.8 else t - 1)
    cells = [(c % W, c // W) for c in range(W * H)]
    nbrs = [(x + dx, y + dy) for dx, dy, _ in DIRS.values() if 0 <= x + dx < W and 0 <= y + dy < H]
    if rng.random() < 0.8:
        kind = int(rng.integers(3))
        other = nbrs[int(rng.integers(len(nbrs)))] if nbrs else (x, y)
        src, dst = [((x, y), other), (other, (x, y)), (cells[int(rng.integers(len(cells)))], other)][kind]
        s._move = (src, dst, bool(rng.random() < 0.5))
    s._blocked = int(rng.integers(0, 6))
    s._refused = int(rng.integers(0, 4))
    for _ in range(int(rng.integers(0, 4))):
        c = int(rng.integers(W * H))
        s._refused_until[c] = t + int(rng.integers(-3, 4))
    for _ in range(int(rng.integers(0, 3))):
        s._avoid.add(nbrs[int(rng.integers(len(nbrs)))] if nbrs and rng.random() < 0.7 else
                     cells[int(rng.integers(len(cells)))])
    if rng.random() < 0.6:
        s._goal = int(rng.integers(W * H))
        s._progress = (int(rng.integers(0, 10)), t - int(rng.integers(0, 12)))
    return s, t, x, y


@pytest.mark.parametrize("params", [{}, {"patience": "2", "escape_after": "1", "avoid_ticks": "5",
                                         "skip_after": "1"}, {"share_walls": "false"}])
def test_one_tick_is_the_python_ticks_bits_from_random_maps_and_states(params):
    rng = np.random.default_rng(97)
    kinds = set()
    for i in range(1500):
        state = rng.bit_generator.state
        fast, t, x, y = _random_strategy(rng, True, i, params)
        rng.bit_generator.state = state
        slow, *_ = _random_strategy(rng, False, i, params)
        assert _state(fast) == _state(slow)
        hold = rng.random() < 0.15
        got = fast.hold(t, x, y) if hold else fast.decide(t, x, y)
        want = slow.hold(t, x, y) if hold else slow.decide(t, x, y)
        assert isinstance(fast._c, dfs_v3._Compiled)
        assert got == want, i
        assert fast.heading == slow.heading, i
        assert _state(fast) == _state(slow), i
        assert fast.rng.bit_generator.state == slow.rng.bit_generator.state, i
        kinds.add((hold, want[0], fast.heading[0] is not None, fast.rng.bit_generator.state
                   != np.random.default_rng(i).bit_generator.state))
    # Every branch was taken: holds, forward and backtracking moves, waits, and random side steps.
    assert {k[0] for k in kinds} == {False, True} and {k[1] for k in kinds} == {0, 1, 2, 3, 4}
    assert (False, 0, False, False) in kinds and any(k[3] for k in kinds) and any(k[2] for k in kinds)


def test_a_copy_or_a_pickle_goes_on_as_the_original():
    rng = np.random.default_rng(5)
    for i in range(200):
        s, t, x, y = _random_strategy(rng, True, i, {})
        s.decide(t, x, y)
        twin, pickled = copy.deepcopy(s), pickle.loads(pickle.dumps(s))
        assert twin._c is None and _state(twin) == _state(s) == _state(pickled)
        for k in (s, twin, pickled):
            k.observe(t + 1, x, y, int(k.map.walls[y, x]))
        assert s.decide(t + 1, x, y) == twin.decide(t + 1, x, y) == pickled.decide(t + 1, x, y)
        assert _state(twin) == _state(s) == _state(pickled)


EPISODES = [
    ("japan2016hef", "dfs-v3", 64, 0.05, 3, 120, {}),
    ("japan2016hef", "dfs-v3", 24, 0.2, 2, 100, {"patience": "3", "avoid_ticks": "1"}),
    ("japan2016hef", "dfs-tuned-v1", 32, 0.05, 6, 100, {}),
    ("2013japan", "dfs-v3", 16, 0.1, 4, 160, {"comm": "event"}),
    ("2013japan", "dfs-v3", 8, 0.05, 1, 200, {"escape_after": "1", "skip_after": "1"}),
    ("2013japan", "dfs-v3", 4, 0.0, 7, 250, {"share_walls": "false"}),
    ("2013japan", "dfs-v3", 4, 0.05, 4, 150, "team"),
]


def _settings(episode) -> tuple[dict, int]:
    maze, sid, robots, loss, seed, ticks, params = episode
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed)
    if params == "team":
        settings["team"] = MIXED  # speeds: hold on the ticks a robot does not move
    else:
        settings["params"] = params
    return settings, ticks


@pytest.mark.parametrize("episode", EPISODES, ids=lambda e: "-".join(map(str, e[:5])))
def test_an_episode_plays_the_same_with_the_compiled_decision_the_python_one_and_no_kernels(episode,
                                                                                          monkeypatch):
    settings, ticks = _settings(episode)
    with monkeypatch.context() as mp:
        calls = _counting(mp)
        fast = play(settings, ticks)
        assert calls[0] > 0
    with monkeypatch.context() as mp:
        _python_path(mp)
        assert play(settings, ticks) == fast
    with monkeypatch.context() as mp:
        _kernels_off(mp)
        calls = _counting(mp)
        assert play(settings, ticks) == fast
        assert calls[0] == 0


def test_share_intent_and_the_python_searches_keep_the_python_decision(monkeypatch):
    calls = _counting(monkeypatch)
    play(dict(maze="2013japan", strategy="dfs-v3", robots=4, loss=0.05, seed=2,
              params={"share_intent": "true"}), 40)
    monkeypatch.setattr(DFSv3, "goal_fields", False)
    play(dict(maze="2013japan", strategy="dfs-v3", robots=4, loss=0.05, seed=2), 40)
    assert calls[0] == 0
