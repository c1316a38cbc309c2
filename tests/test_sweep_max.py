"""The compiled sweep takes the processor's max for V when no value can become NaN, numpy's NaN-propagating
maximum otherwise: both give numpy's bits (the sweep against commrl.sweep_numpy, its reference)."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.robot import kernels
from swarm.robot.strategies.commrl import sweep, sweep_numpy
from tests.test_kernels import _pairs, _table


def _both(Qa, li, nxt, R, alpha, gamma, sweeps):
    ref, fast = Qa.copy(), Qa.copy()
    with np.errstate(all="ignore"):
        sweep_numpy(ref, li, nxt, R, alpha, gamma, sweeps)
    assert kernels.sweep(fast, nxt, li, R, alpha, gamma, 1.0 - alpha, sweeps)
    return ref, fast


@pytest.mark.parametrize("seed", range(6))
def test_ties_of_signed_zeros_across_actions_keep_numpys_first_operand(compiled, seed):  # noqa: F811
    rng = np.random.default_rng(100 + seed)
    n = 120
    Qa = rng.choice([0.0, -0.0, 1.0, -1.0], (4, n))  # many exact ties, +0 against -0 among them
    li, nl = _pairs(rng, n)
    R = rng.choice([0.0, 1.0, -2.0], li.size)
    ref, fast = _both(Qa, li, np.where(rng.random(li.size) < 0.8, nl, n), R, 0.5, 0.9, 20)
    assert fast.tobytes() == ref.tobytes()


@pytest.mark.parametrize("alpha, gamma", [(1.5, 0.99), (3.0, 0.999), (-0.5, 0.9)])
def test_a_sweep_that_can_overflow_takes_numpys_maximum(compiled, alpha, gamma):  # noqa: F811
    """|1 - alpha| + |alpha gamma| > 1: values may grow to inf and then NaN, where the two maxima differ."""
    rng = np.random.default_rng(7)
    n = 80
    Qa = _table(rng, n) * 1e290  # finite (the kernel declines an inf in the table)
    li, nl = _pairs(rng, n)
    R = rng.normal(0, 1e300, li.size)
    ref, fast = _both(Qa, li, nl, R, alpha, gamma, 200)
    assert not np.isfinite(ref).all(), "the case must reach non-finite values to test anything"
    assert fast.tobytes() == ref.tobytes()


def test_the_dispatcher_with_the_kernels_off_gives_the_same_bits(compiled):  # noqa: F811
    rng = np.random.default_rng(11)
    n = 150
    Qa = _table(rng, n)
    li, nl = _pairs(rng, n)
    R = rng.normal(0, 1, li.size)
    on, off = Qa.copy(), Qa.copy()
    sweep(on, li, nl, R, 0.5196, 0.8036, 66)
    kernels.set_enabled(False)
    try:
        sweep(off, li, nl, R, 0.5196, 0.8036, 66)
    finally:
        kernels.set_enabled(True)
    assert on.tobytes() == off.tobytes()
