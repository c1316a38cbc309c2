"""commrl's tick in three compiled calls (swarm.robot.kernels_commrl_c) plays the bits of the step by step
path: whole episodes digested both ways over the parameters its kernels read, its numpy sweep when the
compiled sweep declines, its repelling field from the dicts when a mirror cannot hold one, and the mirrors
the receive kernel keeps equal to the dicts they mirror after every merge."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.robot import kernels
from swarm.robot.kernels_commrl_c import ABSENT
from swarm.robot.strategies import commrl
from swarm.robot.strategies.commrl import CommRL
from tests.test_hot_paths import play


def _count(monkeypatch, obj, name):
    calls = []
    inner = getattr(obj, name)

    def counted(*args, **kwargs):
        calls.append(1)
        return inner(*args, **kwargs)

    monkeypatch.setattr(obj, name, counted)
    return calls


CASES = [
    ("commrl-v2", "japan2016hef", 0.05, 3, 16, {}),
    ("commrl-v2", "2015apec", 0.1, 7, 6, {"share_walls": "false"}),
    ("commrl-v2", "2013japan", 0.0, 2, 5, {"share_q": "false", "repel_ticks": "0"}),
    ("commrl-v2", "2013japan", 0.2, 4, 8, {"intent": "0.37", "rho": "5", "sweeps": "3", "collision": "2.5",
                                           "block_ticks": "1", "escape_after": "1"}),
    ("commrl-v2", "2015apec", 0.05, 5, 4, {"intent": "0", "alpha": "0.3", "gamma": "0.5"}),
    ("commrl-v1", "japan2016hef", 0.05, 3, 12, {}),
    ("commrl-v1", "2015apec", 0.1, 1, 4, {"share_walls": "false"}),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}-{c[4]}-{'-'.join(c[5]) or 'defaults'}")
def test_the_compiled_tick_plays_the_step_by_step_bits(compiled, monkeypatch, case):
    sid, maze, loss, seed, robots, params = case
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed, params=params)
    ticks = _count(monkeypatch, CommRL, "_decide_tick")
    fused = play(settings, 120)
    assert len(ticks) > 100 * robots  # the compiled tick is the way every robot decided
    monkeypatch.setattr(CommRL, "_TICK_KERNELS", False)
    n = len(ticks)
    assert play(settings, 120) == fused
    assert len(ticks) == n


def test_a_declined_sweep_runs_numpy_on_the_kernels_rewards(compiled, monkeypatch):
    """Rewards of -0.0 (no reward term but a signed zero) make the compiled sweep decline (kernels.py)."""
    settings = dict(maze="2013japan", strategy="commrl-v2", robots=4, loss=0.05, seed=1,
                    params={"alpha_r": "0", "beta_r": "-0.0", "revisit": "0", "kappa": "0"})
    numpy_sweeps = _count(monkeypatch, commrl, "sweep_numpy")
    fused = play(settings, 80)
    assert numpy_sweeps
    monkeypatch.setattr(CommRL, "_TICK_KERNELS", False)
    assert play(settings, 80) == fused


def _pair(params=None):
    made = []
    for fused in (True, False):
        s = CommRL(0, 8, 7, 6, np.random.default_rng(3), params or {})
        s._fusable = s._fusable and fused
        made.append(s)
    return made


def test_a_dict_its_mirror_cannot_hold_gives_the_field_from_the_dicts(compiled):
    """A teammate's cell off the map (no message puts one there) or a robot id off the team: the field is
    the dicts' (CommRL._repel), the same decisions."""
    a, b = _pair({"intent": "0.5"})
    for t, (x, y, walls) in enumerate([(0, 0, 0b1001), (1, 0, 0b0001), (1, 1, 0b0000), (2, 1, 0b0010)]):
        for s in (a, b):
            s.teammates[3] = (x + 1, y, t)
            s._intents[5] = (x, y + 1, t)
            if t == 1:
                s.teammates[6] = (9, -1, t)
            if t == 2:
                s.teammates.pop(6)
                s._intents[200] = (1, 1, t)
            s.observe(t, x, y, walls)
        got, want = a.decide(t, x, y), b.decide(t, x, y)
        assert got == want and a.Q.tobytes() == b.Q.tobytes() and a.phase == b.phase
        assert a._mirrors_clean() == (t == 0)


def test_the_mirrors_the_receive_kernel_keeps_are_the_dicts(compiled, monkeypatch):
    """After every merge in an episode (20% loss, so senders come and go, and intents are set and dropped):
    the teammates' mirror the kernel kept clean equals the mirror rebuilt from the dict; and at the end the
    intents (kept in their mirror alone) and the teammates are the dicts of the step by step path."""
    checked, made = [], []
    inner, init = CommRL.receive_packed, CommRL.__init__

    def receive_packed(self, msgs):
        out = inner(self, msgs)
        d, mr = self.teammates, self._mates_mr
        assert self._intents_dict is None  # (nothing asked for the dict)
        if not d.stale:
            fresh = np.empty_like(mr)
            assert commrl._mirror(d, fresh, self.map.width, self.map.height)
            n = self.n_robots
            length = int(mr[3 * n])
            assert mr[:length].tolist() == fresh[:length].tolist() == list(d)
            present = fresh[2 * n:3 * n] != ABSENT
            assert ((mr[2 * n:3 * n] != ABSENT) == present).all()
            for part in (slice(n, 2 * n), slice(2 * n, 3 * n)):
                assert (mr[part][present] == fresh[part][present]).all()
            checked.append(len(d))
        return out

    def keep(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(CommRL, "__init__", keep)
    settings = dict(maze="japan2016hef", strategy="commrl-v2", robots=10, loss=0.2, seed=5)
    with monkeypatch.context() as m:
        m.setattr(CommRL, "receive_packed", receive_packed)
        play(settings, 60)
    fused, made[:] = list(made), []
    monkeypatch.setattr(CommRL, "_TICK_KERNELS", False)
    play(settings, 60)
    assert len(checked) > 500 and max(checked) == 9
    assert len(fused) == len(made) == 10
    for a, b in zip(fused, made):
        assert list(a.teammates.items()) == list(b.teammates.items())
        assert list(a._intents.items()) == list(b._intents.items()) and a._intents
        assert a._intents_dict is not None and not a._intents_dict.stale


def test_a_copy_of_a_strategy_gets_its_own_tick_context(compiled):
    """The contexts are kept by the strategy's identity: a copy's tick writes into the copy's arrays, never
    into its original's."""
    import copy

    a, b = _pair()
    for s in (a, b):
        s.observe(0, 3, 3, 0b0101)
        s.decide(0, 3, 3)
    c = copy.deepcopy(a)
    c.observe(1, 2, 3, 0b1101)
    c.decide(1, 2, 3)
    assert c._tick() is not None and c._tick()[3] != a._tick()[3]
    for s in (a, b):
        s.observe(1, 3, 3, 0b0101)
    assert a.decide(1, 3, 3) == b.decide(1, 3, 3) and a.Q.tobytes() == b.Q.tobytes()


@pytest.mark.parametrize("row", [(0.0, -0.0), (-0.0, 0.0), (-0.0, -0.0), (-0.25, -0.0), (0.5, -0.0)])
def test_eq1_leaves_to_numpy_the_maxima_a_plain_max_could_give_otherwise(compiled, monkeypatch, row):
    """A next cell whose open actions hold both zeros (received values): numpy's max makes Eq. 1's
    update (the kernel's todo); the other rows the kernel's own max. The same Q either way."""
    a, b = _pair()
    calls = _count(monkeypatch, a, "_eq1")
    for s in (a, b):
        s.observe(0, 3, 3, 0b0101)  # open to the east and the west
        s.decide(0, 3, 3)
        ps, pa, expected, _ = s._last
        s.Q[expected, 1], s.Q[expected, 3] = row  # the cell it enters, its two open sides (walls as (3, 3))
        s.observe(1, expected % 7, expected // 7, 0b0101)
    got = a.decide(1, a._last[2] % 7, a._last[2] // 7)
    want = b.decide(1, b._last[2] % 7, b._last[2] // 7)
    assert got == want and a.Q.tobytes() == b.Q.tobytes()
    signs = {np.signbit(v) for v in row if v == 0.0 and max(row) == 0.0}
    assert len(calls) == int(len(signs) == 2)


def test_kernels_switched_off_for_a_while_leave_the_context_in_step(compiled):
    """Ticks decided with the kernels off refresh the model in Python; back on, the kept context takes the
    strategy's pair lists: the same decisions as a strategy that never used it."""
    a, b = _pair()
    path = [(3, 3, 0b0101), (2, 3, 0b1001), (2, 2, 0b0011), (1, 2, 0b1010), (1, 1, 0b1001), (2, 1, 0b0101),
            (2, 1, 0b0101), (1, 1, 0b1001), (3, 1, 0b0001), (4, 1, 0b0100)]  # back on: no new cell at first
    for t, (x, y, walls) in enumerate(path):
        kernels.set_enabled(not 3 <= t < 6)
        for s in (a, b):
            s.teammates[2] = (min(x + 2, 6), y, t)
            s.observe(t, x, y, walls)
        assert a.decide(t, x, y) == b.decide(t, x, y)
        assert a.Q.tobytes() == b.Q.tobytes() and a._li.tolist() == b._li.tolist()
    assert a._tick() is not None
