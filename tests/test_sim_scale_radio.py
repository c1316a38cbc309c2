"""netem's tick, rewritten for large teams (whole-team views of the link tables, counts per message, a radix
sort for the hand-over, one gather per receiver), decides and counts exactly what the earlier code did: the
same deliveries in the same order, the same counters, link states and link tables, the same rng stream, for
every loss model, per-robot ranges, unicasts, several messages per sender, and receivers that leave."""

from __future__ import annotations

import numpy as np
import pytest

import netem.core as core
from netem.core import Radio, RadioProfile
from swarm.grid import BROADCAST
from tests.radio_reference import ReferenceRadio
from world.generate import generate_maze

WALLS = generate_maze(16, seed=3, loops=0.1).walls


def _traffic(n: int, seed: int, ticks: int, everyone: bool):
    """Per tick: the live robots' cells, their batches and who is still live to receive at t + 1."""
    rng = np.random.default_rng(seed + 1000)
    plan = []
    for t in range(ticks):
        whole = everyone or t % 4 == 0  # the whole team, one broadcast each (the large-team tick)
        live = list(range(n)) if whole else sorted(int(k) for k in np.flatnonzero(rng.random(n) < 0.85)) or [0]
        cells = {k: (int(rng.integers(16)), int(rng.integers(16))) for k in live}
        batches = {}
        for k in live:
            if whole:
                batches[k] = [(BROADCAST, bytes(rng.integers(0, 256, int(rng.integers(1, 40))).astype(np.uint8)))]
                continue
            msgs = []
            for _ in range(int(rng.integers(0, 4))):
                dst = BROADCAST if rng.random() < 0.7 else int(rng.integers(n))
                msgs.append((dst, bytes(rng.integers(0, 256, int(rng.integers(1, 300))).astype(np.uint8))))
            batches[k] = msgs
        gone = set() if whole else {k for k in live if rng.random() < 0.1}
        receive = None if t % 5 == 1 else set(live) - gone
        plan.append((cells, batches, receive, t % 2 == 0))
    return plan


def _play(cls, n: int, seed: int, ticks: int, profile: RadioProfile, ranges, everyone: bool):
    radio = cls(n, profile, np.random.default_rng(seed), WALLS if profile.loss_model == "walls" else None,
                ranges)
    seen = []
    for t, (cells, batches, receive, whole_inbox) in enumerate(_traffic(n, seed, ticks, everyone)):
        tick = radio.submit(t, cells, batches)
        links = radio.last_links.copy()
        if whole_inbox:
            got = radio.deliveries(t + 1, receive)
            got = [(k, list(v)) for k, v in got.items()]
        else:
            items, index = radio.due(t + 1, receive)
            assert all(type(v) is list and all(type(i) is int for i in v) for v in index.values())
            got = (items, list(index.items()))
        seen.append((dict(tick), links.tobytes(), got))
    return (seen, dict(radio.totals), radio._counts.copy(), radio._bytes.copy(), radio.link_table(),
            radio.rng.bit_generator.state, radio._busy_until.copy())


PROFILES = [RadioProfile(loss=0.05), RadioProfile(loss=0.3, range_px=400.0),
            RadioProfile(loss=0.0, bandwidth_bps=50_000.0, jitter_us=3000.0, tick_s=0.01),
            RadioProfile(loss=0.1, loss_model="wireless", range_px=500.0),
            RadioProfile(loss=0.2, loss_model="gilbert", burst_len=3.0, range_px=700.0),
            RadioProfile(loss=0.05, loss_model="walls", wall_loss=0.2)]


@pytest.mark.parametrize("threshold", [0, 1 << 40])  # the vectorised hand-over, and the loop
@pytest.mark.parametrize("n, seed, everyone", [(3, 1, False), (16, 2, False), (64, 3, False), (64, 4, True),
                                               (256, 5, True)])
@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: f"{p.loss_model}-{p.loss}-{p.bandwidth_bps:g}")
def test_the_tick_is_the_earlier_codes_to_the_bit(monkeypatch, threshold, n, seed, everyone, profile):
    monkeypatch.setattr(core, "VECTOR_DUE_PAIRS", threshold)
    ticks = 6 if n == 256 else 20
    new = _play(Radio, n, seed, ticks, profile, None, everyone)
    old = _play(ReferenceRadio, n, seed, ticks, profile, None, everyone)
    assert new[0] == old[0]  # every tick's counts, link states, deliveries in order
    assert new[1] == old[1] and new[4] == old[4] and new[5] == old[5]
    for a, b in zip(new[2:4] + new[6:], old[2:4] + old[6:]):
        assert np.array_equal(a, b)
    assert new[1]["msgs_delivered"] > 0
    assert profile.loss == 0 or new[1]["msgs_dropped_loss"] > 0


@pytest.mark.parametrize("everyone", [False, True])
def test_per_robot_ranges_decide_and_count_as_before(everyone):
    n = 32
    ranges = np.random.default_rng(9).uniform(100.0, 900.0, n).tolist()
    profile = RadioProfile(loss=0.1)
    new = _play(Radio, n, 7, 20, profile, ranges, everyone)
    old = _play(ReferenceRadio, n, 7, 20, profile, ranges, everyone)
    assert new[0] == old[0] and new[1] == old[1] and new[4] == old[4] and new[5] == old[5]
    assert np.array_equal(new[2], old[2]) and np.array_equal(new[3], old[3])
    assert new[1]["msgs_dropped_range"] > 0


def test_the_links_array_of_a_tick_is_its_own():
    """A caller that keeps a tick's last_links (world's recording) does not see the next tick's."""
    radio = Radio(4, RadioProfile(loss=0.0), np.random.default_rng(1))
    cells = {k: (k, 0) for k in range(4)}
    radio.submit(0, cells, {k: [(BROADCAST, b"x")] for k in cells})
    kept = radio.last_links
    assert (kept[~np.eye(4, dtype=bool)] == core.LINK_DELIVERED).all()
    radio.submit(1, cells, {})
    assert (kept[~np.eye(4, dtype=bool)] == core.LINK_DELIVERED).all() and not radio.last_links.any()
