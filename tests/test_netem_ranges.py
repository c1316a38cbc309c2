"""netem: per-sender transmit range (heterogeneous teams). A link s -> d exists iff distance <= range of s;
without per-robot ranges the radio is CORE's basic range (one range, symmetric links), bit for bit as
before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netem.core import Radio, RadioProfile
from swarm.grid import BROADCAST
from world.maze import load_maze


def radio(n: int, ranges=None, seed: int = 1, walls=None, **profile) -> Radio:
    return Radio(n, RadioProfile(**profile), np.random.default_rng(seed), walls, ranges=ranges)


def test_a_link_is_gated_by_the_senders_range_so_links_may_be_one_way():
    cells = {0: (0, 0), 1: (1, 0)}  # 72 px apart
    r = radio(2, ranges=(100.0, 50.0))
    tick = r.submit(0, cells, {0: [(BROADCAST, b"a")], 1: [(BROADCAST, b"b")]})
    got = r.deliveries(1)  # a packet counts as delivered when it arrives (netem.core)
    assert tick["msgs_delivered"] == 1 and tick["msgs_dropped_range"] == 1
    assert [(s, payload) for s, payload in got[1]] == [(0, b"a")]
    assert 0 not in got
    links = {(row["src"], row["dst"]): row for row in r.link_table()}
    assert links[(0, 1)]["delivered"] == 1 and links[(1, 0)]["dropped_range"] == 1


def test_a_robot_with_range_zero_still_hears_the_others():
    cells = {0: (0, 0), 1: (1, 0), 2: (2, 0)}
    r = radio(3, ranges=(0.0, 1500.0, 1500.0))
    r.submit(0, cells, {k: [(BROADCAST, bytes([k]))] for k in cells})
    got = r.deliveries(1)
    assert sorted(s for s, _ in got[0]) == [1, 2]
    assert sorted(s for s, _ in got[1]) == [2] and sorted(s for s, _ in got[2]) == [1]


@pytest.mark.parametrize("dist", [72.0, 48.0, 480.0])
def test_the_senders_range_links_at_equality(dist):
    cells = {0: (0, 0), 1: {72.0: (1, 0), 48.0: (0, 1), 480.0: (4, 8)}[dist]}
    exact = radio(2, ranges=(dist, 0.0))
    exact.submit(0, cells, {0: [(1, b"m")]})
    exact.deliveries(1)
    assert exact.totals["msgs_delivered"] == 1
    short = radio(2, ranges=(math.nextafter(dist, 0), 1500.0))
    short.submit(0, cells, {0: [(1, b"m")]})
    short.deliveries(1)
    assert short.totals["msgs_dropped_range"] == 1 and short.totals["msgs_delivered"] == 0


def _episode(r: Radio, seed: int, ticks: int = 150) -> list:
    """A random episode: robots wander, some die, everyone sends broadcasts and unicasts; every outcome."""
    rng = np.random.default_rng(seed)
    n = r.n
    out = []
    for t in range(ticks):
        live = [k for k in range(n) if rng.random() < 0.9]
        flat = rng.choice(256, size=len(live), replace=False)
        cells = {k: (int(c % 16), int(c // 16)) for k, c in zip(live, flat)}
        batches = {k: [(BROADCAST if rng.random() < 0.7 else int(rng.integers(n)),
                        bytes(int(rng.integers(1, 80)))) for _ in range(int(rng.integers(0, 3)))]
                   for k in live}
        tick = r.submit(t, cells, batches)
        got = {k: [(s, len(p)) for s, p in v] for k, v in sorted(r.deliveries(t + 1, set(live)).items())}
        out.append((tick, got, r.last_links.tolist()))
    return out + [r.link_table(), dict(r.totals), r.rng.random()]


@pytest.mark.parametrize("model", ["range", "gilbert", "walls"])
def test_every_robot_at_the_profiles_range_decides_exactly_as_no_ranges(model):
    walls = load_maze("2013japan").walls
    profile = {"range_px": 600.0, "loss": 0.2, "loss_model": model}
    plain = _episode(radio(6, None, seed=4, walls=walls, **profile), seed=9)
    same = _episode(radio(6, [600.0] * 6, seed=4, walls=walls, **profile), seed=9)
    assert plain == same
    # The episode must exercise the range at all: some pairs out of range, some delivered.
    assert plain[-2]["msgs_dropped_range"] > 0 and plain[-2]["msgs_delivered"] > 0


def test_per_robot_ranges_do_not_shift_the_loss_stream():
    # One draw per (message, potential receiver) whatever the ranges: after an episode the stream stands at
    # the same place, and a pair in range under both settings gets the same outcome.
    short = _episode(radio(5, [100.0, 300.0, 600.0, 900.0, 1500.0], seed=2, loss=0.3), seed=5)
    full = _episode(radio(5, None, seed=2, loss=0.3, range_px=1500.0), seed=5)
    assert short[-1] == full[-1]
    assert short[-2]["msgs_sent"] == full[-2]["msgs_sent"]
    assert short[-2]["msgs_dropped_range"] > 0
    for (_, got_short, _), (_, got_full, _) in zip(short[:-3], full[:-3]):
        for k, items in got_short.items():
            assert set(items) <= set(got_full.get(k, []))


@pytest.mark.parametrize("ranges, message", [
    ((100.0,), "one range per robot"),
    ((100.0, -1.0), "finite number >= 0"),
    ((100.0, math.inf), "finite number >= 0"),
    ((100.0, math.nan), "finite number >= 0"),
])
def test_bad_ranges_are_refused(ranges, message):
    with pytest.raises(ValueError, match=message):
        radio(2, ranges=ranges)


def test_per_robot_ranges_are_refused_with_the_wireless_ramp():
    with pytest.raises(ValueError, match="not wireless"):
        radio(2, ranges=(100.0, 200.0), loss_model="wireless")
