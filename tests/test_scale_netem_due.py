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


def _link_table_one_pair_at_a_time(radio: Radio) -> list[dict]:
    """The link table as netem built it before (8 scalar reads per pair): the reference."""
    rows = []
    for s, d in zip(*np.nonzero(radio._counts[:, 0])):
        row = {"src": int(s), "dst": int(d)}
        row |= {c: int(radio._counts[s, i, d]) for i, c in enumerate(core.COUNTERS)}
        row |= {f"bytes_{c}": int(radio._bytes[s, i, d]) for i, c in enumerate(core.COUNTERS)}
        for unit in ("", "bytes_"):
            row[f"{unit}in_flight"] = row[f"{unit}sent"] - sum(row[f"{unit}{c}"] for c in core.COUNTERS[1:])
        rows.append(row)
    return rows


@pytest.mark.parametrize("n", [1, 3, 40])
def test_the_link_table_is_the_per_pair_reference_keys_order_and_types_included(n):
    radio = Radio(n, RadioProfile(loss=0.2, range_px=700.0, bandwidth_bps=20_000.0), np.random.default_rng(1))
    traffic = np.random.default_rng(2)
    for t in range(15):
        cells = {k: (int(traffic.integers(32)), int(traffic.integers(32))) for k in range(n) if traffic.random() < 0.9}
        radio.submit(t, cells, {k: [(BROADCAST if traffic.random() < 0.8 else int(traffic.integers(n)),
                                     b"m" * int(traffic.integers(1, 200)))] for k in cells})
        radio.due(t + 1, set(cells))
    got, want = radio.link_table(), _link_table_one_pair_at_a_time(radio)
    assert [list(r.items()) for r in got] == [list(r.items()) for r in want]
    assert all(type(v) is int for r in got for v in r.values())
    assert n == 1 or any(r["in_flight"] or r["dropped_loss"] for r in got)  # the counters were exercised
