"""netem hands a large team's deliveries over with array operations (netem.core.VECTOR_DUE_PAIRS): the same
messages, receivers (in the same order), counts and link table as one pair at a time, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

import netem.core as core
from netem.core import Radio, RadioProfile
from swarm.grid import BROADCAST


def _play(monkeypatch, threshold: int, n: int, seed: int, ticks: int, profile: RadioProfile):
    """Every tick's due() result and the radio's counters, with the hand-over switched by ``threshold``."""
    monkeypatch.setattr(core, "VECTOR_DUE_PAIRS", threshold)
    traffic = np.random.default_rng(seed + 1000)  # the same traffic and liveness for both plays
    radio = Radio(n, profile, np.random.default_rng(seed))
    seen = []
    for t in range(ticks):
        live = sorted(int(k) for k in np.flatnonzero(traffic.random(n) < 0.85)) or [0]
        cells = {k: (int(traffic.integers(16)), int(traffic.integers(16))) for k in live}
        batches = {}
        for k in live:
            msgs = []
            for _ in range(int(traffic.integers(0, 4))):
                dst = BROADCAST if traffic.random() < 0.7 else int(traffic.integers(n))
                msgs.append((dst, bytes(traffic.integers(0, 256, int(traffic.integers(1, 300))).astype(np.uint8))))
            batches[k] = msgs
        tick = radio.submit(t, cells, batches)
        gone = set(live) - {k for k in live if traffic.random() < 0.9}  # some receivers leave before t + 1
        items, index = radio.due(t + 1, set(live) - gone if t % 3 else None)
        seen.append((items, list(index.items()), dict(tick)))
    return seen, dict(radio.totals), radio._counts.copy(), radio._bytes.copy()


@pytest.mark.parametrize("n, seed", [(3, 1), (16, 2), (64, 3)])
@pytest.mark.parametrize("profile", [RadioProfile(loss=0.05), RadioProfile(loss=0.3, range_px=400.0),
                                     RadioProfile(loss=0.0, bandwidth_bps=50_000.0)])
def test_the_vectorised_hand_over_is_the_loops_to_the_bit(monkeypatch, n, seed, profile):
    looped = _play(monkeypatch, 1 << 40, n, seed, 25, profile)
    vectorised = _play(monkeypatch, 0, n, seed, 25, profile)
    assert looped[0] == vectorised[0]  # messages, receivers in order, each one's indices, tick counts
    assert looped[1] == vectorised[1]
    assert np.array_equal(looped[2], vectorised[2]) and np.array_equal(looped[3], vectorised[3])
    assert sum(len(got) for items, index, _ in looped[0] for _, got in index) > 0  # something was delivered


def test_nothing_due_and_nobody_live_hand_over_nothing(monkeypatch):
    monkeypatch.setattr(core, "VECTOR_DUE_PAIRS", 0)
    radio = Radio(4, RadioProfile(loss=0.0), np.random.default_rng(1))
    assert radio.due(5) == ([], {})
    radio.submit(0, {k: (k, 0) for k in range(4)}, {0: [(BROADCAST, b"x")]})
    items, index = radio.due(1, set())  # every receiver gone: the message stays in flight
    assert items == [(0, b"x")] and dict(index) == {}
    assert radio.totals["msgs_delivered"] == 0 and radio.totals["msgs_in_flight"] == 3
