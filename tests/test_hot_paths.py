"""The per-tick hot paths stay bit for bit what they were before they were made faster.

Each case plays the simulator (the same pure cores and message bytes as the processes) and digests everything
a run produces: metrics rows, trajectories, the radio's link table and totals, every delivery, and the wire
bytes of every message a tick sends (observations, batches, pos, flush, deliveries). The digests were recorded
with the code before the optimisations of experiments.bench_tick's account (README "Performance"), and again
with main's code at each merge (the team features: delivery counted on hand-over, sightings, periods, ranges;
then its revised strategies) before it was merged with these; a change that alters any of it, in any case,
fails here. The sim-equality tests (tests/test_runtime.py, tests/test_netem.py) then tie the processes to the
same bits.
"""

from __future__ import annotations

import hashlib
from collections import defaultdict

import numpy as np
import pytest

from netem.core import Radio, RadioProfile
from swarm import protocol as P
from swarm import seeding
from swarm.config import load_config_maze, resolve_run
from swarm.robot.agent import agent_from_setup
from swarm.robot.strategies import load
from tests.conftest import REPO
from world.core import World
from world.metrics import metrics_row

# name -> (settings, digest recorded before the optimisations); TICKS ticks each, 64 robots fewer
CASES = {
    "dfs-4": (dict(maze="2013japan", strategy="dfs-v2", robots=4, loss=0.05, seed=1),
              "a168fd76cbb7fc53"),
    "dfs-16-gilbert": (dict(maze="2015apec", strategy="dfs-v2", robots=16, loss=0.2, loss_model="gilbert",
                            burst_len=3.0, seed=5), "2b8ba5bb023db9f2"),
    "frontier-9-walls": (dict(maze="2011minos", strategy="frontier", robots=9, loss=0.1, loss_model="walls",
                              seed=3), "c0d6e2047e8ec233"),
    "commrl-6-slow-radio": (dict(maze="2013japan", strategy="commrl", robots=6, loss=0.0, range_px=400.0,
                                 bandwidth_bps=2_000.0, jitter_us=300_000.0, delay_us=100_000.0, seed=2),
                            "6eee0add43531dc3"),
    "memory-greedy-33-wireless": (dict(maze="2016apec", strategy="memory-greedy", robots=33, loss=0.05,
                                       loss_model="wireless", range_px=700.0, seed=9), "1d34e02a85a85c84"),
    "dfs-64": (dict(maze="2013japan", strategy="dfs-v2", robots=64, loss=0.05, seed=1), "e4868fad21109859"),
    # a mixed team: speed periods, corridor sensing (sightings in the observations), per-robot ranges
    "frontier-4-mixed-team": (dict(maze="2013japan", strategy="frontier", robots=4, loss=0.05, seed=4,
                                   team=str(REPO / "examples" / "teams" / "mixed.toml")), "cda45294134a5f25"),
}
TICKS = 120
# Radio alone: senders with several messages a tick (unicast and broadcast), jitter and a slow link (each
# sender's FIFO carries over ticks), robots that die, a receiver list that changes.
RADIO_DIGEST = "520103d2266c769e"


def play(settings: dict, ticks: int = TICKS) -> str:
    """Play like the processes do, digesting every row, cell, delivery and message byte."""
    cfg = resolve_run(**settings, max_ticks=ticks, stop_on_coverage=False)
    maze = load_config_maze(cfg)
    n = cfg.robots
    world = World(maze, list(cfg.starts), periods=cfg.periods)
    net = Radio(n, cfg.radio, seeding.stream(cfg.seed, seeding.NETEM),
                maze.walls if cfg.radio.loss_model == "walls" else None, cfg.ranges)
    H, W = maze.walls.shape
    cls = load(cfg.strategy_spec)
    setups = [P.RobotSetup(**setup) for setup in cfg.robot_setups()]
    agents = [agent_from_setup(k, n, W, H, cls, setup) for k, setup in enumerate(setups)]
    depths = cfg.depths
    h = hashlib.sha256()

    def eat(obj) -> None:
        h.update(repr(obj).encode() if not isinstance(obj, bytes) else obj)

    blobs: dict[int, bytes] = {}
    eat(metrics_row(world, None, {}))
    while world.t < ticks:
        t = world.t
        cells = world.live_cells()
        eat(P.encode_pos(t, cells, P.NetemSetup(**cfg.netem_setup()) if t == 0 else None))
        intents, batches = {}, {}
        for k, (x, y) in cells.items():
            seen = world.sense(k, depths[k])[1:] if depths is not None and depths[k] else ()
            obs = P.Observation(t=t, robot=k, x=x, y=y, walls=int(maze.walls[y, x]), width=W, height=H,
                                n_robots=n, setup=setups[k] if t == 0 else None, sightings=seen)
            wire = P.encode_obs(obs, blobs.get(k, P.EMPTY_DELIVERIES))
            eat(wire)
            got, inbox = P.decode_obs(wire)
            move, out = agents[k].step(got, inbox)
            batch = P.encode_batch(t, k, out, move)
            eat(batch)
            b = P.decode_batch(batch)
            intents[k], batches[k] = b.move, b.msgs
        stats = net.submit(t, cells, batches)
        due = net.deliveries(t + 1, set(cells))
        blobs = {k: P.encode_deliveries(msgs) for k, msgs in due.items()}
        flush = P.encode_flush(t, stats, intents, blobs, net.last_links.tobytes())
        eat(flush)
        f = P.decode_flush(flush)
        res = world.step(f.intents)
        eat(metrics_row(world, res, f.stats))
        eat(world.live_cells())
        blobs = f.deliveries
    eat(world.summary())
    eat(net.totals)
    eat(net.link_table())
    eat(np.asarray(world.visited).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(CASES))
def test_hot_paths_give_the_recorded_bits(name):
    settings, digest = CASES[name]
    assert play(settings, TICKS if settings["robots"] < 64 else 40) == digest


def play_radio(ticks: int = 150) -> str:
    rng = np.random.default_rng(4)
    n = 12
    radio = Radio(n, RadioProfile(loss=0.15, range_px=600.0, bandwidth_bps=20_000.0, jitter_us=80_000.0,
                                  delay_us=30_000.0), np.random.default_rng(8))
    h = hashlib.sha256()
    for t in range(ticks):
        live = [k for k in range(n) if not (k == 3 and t > 40) and not (k == 7 and 60 < t < 90)]
        cells = {k: (int(rng.integers(0, 16)), int(rng.integers(0, 16))) for k in live}
        batches = {}
        for k in live:
            msgs = []
            for _ in range(int(rng.integers(0, 4))):
                dst = -1 if rng.random() < 0.5 else int(rng.integers(0, n))
                msgs.append((dst, bytes(rng.integers(0, 256, int(rng.integers(1, 40))).astype(np.uint8))))
            batches[k] = msgs
        h.update(repr(radio.submit(t, cells, batches)).encode())
        h.update(radio.last_links.tobytes())
        h.update(repr(sorted(radio.deliveries(t + 1, set(live)).items())).encode())
    h.update(repr(radio.totals).encode() + repr(radio.link_table()).encode())
    return h.hexdigest()[:16]


def test_the_radio_gives_the_recorded_bits_with_fifos_jitter_and_deaths():
    assert play_radio() == RADIO_DIGEST


@pytest.mark.parametrize("count", [0, 1, 15, 16, 300, 65535, 65536])
def test_joined_deliveries_are_the_encoded_list_byte_for_byte(count):
    msgs = [(k % 70, bytes([k % 251]) * (k % 5)) for k in range(count)]
    assert P.join_deliveries([P.pack_delivery(s, p) for s, p in msgs]) == P.encode_deliveries(msgs)


def _reference_deliveries(radio: Radio, t: int, live):
    """Radio.deliveries as it was written before Radio.due: one message and one count at a time."""
    from netem.core import _DELIVERED

    out = defaultdict(list)
    msgs = nbytes = 0
    for receivers, src, payload, _ in radio._pending.pop(t, []):  # receivers: a bool row over the team
        got = [k for k in np.flatnonzero(receivers).tolist() if live is None or k in live]
        for k in got:
            out[k].append((src, payload))
        if got:
            radio._counts[src, _DELIVERED, got] += 1
            radio._bytes[src, _DELIVERED, got] += len(payload)
            msgs, nbytes = msgs + len(got), nbytes + len(got) * len(payload)
    for counts in (radio.totals, radio.tick_counts):
        counts["msgs_delivered"] += msgs
        counts["bytes_delivered"] += nbytes
        counts["msgs_in_flight"] -= msgs
        counts["bytes_in_flight"] -= nbytes
    return out


def test_due_hands_over_and_counts_what_one_message_at_a_time_did():
    def radios():
        return [Radio(10, RadioProfile(loss=0.3, range_px=500.0, jitter_us=400_000.0, bandwidth_bps=5_000.0),
                      np.random.default_rng(6)) for _ in range(2)]
    a, b = radios()
    rng = np.random.default_rng(2)
    for t in range(80):
        live = {k for k in range(10) if rng.random() > 0.2}
        cells = {k: (int(rng.integers(0, 16)), int(rng.integers(0, 16))) for k in sorted(live)}
        batches = {k: [(-1 if rng.random() < 0.6 else int(rng.integers(0, 10)),
                        bytes([k, t % 256]) * (t % 3 + 1)) for _ in range(int(rng.integers(0, 3)))]
                   for k in cells}
        assert a.submit(t, cells, batches) == b.submit(t, cells, batches)
        want = _reference_deliveries(a, t + 1, live if t % 3 else None)
        items, index = b.due(t + 1, live if t % 3 else None)
        assert {k: [items[i] for i in got] for k, got in index.items()} == dict(want)
        assert a.tick_counts == b.tick_counts and a.totals == b.totals
    assert a.link_table() == b.link_table()


@pytest.mark.parametrize("n", [1, 2, 4, 16])
def test_link_segments_are_what_the_upper_triangle_gives(n):
    from world.process import link_segments

    rng = np.random.default_rng(n)
    for _ in range(20):
        codes = rng.integers(0, 4, (n, n)).astype(np.uint8)
        np.fill_diagonal(codes, 0)
        pos = rng.integers(0, 16, (n, 2))
        both = np.maximum(codes, codes.T)  # the reference: the formula before the pairs were cached
        i, j = np.nonzero(np.triu(both >= P.LINK_LOST, 1))
        centres = pos.astype(float) + 0.5
        segments, delivered = link_segments(pos, codes.tobytes(), n)
        assert np.array_equal(segments, np.stack([centres[i], centres[j]], axis=1).reshape(-1, 2, 2))
        assert np.array_equal(delivered, both[i, j] == P.LINK_DELIVERED)
