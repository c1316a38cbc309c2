"""netem: fidelity to CORE's basic range model, profiles and radio files, the loss models, the CLI's error paths.

Statistical checks use a stated tolerance: TOL = 4.5 standard deviations of the estimator (about 7 in a million
two-sided for a normal estimate), computed from the model's own variance. Everything is seeded, so a test that
passes once passes always; the bounds say how far from the model's parameters the seeded sample may be.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from netem.config import RadioConfigError, profile_from_args, read_radio_file, resolve_profile
from netem.core import PROFILES, REPORTED, Radio, RadioProfile
from netem.models import WallLoss, WirelessLoss, walls_crossed
from swarm.grid import BROADCAST, cell_to_px
from swarm.sim import simulate
from tests.conftest import REPO, read_csv, run_swarm
from world.maze import E, N, S, W, load_maze
from world.metrics import METRIC_COLUMNS

TOL = 4.5  # standard deviations
# The reference scenario of the paper's code (herolab-uga/MazeCommRL, maze.xml), if the shared data is beside
# the repository; the tests use MAZE_XML_LIKE, our own CORE 4.x file with the same WLAN.
REFERENCE_XML = REPO.parent / "shared" / "core" / "maze.xml"
MAZE_XML_LIKE = """<?xml version="1.0" encoding="UTF-8"?>
<scenario compiled="true" name="maze.xml" version="1.0" xmlns="nmfPlan" xmlns:CORE="coreSpecific">
  <network id="wlan5" name="wlan5">
    <type>wireless</type>
    <member type="channel">wlan5/wireless</member>
    <channel id="wlan5/wireless" name="wireless">
      <type domain="CORE">basic_range</type>
      <parameter name="range">1500.0</parameter>
      <parameter name="bandwidth">54000000</parameter>
      <parameter name="jitter">0.0</parameter>
      <parameter name="delay">20000</parameter>
      <parameter name="error">0.0</parameter>
    </channel>
  </network>
</scenario>
"""


@pytest.fixture
def maze_xml(tmp_path) -> str:
    path = tmp_path / "maze.xml"
    path.write_text(MAZE_XML_LIKE)
    return str(path)


# -- helpers ------------------------------------------------------------------------------------------------

def make_radio(n: int, seed: int = 1, walls: np.ndarray | None = None, **profile) -> Radio:
    return Radio(n, RadioProfile(**profile), np.random.default_rng(seed), walls)


def open_grid(width: int, height: int) -> np.ndarray:
    """A walls array with only the outer border closed."""
    walls = np.zeros((height, width), dtype=np.uint8)
    walls[0, :] |= N
    walls[-1, :] |= S
    walls[:, 0] |= W
    walls[:, -1] |= E
    return walls


def add_wall(walls: np.ndarray, x: int, y: int, side: int) -> None:
    """Close one wall on both of its sides, as world.maze records walls."""
    dx, dy, opposite = {N: (0, -1, S), E: (1, 0, W), S: (0, 1, N), W: (-1, 0, E)}[side]
    walls[y, x] |= side
    walls[y + dy, x + dx] |= opposite


def broadcast_outcomes(radio: Radio, cells: dict[int, tuple[int, int]], ticks: int) -> np.ndarray:
    """Every live robot broadcasts one small packet per tick; return delivered[t, src, dst] (bool)."""
    n = radio.n
    got = np.zeros((ticks, n, n), dtype=bool)
    for t in range(ticks):
        radio.submit(t, cells, {k: [(BROADCAST, b"x" * 16)] for k in cells})
        for k, items in radio.deliveries(t + 1, set(cells)).items():
            for s, _ in items:
                got[t, s, k] = True
    return got


def run_lengths(seq: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a 1-D bool array, leaving out runs cut by either end."""
    padded = np.r_[False, seq, False].astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, ends = edges[::2], edges[1::2]
    keep = (starts > 0) & (ends < len(seq))
    return (ends - starts)[keep]


def binomial_ok(k: int, n: int, p: float) -> bool:
    return abs(k - n * p) <= TOL * math.sqrt(n * p * (1 - p)) + 1e-9


# -- 1. fidelity to CORE's basic range model ----------------------------------------------------------------

def test_positions_are_core_canvas_pixels():
    assert cell_to_px(0, 0) == (42.0, 25.0)
    assert cell_to_px(1, 0) == (114.0, 25.0)  # cells are 72 px wide
    assert cell_to_px(0, 1) == (42.0, 73.0)  # and 48 px high, y growing south
    assert cell_to_px(15, 15) == (42.0 + 72 * 15, 25.0 + 48 * 15)


@pytest.mark.parametrize("a,b,dist", [((0, 0), (1, 0), 72.0), ((3, 4), (3, 5), 48.0),
                                      ((0, 0), (4, 8), 480.0)])  # 288^2 + 384^2 = 480^2: exact in floats
def test_a_link_exists_iff_distance_le_range_equality_links(a, b, dist):
    cells = {0: a, 1: b}
    exact = make_radio(2, range_px=dist)
    exact.submit(0, cells, {0: [(BROADCAST, b"m")]})
    exact.deliveries(1)
    assert exact.totals["msgs_delivered"] == 1  # distance == range: linked (CORE unlinks only at d > range)
    short = make_radio(2, range_px=math.nextafter(dist, 0))
    short.submit(0, cells, {0: [(BROADCAST, b"m")]})
    short.deliveries(1)
    assert short.totals["msgs_dropped_range"] == 1 and short.totals["msgs_delivered"] == 0


def test_default_range_connects_a_whole_16x16_maze():
    corners = {0: (0, 0), 1: (15, 0), 2: (0, 15), 3: (15, 15)}
    r = make_radio(4)
    r.submit(0, corners, {k: [(BROADCAST, b"m")] for k in corners})
    r.deliveries(1)
    assert r.totals["msgs_delivered"] == 12 and r.totals["msgs_dropped_range"] == 0


@pytest.mark.parametrize("p", [0.05, 0.3])
def test_loss_rate_per_receiver_and_packet_within_binomial_bounds(p):
    cells = {k: (k, 0) for k in range(5)}
    got = broadcast_outcomes(make_radio(5, seed=2, loss=p), cells, 2000)
    off = ~np.eye(5, dtype=bool)
    trials = int(off.sum()) * len(got)
    drops = trials - int(got[:, off].sum())
    assert binomial_ok(drops, trials, p), (drops, trials * p)
    for s in range(5):  # every directed link, separately
        for k in range(5):
            if s != k:
                assert binomial_ok(int((~got[:, s, k]).sum()), len(got), p)


def test_two_receivers_drop_the_same_packet_independently():
    p, ticks = 0.3, 20000
    got = broadcast_outcomes(make_radio(3, seed=3, loss=p), {0: (0, 0), 1: (1, 0), 2: (2, 0)}, ticks)
    d1, d2 = ~got[:, 0, 1], ~got[:, 0, 2]
    both = int((d1 & d2).sum())
    assert binomial_ok(both, ticks, p * p), (both, ticks * p * p)  # P(both) = p^2
    assert binomial_ok(int((d1 & ~d2).sum()), ticks, p * (1 - p))


def test_delay_and_jitter_are_bounded_and_seeded():
    # tick 1 ms so that latency shows in ticks: delay 20 ms +- 10 ms jitter, 100 B take 14.8 us at 54 Mbps.
    def due_offsets(seed: int) -> np.ndarray:
        r = make_radio(2, seed=seed, delay_us=20000.0, jitter_us=10000.0, tick_s=0.001)
        cells, ticks, arrived = {0: (0, 0), 1: (1, 0)}, 2000, {}
        for t in range(ticks + 40):
            if t < ticks:
                r.submit(t, cells, {0: [(1, t.to_bytes(4, "big") + bytes(96))]})
            for _, payload in r.deliveries(t, {1}).get(1, []):
                arrived[int.from_bytes(payload[:4], "big")] = t
        return np.array([arrived[t] - t for t in range(ticks)])

    a = due_offsets(1)
    serialisation = 100 * 8 / 54e6
    lo, hi = math.ceil((0.010 + serialisation) / 0.001), math.ceil((0.030 + serialisation) / 0.001)
    assert a.min() >= lo and a.max() <= hi  # bounded by delay +- jitter
    assert a.min() <= lo + 1 and a.max() >= hi - 1  # and the jitter does spread over the whole interval
    # The offset is ceil((delay + serialisation + J u) / tick), u ~ U(-1, 1): its mean and sd, numerically.
    u = np.linspace(-1, 1, 200_001)
    ideal = np.ceil((0.020 + serialisation + 0.010 * u) / 0.001 - 1e-9)
    assert abs(a.mean() - ideal.mean()) <= TOL * ideal.std() / math.sqrt(len(a))
    assert np.array_equal(a, due_offsets(1)) and not np.array_equal(a, due_offsets(2))
    # Without jitter every packet takes exactly ceil((delay + serialisation) / tick).
    r = make_radio(2, delay_us=20000.0, tick_s=0.001)
    r.submit(0, {0: (0, 0), 1: (1, 0)}, {0: [(1, bytes(100))]})
    assert [t for t in range(40) if r.deliveries(t)] == [21]


def test_paper_numbers_deliver_next_tick_and_maze_xml_delay_too():
    for name in ("paper", "maze-xml"):
        r = Radio(2, PROFILES[name], np.random.default_rng(1))
        r.submit(5, {0: (0, 0), 1: (3, 3)}, {0: [(BROADCAST, bytes(1000))]})
        assert r.deliveries(6) == {1: [(0, bytes(1000))]}, name


def test_54mbps_serialisation_and_a_sender_fifo_whose_backlog_carries_over_ticks():
    # 8 packets of 675,000 B each tick: 0.1 s each at 54 Mbps, 0.8 s of air per 0.5 s tick, so the queue never
    # drains. Packet g (0-based, over all ticks) finishes at (g + 1) * 0.1 s, arrives 0.2 us later, and is due
    # at the first tick after that: (g + 1) // 5 + 1.
    size, per_tick, ticks = 675_000, 8, 3
    r = make_radio(3)
    cells = {0: (0, 0), 1: (1, 0), 2: (2, 0)}
    arrivals: dict[int, list[int]] = {}
    for t in range(12):
        if t < ticks:
            batch = {0: [(1, (t * per_tick + i).to_bytes(4, "big") + bytes(size - 4)) for i in range(per_tick)]}
            if t == 0:
                batch[2] = [(1, b"small")]  # another sender's queue is its own
            r.submit(t, cells, batch)
        for s, payload in r.deliveries(t, set(cells)).get(1, []):
            arrivals.setdefault(t, []).append(-1 if s == 2 else int.from_bytes(payload[:4], "big"))
    assert arrivals == {1: [0, 1, 2, 3, -1], 2: [4, 5, 6, 7, 8], 3: [9, 10, 11, 12, 13], 4: [14, 15, 16, 17, 18],
                        5: [19, 20, 21, 22, 23]}
    assert all(t == (g + 1) // 5 + 1 for t, gs in arrivals.items() for g in gs if g >= 0)


def test_unicast_out_of_range_counts_dropped_range_and_never_reaches_a_third_robot():
    cells = {0: (0, 0), 1: (1, 0), 2: (2, 0), 3: (15, 15)}
    r = make_radio(4, range_px=200.0)
    tick = r.submit(0, cells, {0: [(3, b"far"), (1, b"near"), (BROADCAST, b"all")]})
    assert tick["msgs_sent"] == 1 + 1 + 3 and tick["msgs_dropped_range"] == 1 + 1  # 3 is out of range twice
    assert tick["msgs_tx"] == 3
    got = r.deliveries(1)
    assert got == {1: [(0, b"near"), (0, b"all")], 2: [(0, b"all")]}
    links = {(x["src"], x["dst"]): x for x in r.link_table()}
    assert links[(0, 3)]["sent"] == 2 and links[(0, 3)]["dropped_range"] == 2
    assert links[(0, 2)]["sent"] == 1  # the unicast to 1 was never a delivery attempt to 2


@pytest.mark.parametrize("model", ["range", "wireless", "gilbert", "walls"])
def test_counters_identity_per_link_and_in_total(model):
    rng = np.random.default_rng(7)
    n = 6
    r = make_radio(n, seed=5, walls=open_grid(16, 16), loss=0.2, range_px=400.0, loss_model=model)
    for t in range(300):
        cells = {k: (int(rng.integers(16)), int(rng.integers(16))) for k in range(n) if rng.random() < 0.85}
        batches = {k: [(BROADCAST if rng.random() < 0.6 else int(rng.integers(n)), bytes(int(rng.integers(1, 500))))
                       for _ in range(int(rng.integers(0, 3)))] for k in cells}
        tick = r.submit(t, cells, batches)
        r.deliveries(t + 1, set(cells))
        # With the paper's delay everything sent at t arrives at t + 1: the tick's row closes.
        assert tick["msgs_sent"] == (tick["msgs_delivered"] + tick["msgs_dropped_range"]
                                     + tick["msgs_dropped_loss"])
        assert tick["msgs_in_flight"] == tick["bytes_in_flight"] == 0
    tot = r.totals
    for unit in ("msgs", "bytes"):
        assert tot[f"{unit}_sent"] == sum(tot[f"{unit}_{c}"] for c in REPORTED[1:])
    links = r.link_table()
    for row in links:
        assert row["sent"] == row["delivered"] + row["dropped_range"] + row["dropped_loss"] + row["in_flight"]
        assert row["bytes_sent"] == (row["bytes_delivered"] + row["bytes_dropped_range"]
                                     + row["bytes_dropped_loss"] + row["bytes_in_flight"])
    for c in REPORTED:
        assert sum(row[c] for row in links) == tot[f"msgs_{c}"]
        assert sum(row[f"bytes_{c}"] for row in links) == tot[f"bytes_{c}"]
    assert tot["msgs_dropped_loss"] > 0 and tot["msgs_dropped_range"] > 0 and tot["msgs_in_flight"] == 0


def test_a_packet_counts_as_delivered_when_it_arrives_and_in_flight_until_then():
    # delay 5 s at 0.5 s ticks, no serialisation time: a packet sent at t is due at t + 10.
    r = make_radio(2, delay_us=5e6, bandwidth_bps=math.inf)
    cells = {0: (0, 0), 1: (1, 0)}
    ticks = []
    for t in range(5):
        ticks.append(r.submit(t, cells, {0: [(BROADCAST, b"abc")]}))
        assert r.deliveries(t + 1, set(cells)) == {}
    assert ticks[0]["msgs_sent"] == 1 and ticks[0]["msgs_delivered"] == 0 and ticks[0]["msgs_in_flight"] == 1
    tot = r.totals
    assert (tot["msgs_sent"], tot["msgs_delivered"]) == (5, 0)
    assert (tot["msgs_in_flight"], tot["bytes_in_flight"]) == (5, 15)
    (link,) = r.link_table()
    assert (link["sent"], link["delivered"], link["in_flight"], link["bytes_in_flight"]) == (5, 0, 5, 15)
    # Nothing more is sent; the five arrive at ticks 10..14, each counted in the tick that hands it over.
    arrived = []
    for t in range(5, 15):
        tick = r.submit(t, cells, {})
        got = r.deliveries(t + 1, set(cells))
        arrived.append((t + 1, tick["msgs_delivered"], tick["msgs_in_flight"], len(got.get(1, []))))
    assert arrived == ([(t, 0, 0, 0) for t in range(6, 10)] + [(t, 1, -1, 1) for t in range(10, 15)]
                       + [(15, 0, 0, 0)])
    assert (r.totals["msgs_delivered"], r.totals["msgs_in_flight"]) == (5, 0)
    assert r.link_table()[0]["delivered"] == 5 and r.link_table()[0]["in_flight"] == 0


def test_a_packet_whose_receiver_left_before_it_arrived_stays_in_flight():
    r = make_radio(3)
    r.submit(0, {0: (0, 0), 1: (1, 0), 2: (2, 0)}, {0: [(BROADCAST, b"hi")]})
    assert r.deliveries(1, {0, 1}) == {1: [(0, b"hi")]}  # robot 2 left the run at tick 1
    assert (r.totals["msgs_sent"], r.totals["msgs_delivered"], r.totals["msgs_in_flight"]) == (2, 1, 1)
    links = {(x["src"], x["dst"]): x for x in r.link_table()}
    assert links[(0, 1)]["in_flight"] == 0 and links[(0, 2)]["in_flight"] == 1


@pytest.mark.parametrize("field,value,needle", [
    ("delay_us", 1e12, "delay must be between 0 and 86400000000 us"),
    ("delay_us", 1e300, "delay must be between"),
    ("delay_us", math.inf, "delay must be between"),
    ("jitter_us", 86_400e6 + 1, "jitter must be between"),
    ("tick_s", 5e-5, "tick must be between 0.1 ms"),
    ("tick_s", 3601.0, "tick must be between"),
    ("bandwidth_bps", 0.5, "bandwidth must be at least 1 bit/s"),
    ("delay_us", math.nan, "delay must be between"),
])
def test_radio_times_are_bounded(field, value, needle):
    with pytest.raises(ValueError, match=needle.replace("(", r"\(")):
        RadioProfile(**{field: value})


def test_the_longest_radio_times_schedule_without_overflow():
    import warnings

    r = make_radio(2, delay_us=86_400e6, jitter_us=86_400e6, tick_s=1e-4, bandwidth_bps=1.0, seed=3)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        r.submit(10**7, {0: (0, 0), 1: (1, 0)}, {0: [(BROADCAST, bytes(64 * 1024))] * 3})
    due = sorted(r._pending)
    # 3 packets of 64 KiB at 1 bit/s queue behind each other; delay + jitter adds up to 2 days.
    assert len(due) == 3 and all(10**7 < d < 10**7 + (3 * 524288 + 2 * 86400) / 1e-4 + 2 for d in due)
    assert r.totals["msgs_in_flight"] == 3 and r.totals["msgs_delivered"] == 0


def test_a_radio_file_with_an_endless_delay_is_an_error_naming_the_file(tmp_path):
    f = tmp_path / "slow.json"
    f.write_text('{"delay_us": 1e300}')
    with pytest.raises(RadioConfigError, match="slow.json: delay must be between 0 and 86400000000 us"):
        resolve_profile("paper", f)


def test_same_seed_same_deliveries():
    def trace(seed: int) -> list:
        r = make_radio(4, seed=seed, loss=0.3, jitter_us=50000.0)
        cells = {0: (0, 0), 1: (1, 0), 2: (5, 5), 3: (9, 9)}
        out = []
        for t in range(200):
            r.submit(t, cells, {k: [(BROADCAST, bytes([t % 256, k]))] for k in cells})
            out.append(dict(r.deliveries(t + 1)))
        return out + [r.totals, r.link_table()]

    assert trace(1) == trace(1)
    assert trace(1) != trace(2)


@pytest.mark.parametrize("model", ["range", "wireless", "gilbert", "walls"])
def test_the_loss_stream_does_not_shift_when_range_changes(model):
    # Robots 0 and 1 are 72 px apart (in range at both ranges); 2 and 3 are in range only at the long one. The
    # 0 <-> 1 outcomes must be identical: the same draws, whatever happens to the others.
    # (wireless: loss-range 100 px > 72 px, so 0 <-> 1 keeps loss p at both ranges.)
    cells = {0: (0, 0), 1: (1, 0), 2: (8, 8), 3: (12, 3)}
    kw = dict(loss=0.3, loss_model=model, loss_range_px=100.0)
    short = broadcast_outcomes(make_radio(4, seed=9, walls=open_grid(16, 16), range_px=200.0, **kw), cells, 3000)
    long = broadcast_outcomes(make_radio(4, seed=9, walls=open_grid(16, 16), range_px=1500.0, **kw), cells, 3000)
    assert np.array_equal(short[:, 0, 1], long[:, 0, 1]) and np.array_equal(short[:, 1, 0], long[:, 1, 0])
    assert not short[:, 0, 2].any() and long[:, 0, 2].any()


def test_the_loss_stream_does_not_shift_when_a_receiver_dies():
    # (A dead robot sends nothing, so it removes its own packets' draws; as a receiver it changes nothing.)
    def outcomes(cells: dict) -> list:
        r = make_radio(3, seed=4, loss=0.3)
        out = []
        for t in range(500):
            r.submit(t, cells, {0: [(BROADCAST, b"m")]})
            out.append(1 in r.deliveries(t + 1))
        return out

    assert outcomes({0: (0, 0), 1: (1, 0), 2: (2, 0)}) == outcomes({0: (0, 0), 1: (1, 0)})


# -- 2. profiles and radio files ----------------------------------------------------------------------------

def test_shipped_profiles():
    paper, xml = PROFILES["paper"], PROFILES["maze-xml"]
    assert (paper.delay_us, paper.bandwidth_bps, paper.jitter_us, paper.range_px, paper.loss) == (0.2, 54e6, 0.0,
                                                                                                   1500.0, 0.0)
    assert xml.delay_us == 20000.0 and xml.bandwidth_bps == 54e6 and xml.loss_model == "range"


def test_a_scenario_like_the_reference_reads_as_the_maze_xml_profile(maze_xml):
    prof = resolve_profile("paper", maze_xml)
    assert prof.name == "core:maze.xml"
    assert {k: v for k, v in prof.to_dict().items() if k != "name"} == \
        {k: v for k, v in PROFILES["maze-xml"].to_dict().items() if k != "name"}


@pytest.mark.skipif(not REFERENCE_XML.is_file(), reason=f"reference scenario not found at {REFERENCE_XML}")
def test_reference_core_scenario_reads_as_the_maze_xml_profile(maze_xml):
    assert read_radio_file(REFERENCE_XML) == read_radio_file(maze_xml)


CORE4_WLAN = """<?xml version="1.0"?>
<scenario xmlns="nmfPlan"><network id="wlan1"><type>wireless</type>
  <channel id="wlan1/wireless"><type domain="CORE">basic_range</type>
    <parameter name="range">{range}</parameter><parameter name="error">{error}</parameter>
    {more}
  </channel></network></scenario>
"""


def test_core_xml_error_is_a_percentage_and_missing_parameters_take_cores_defaults(tmp_path):
    f = tmp_path / "s.xml"
    f.write_text(CORE4_WLAN.format(range=600, error=5, more=""))
    got = read_radio_file(f)
    assert got == {"name": "core:s.xml", "range_px": 600.0, "loss": 0.05, "bandwidth_bps": 54e6, "jitter_us": 0.0,
                   "delay_us": 5000.0}  # CORE's basic_range defaults for what the file leaves out
    f.write_text(CORE4_WLAN.format(range=600, error=5, more='<parameter name="bandwidth">0</parameter>'))
    assert read_radio_file(f)["bandwidth_bps"] == math.inf  # CORE: 0 = no rate limit


def test_core_5_to_9_xml_format(tmp_path):
    f = tmp_path / "new.xml"
    f.write_text("""<scenario name="x"><networks><network id="1" name="wlan1" type="WIRELESS_LAN"/></networks>
      <mobility_configurations><mobility_configuration node="1" model="basic_range">
        <configuration name="range" value="275"/><configuration name="bandwidth" value="11000000"/>
        <configuration name="jitter" value="10"/><configuration name="delay" value="20000"/>
        <configuration name="error" value="2.5"/><configuration name="promiscuous" value="0"/>
      </mobility_configuration></mobility_configurations></scenario>""")
    prof = resolve_profile("paper", f)
    assert (prof.range_px, prof.bandwidth_bps, prof.jitter_us, prof.delay_us, prof.loss) == (275, 11e6, 10, 20000,
                                                                                             0.025)


def _scenario(networks: str, mobility: str = "") -> str:
    """A CORE 5-9 scenario shaped like CORE's writer's (core/xml/corexml.py): networks, then devices, then the
    mobility configurations, if any."""
    return ("<?xml version='1.0' encoding='UTF-8'?>\n<scenario name='/tmp/x.xml'>\n"
            f"  <networks>{networks}</networks>\n"
            f"  <devices><device id='1' name='n1' type='mdr'><position x='10.0' y='20.0'/></device></devices>"
            + (f"\n  <mobility_configurations>{mobility}</mobility_configurations>" if mobility else "")
            + "\n</scenario>\n")


def _mobility(node: str, model: str, **values: str) -> str:
    confs = "".join(f"<configuration name='{k}' value='{v}'/>" for k, v in values.items())
    return f"<mobility_configuration node='{node}' model='{model}'>{confs}</mobility_configuration>"


def test_core_wlan_without_a_mobility_block_takes_cores_defaults(tmp_path):
    """CORE's writer leaves <mobility_configuration> out when nothing differs from the defaults, and CORE then
    loads BasicRangeModel's defaults (Session.add_node gives every WLAN basic_range)."""
    f = tmp_path / "default.xml"
    wlan = "<network id='3' name='wlan3' icon='' canvas='1' model='basic_range' type='WIRELESS_LAN'>" \
           "<position x='294.0' y='149.0'/></network>"
    f.write_text(_scenario(wlan))
    assert read_radio_file(f) == {"name": "core:default.xml", "range_px": 275.0, "bandwidth_bps": 54e6,
                                  "jitter_us": 0.0, "delay_us": 5000.0, "loss": 0.0}
    # A block for another model (ns-2 script mobility) leaves the basic_range defaults as they are.
    f.write_text(_scenario(wlan, _mobility("3", "ns2script", file="/tmp/moves.txt", refresh_ms="50")))
    assert read_radio_file(f)["range_px"] == 275.0
    # The block of this WLAN sets what it names; what it leaves out stays CORE's default.
    f.write_text(_scenario(wlan, _mobility("3", "basic_range", range="800", error="10")))
    got = read_radio_file(f)
    assert (got["range_px"], got["loss"], got["delay_us"]) == (800.0, 0.1, 5000.0)


def test_core_first_wireless_network_in_document_order_is_used(tmp_path):
    f = tmp_path / "two.xml"
    nets = ("<network id='1' type='SWITCH'/><network id='7' type='WIRELESS_LAN'/>"
            "<network id='8' type='WIRELESS_LAN'/>")
    f.write_text(_scenario(nets, _mobility("8", "basic_range", range="100") + _mobility("7", "basic_range",
                                                                                      range="700")))
    assert read_radio_file(f)["range_px"] == 700.0
    # CORE 4.x: a wireless network's channel that names no CORE type is basic_range (xmlparser1).
    f.write_text("<scenario xmlns='nmfPlan'><network id='w'><type>wireless</type><channel id='w/c'>"
                 "<parameter name='range'>321</parameter></channel></network></scenario>")
    assert read_radio_file(f)["range_px"] == 321.0


def _wireless(**values: str) -> str:
    confs = "".join(f"<configuration name='{k}' value='{v}'/>" for k, v in values.items())
    return (f"<network id='4' name='n4' icon='' canvas='1' type='WIRELESS'><position x='170.0' y='184.0'/>"
            f"{f'<wireless>{confs}</wireless>' if values else ''}</network>")


def test_core_9_wireless_node_maps_to_the_wireless_loss_model(tmp_path):
    f = tmp_path / "w.xml"
    f.write_text(_scenario(_wireless(**{"movement": "1", "max-range": "720.0", "bandwidth": "11000000",
                                        "delay": "20000", "jitter": "0", "loss-range": "360.0",
                                        "loss-factor": "0.5", "loss": "5.0"})))
    got = read_radio_file(f)
    assert got == {"name": "core:w.xml", "loss_model": "wireless", "range_px": 720.0, "bandwidth_bps": 11e6,
                   "delay_us": 20000.0, "jitter_us": 0.0, "loss_range_px": 360.0, "loss_factor": 0.5,
                   "loss": 0.05}
    # What the block leaves out, or the whole block, takes CORE 9's defaults (core/nodes/wireless.py).
    f.write_text(_scenario(_wireless()))
    assert read_radio_file(f) == {"name": "core:w.xml", "loss_model": "wireless", "range_px": 400.0,
                                  "bandwidth_bps": 54e6, "delay_us": 5000.0, "jitter_us": 0.0,
                                  "loss_range_px": 300.0, "loss_factor": 1.0, "loss": 0.0}


def test_core_9_wireless_scenario_runs_as_the_wireless_flags_do(tmp_path):
    f = tmp_path / "w.xml"
    f.write_text(_scenario(_wireless(**{"max-range": "720.0", "loss-range": "360.0", "loss": "5.0",
                                        "delay": "0"})))
    maze = load_maze("2013japan")
    by_file = simulate(maze, "dfs", loss=None, range_px=None, seed=4, max_ticks=80, radio=str(f))
    by_flags = simulate(maze, "dfs", loss=0.05, range_px=720.0, seed=4, max_ticks=80, loss_model="wireless",
                        loss_range=360.0, profile=RadioProfile(delay_us=0.0, bandwidth_bps=54e6))
    assert by_file.radio.profile.loss_model == "wireless"
    assert by_file.rows == by_flags.rows and by_file.summary["comm"] == by_flags.summary["comm"]


def test_json_and_toml_files_and_the_precedence_profile_then_file_then_flags(tmp_path, maze_xml):
    j = tmp_path / "r.json"
    j.write_text(json.dumps({"loss": 0.1, "range_px": 700, "loss_model": "gilbert", "burst_len": 3}))
    t = tmp_path / "r.toml"
    t.write_text('loss = 0.1\nrange_px = 700\nloss_model = "gilbert"\nburst_len = 3\n')
    a, b = resolve_profile("maze-xml", j), resolve_profile("maze-xml", t)
    assert a == b and a.name == "r"  # named after the file
    assert (a.loss, a.range_px, a.loss_model, a.burst_len, a.delay_us) == (0.1, 700.0, "gilbert", 3.0, 20000.0)
    c = resolve_profile("maze-xml", j, loss=0.2, range_px=None, burst_len=5.0)  # None = flag not given
    assert (c.loss, c.range_px, c.burst_len) == (0.2, 700.0, 5.0)
    x = resolve_profile("paper", maze_xml, loss=0.05, range_px=500.0)
    assert (x.loss, x.range_px, x.delay_us) == (0.05, 500.0, 20000.0)


def test_flags_resolve_like_the_processes_do(tmp_path):
    import argparse

    ns = argparse.Namespace(profile="maze-xml", radio=None, loss=0.1, range=None, loss_model="walls",
                            loss_range=None, loss_factor=None, burst_len=None, wall_loss=0.2, tick_ms=250.0)
    prof = profile_from_args(ns)
    assert (prof.loss, prof.range_px, prof.loss_model, prof.wall_loss, prof.tick_s, prof.delay_us) == \
        (0.1, 1500.0, "walls", 0.2, 0.25, 20000.0)
    assert profile_from_args(argparse.Namespace()) == PROFILES["paper"]  # flags a parser lacks count as not given


@pytest.mark.parametrize("name,text,needle", [
    ("u.json", '{"loss": 0.1, "lost": 2}', "unknown key 'lost'"),
    ("t.json", '{"loss": "high"}', "loss must be a number"),
    ("b.json", '{"loss": true}', "loss must be a number"),
    ("m.json", '{"loss": 0.1,', "m.json:1:"),
    ("l.json", "[1, 2]", "expected a JSON object"),
    ("r.json", '{"loss": 1.5}', "loss must be in [0, 1]"),
    ("g.toml", 'loss = 0.9\nloss_model = "gilbert"\nburst_len = 2', "burst length >= p / (1 - p)"),
    ("x.toml", 'loss = 0.1\nwall_loss = [', "malformed TOML"),
    ("k.toml", 'loss_model = "fading"', "unknown loss model 'fading'"),
    ("c.toml", "tick_s = 0.1", "tick_s is the run's clock"),
    ("bad.xml", "<scenario><network></scenario>", "bad.xml:1:"),
    ("none.xml", "<scenario><network id='n1'/></scenario>", "no WLAN with a basic_range model"),
    ("switch.xml", "<scenario><networks><network id='1' type='SWITCH'/></networks></scenario>",
     "no CORE 9 wireless node"),
    ("moves.xml", "<scenario><networks><network id='4' type='WIRELESS'><wireless>"
                  "<configuration name='movement' value='0'/></wireless></network></networks></scenario>",
     "movement '0'"),
    ("w100.xml", "<scenario><networks><network id='4' type='WIRELESS'><wireless>"
                 "<configuration name='loss' value='150'/></wireless></network></networks></scenario>",
     "loss is a percentage"),
    ("wnan.xml", "<scenario><networks><network id='4' type='WIRELESS'><wireless>"
                 "<configuration name='max-range' value='far'/></wireless></network></networks></scenario>",
     "max-range is not a number"),
    ("slow.xml", CORE4_WLAN.format(range=100, error=0, more='<parameter name="delay">1e12</parameter>'),
     "delay must be between 0 and 86400000000 us"),
    ("nan.xml", CORE4_WLAN.format(range="far", error=0, more=""), "range is not a number"),
    ("pct.xml", CORE4_WLAN.format(range=100, error=150, more=""), "error is a percentage"),
])
def test_bad_radio_files_give_a_one_line_error_naming_the_file(tmp_path, name, text, needle):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(RadioConfigError) as e:
        resolve_profile("paper", f)
    msg = str(e.value)
    assert needle in msg and str(f) in msg and "\n" not in msg, msg


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True, timeout=60)


@pytest.mark.e2e
@pytest.mark.parametrize("content,extra,needle", [
    ('{"loss": 0.1, "colour": "blue"}', [], "colour"),
    ('{"loss": 0.1', [], "malformed JSON"),
    (None, [], "no such file"),
    ('{"loss": 0.1}', ["--loss-model", "fading"], "--loss-model"),
    ('{"loss": 0.1}', ["--wall-loss", "2"], "--wall-loss"),
    ('{"loss": 0.1}', ["--burst-len", "0.5"], "--burst-len"),
    ('{"loss": 0.9}', ["--loss-model", "gilbert", "--burst-len", "2"], "burst length"),
])
def test_swarm_run_rejects_bad_radio_settings_with_one_line_and_exit_2(tmp_path, content, extra, needle):
    f = tmp_path / "bad.json"
    if content is not None:
        f.write_text(content)
    p = run_cli("swarm.run", "--maze", "2012japan-ef", "--radio", str(f), *extra, "--out", str(tmp_path / "out"))
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr and needle in lines[0], p.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.e2e
@pytest.mark.parametrize("args,needle", [
    (["--radio", "/no/such/radio.xml"], "/no/such/radio.xml"),
    (["--loss", "1.5"], "--loss"),
    (["--burst-len", "0.5", "--loss-model", "gilbert"], "--burst-len"),
    (["--maze", "2012japan-ef"], "unrecognized"),  # netem reads no maze: the walls come from world
])
def test_netem_rejects_bad_radio_settings_with_one_line_and_exit_2(args, needle):
    p = run_cli("netem", "--run-id", "x", "--connect", "tcp/127.0.0.1:1", *args)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and needle in p.stderr, p.stderr
    assert "Traceback" not in p.stderr


# -- 4. loss models beyond CORE -----------------------------------------------------------------------------

def test_range_model_drops_come_in_runs_of_mean_one_over_one_minus_p():
    p = 0.3
    got = broadcast_outcomes(make_radio(6, seed=11, loss=p), {k: (k, 0) for k in range(6)}, 4000)
    runs = np.concatenate([run_lengths(~got[:, s, k]) for s in range(6) for k in range(6) if s != k])
    mean, var = 1 / (1 - p), p / (1 - p) ** 2  # geometric run length
    assert abs(runs.mean() - mean) <= TOL * math.sqrt(var / len(runs)), (runs.mean(), mean)


def test_wireless_model_ramps_loss_from_loss_range_to_max_range_like_core_9():
    model = WirelessLoss(range_px=720.0, loss=0.05, loss_range_px=360.0, loss_factor=1.0)
    d = np.array([0.0, 144.0, 360.0, 504.0, 648.0, 720.0])
    assert np.allclose(model.loss_probability(d), [0.05, 0.05, 0.05, 0.4, 0.8, 1.0])
    half = WirelessLoss(range_px=720.0, loss=0.05, loss_range_px=360.0, loss_factor=0.5)
    assert np.allclose(half.loss_probability(d), [0.05, 0.05, 0.05, 0.2, 0.4, 0.5])
    assert WirelessLoss(1000.0, 0.0, None, 1.0).loss_range == 750.0  # CORE 9's 300 of 400 px
    # Statistically, through the radio: receivers 2, 7, 9 cells east (144, 504, 648 px) and 10 (720 px = max range:
    # CORE 9 unlinks at distance >= max-range).
    cells = {0: (0, 0), 1: (2, 0), 2: (7, 0), 3: (9, 0), 4: (10, 0)}
    kw = dict(loss=0.05, range_px=720.0, loss_range_px=360.0)
    radio = make_radio(5, seed=12, loss_model="wireless", **kw)
    got = broadcast_outcomes(radio, cells, 4000)
    for k, p in ((1, 0.05), (2, 0.4), (3, 0.8)):
        assert binomial_ok(int((~got[:, 0, k]).sum()), len(got), p), k
    link = next(x for x in radio.link_table() if (x["src"], x["dst"]) == (0, 4))
    assert not got[:, 0, 4].any() and link["dropped_range"] == link["sent"] == 4000
    # Inside loss-range the draws decide exactly as in the range model.
    plain = broadcast_outcomes(make_radio(5, seed=12, **kw), cells, 4000)
    assert np.array_equal(got[:, 0, 1], plain[:, 0, 1])


@pytest.mark.parametrize("p,burst", [(0.1, 4.0), (0.3, 2.5)])
def test_gilbert_model_long_run_loss_p_and_mean_burst_length_l(p, burst):
    n, ticks = 12, 3000
    got = broadcast_outcomes(make_radio(n, seed=13, loss=p, loss_model="gilbert", burst_len=burst),
                             {k: (k % 4, k // 4) for k in range(n)}, ticks)
    off = ~np.eye(n, dtype=bool)
    lost = ~got[:, off]  # (ticks, links): one chain per directed link
    # Loss rate: the mean of a stationary two-state chain has variance p (1 - p) (1 + lam) / (1 - lam) / T per
    # chain, lam = 1 - P(g->b) - P(b->g) its second eigenvalue.
    lam = 1 - p / ((1 - p) * burst) - 1 / burst
    sd = math.sqrt(p * (1 - p) * (1 + lam) / (1 - lam) / lost.size)
    assert abs(lost.mean() - p) <= TOL * sd, (lost.mean(), p, sd)
    # Bursts: runs of consecutive drops on a link are geometric with mean L (variance L (L - 1)).
    runs = np.concatenate([run_lengths(lost[:, i]) for i in range(lost.shape[1])])
    assert abs(runs.mean() - burst) <= TOL * math.sqrt(burst * (burst - 1) / len(runs)), (runs.mean(), burst)
    # The same mean loss in the range model comes in runs of 1 / (1 - p), much shorter.
    iid = ~broadcast_outcomes(make_radio(n, seed=13, loss=p), {k: (k % 4, k // 4) for k in range(n)}, ticks)[:, off]
    iid_runs = np.concatenate([run_lengths(iid[:, i]) for i in range(iid.shape[1])])
    assert abs(iid_runs.mean() - 1 / (1 - p)) <= TOL * math.sqrt(p / (1 - p) ** 2 / len(iid_runs))


def test_gilbert_chain_steps_per_transmission_in_the_senders_order():
    # Two packets per tick from one sender: the chain steps twice per tick, so bursts still average L packets.
    p, burst = 0.2, 5.0
    r = make_radio(2, seed=14, loss=p, loss_model="gilbert", burst_len=burst)
    cells = {0: (0, 0), 1: (1, 0)}
    seq = []
    for t in range(20000):
        r.submit(t, cells, {0: [(1, b"a"), (1, b"b")]})
        got = [payload for _, payload in r.deliveries(t + 1).get(1, [])]
        seq += [b"a" not in got, b"b" not in got]
    runs = run_lengths(np.array(seq))
    assert abs(runs.mean() - burst) <= TOL * math.sqrt(burst * (burst - 1) / len(runs))


# A hand-made 5 x 4 maze: row 0 an open corridor; a wall row between rows 1 and 2 over all columns but x = 4;
# a vertical wall east of (1, 3).
#   y=0  . . . . .
#   y=1  . . . . .
#        - - - -        (S walls of (0..3, 1))
#   y=2  . . . . .
#   y=3  . .|. . .
def hand_maze() -> np.ndarray:
    walls = open_grid(5, 4)
    for x in range(4):
        add_wall(walls, x, 1, S)
    add_wall(walls, 1, 3, E)
    return walls


@pytest.mark.parametrize("a,b,count", [
    ((0, 0), (4, 0), 0),  # along the open corridor
    ((0, 0), (0, 1), 0),
    ((2, 1), (2, 2), 1),  # straight through the wall row
    ((0, 0), (0, 3), 1),
    # The exact diagonal (0.5, 0.5) -> (3.5, 3.5) passes the posts (1, 1), (2, 2), (3, 3): at (1, 1) and (3, 3) it
    # finds an open side; at (2, 2) it crosses the wall row whichever side it goes round. One wall.
    ((0, 0), (3, 3), 1),
    ((4, 0), (4, 3), 0),  # the gap at x = 4
    ((0, 3), (2, 3), 1),  # the vertical wall
    ((3, 0), (3, 0), 0),
])
def test_walls_crossed_exact_counts_on_a_hand_made_maze(a, b, count):
    walls = hand_maze()
    assert walls_crossed(walls, a, b) == count
    assert walls_crossed(walls, b, a) == count  # symmetric


def test_walls_crossed_equals_a_dense_sampling_of_the_segment():
    """Off posts, count the walls between consecutive cells of a finely sampled segment."""
    rng = np.random.default_rng(0)
    walls = open_grid(9, 7)
    for _ in range(40):  # random interior walls
        x, y = int(rng.integers(8)), int(rng.integers(6))
        add_wall(walls, x, y, E if rng.random() < 0.5 else S)
    checked = 0
    for _ in range(400):
        (xa, ya), (xb, yb) = rng.integers([0, 0], [9, 7], size=(2, 2))
        nx, ny = abs(xb - xa), abs(yb - ya)
        if any((2 * i - 1) * ny == (2 * j - 1) * nx for i in range(1, nx + 1) for j in range(1, ny + 1)):
            continue  # passes a post: covered by the hand-made cases
        ts = np.linspace(0, 1, 20001)
        px, py = np.floor(xa + 0.5 + ts * (xb - xa)).astype(int), np.floor(ya + 0.5 + ts * (yb - ya)).astype(int)
        keep = np.r_[True, (px[1:] != px[:-1]) | (py[1:] != py[:-1])]
        px, py = px[keep], py[keep]
        expect = 0
        for (x0, y0), (x1, y1) in zip(zip(px[:-1], py[:-1]), zip(px[1:], py[1:])):
            assert abs(x1 - x0) + abs(y1 - y0) == 1
            bit = {(1, 0): E, (-1, 0): W, (0, 1): S, (0, -1): N}[(x1 - x0, y1 - y0)]
            expect += bool(walls[y0, x0] & bit)
        assert walls_crossed(walls, (int(xa), int(ya)), (int(xb), int(yb))) == expect
        checked += 1
    assert checked > 150


def test_walls_model_delivers_with_probability_1_minus_p_times_1_minus_q_to_the_walls():
    walls = hand_maze()
    p, q = 0.1, 0.3
    cells = {0: (2, 0), 1: (2, 1), 2: (2, 3), 3: (0, 3)}  # from 0: 0, 1, 1 and 1 walls; 2 <-> 3: 1 wall
    counts = {k: walls_crossed(walls, cells[0], cells[k]) for k in (1, 2, 3)}
    assert counts == {1: 0, 2: 1, 3: 1}
    ticks = 6000
    got = broadcast_outcomes(make_radio(4, seed=15, walls=walls, loss=p, loss_model="walls", wall_loss=q),
                             cells, ticks)
    for k, w in counts.items():
        assert binomial_ok(int(got[:, 0, k].sum()), ticks, (1 - p) * (1 - q) ** w), k
    # A second wall row: straight down column 2 from the corridor now crosses two walls.
    walls2 = walls.copy()
    for x in range(5):
        add_wall(walls2, x, 2, S)
    assert walls_crossed(walls2, (2, 0), (2, 3)) == 2
    got2 = broadcast_outcomes(make_radio(2, seed=16, walls=walls2, loss=p, loss_model="walls", wall_loss=q),
                              {0: (2, 0), 1: (2, 3)}, ticks)
    assert binomial_ok(int(got2[:, 0, 1].sum()), ticks, (1 - p) * (1 - q) ** 2)


def test_walls_model_without_walls_in_the_way_decides_exactly_as_the_range_model():
    walls = hand_maze()
    cells = {0: (0, 0), 1: (4, 0), 2: (3, 3)}
    with_q0 = broadcast_outcomes(make_radio(3, seed=17, walls=walls, loss=0.2, loss_model="walls", wall_loss=0.0),
                                 cells, 2000)
    plain = broadcast_outcomes(make_radio(3, seed=17, loss=0.2), cells, 2000)
    assert np.array_equal(with_q0, plain)
    corridor = broadcast_outcomes(make_radio(3, seed=17, walls=walls, loss=0.2, loss_model="walls", wall_loss=0.9),
                                  cells, 2000)
    assert np.array_equal(corridor[:, 0, 1], plain[:, 0, 1])  # the open corridor: no wall, no extra loss


def test_walls_cache_is_lazy_and_symmetric():
    model = WallLoss(1500.0, 0.0, 0.5, hand_maze())
    assert (model.cache < 0).all()
    w = model.count(0, 5 * 3 + 2)  # (0, 0) -> (2, 3)
    assert model.cache[0, 17] == model.cache[17, 0] == w == walls_crossed(hand_maze(), (0, 0), (2, 3))
    assert int((model.cache >= 0).sum()) == 2


def test_walls_model_needs_walls():
    with pytest.raises(ValueError, match="walls"):
        make_radio(2, loss_model="walls")


# -- the simulator takes the same options, and equals the runtime -------------------------------------------

def test_simulate_defaults_unchanged_and_takes_every_model(maze_xml):
    maze = load_maze("2013japan")
    base = simulate(maze, "dfs", loss=0.1, seed=3, max_ticks=60)
    assert simulate(maze, "dfs", loss=0.1, seed=3, max_ticks=60, loss_model="range").rows == base.rows
    for model in ("wireless", "gilbert", "walls"):
        a = simulate(maze, "dfs", loss=0.1, seed=3, max_ticks=60, loss_model=model, wall_loss=0.5)
        b = simulate(maze, "dfs", loss=0.1, seed=3, max_ticks=60, loss_model=model, wall_loss=0.5)
        assert a.rows == b.rows and a.radio.model.name == model
    xml = simulate(maze, "dfs", loss=None, range_px=None, seed=3, max_ticks=30, radio=maze_xml)
    assert xml.radio.profile.delay_us == 20000.0 and xml.radio.profile.range_px == 1500.0


@pytest.mark.e2e
@pytest.mark.parametrize("model", ["walls", "gilbert"])
def test_distributed_run_equals_in_process_simulation_for_other_loss_models(tmp_path, model):
    radio = tmp_path / "radio.toml"
    radio.write_text(f'loss_model = "{model}"\nwall_loss = 0.4\nburst_len = 3\n')
    kw = dict(maze="2011minos", loss=0.08, seed=11, max_ticks=150)
    run_swarm(tmp_path / "out", record=False, radio=str(radio), **kw)
    res = simulate(load_maze(kw["maze"]), "dfs", loss=kw["loss"], seed=kw["seed"], max_ticks=kw["max_ticks"],
                   radio=str(radio))
    fmt = lambda v: repr(v) if isinstance(v, float) else str(v)  # noqa: E731
    assert read_csv(tmp_path / "out" / "metrics.csv") == [{c: fmt(r[c]) for c in METRIC_COLUMNS} for r in res.rows]
    cfg = json.loads((tmp_path / "out" / "config.json").read_text())
    assert cfg["radio"] == res.radio.profile.to_dict() and cfg["radio"]["loss_model"] == model


@pytest.mark.e2e
def test_summary_counts_packets_still_in_flight_at_the_end_like_the_simulator(tmp_path):
    """A 2 s delay (4 ticks) and a fixed horizon: the packets of the last ticks never arrive. summary.json
    counts them as in_flight, per link and in total, and the in-process simulator reports the same numbers."""
    radio = tmp_path / "slow.json"
    radio.write_text('{"delay_us": 2000000, "loss": 0.1}')
    kw = dict(maze="2013japan", seed=5, max_ticks=40)
    summary = run_swarm(tmp_path / "out", record=False, radio=str(radio), loss=None, stop_on_coverage=False,
                        **kw)
    sim = simulate(load_maze(kw["maze"]), "dfs", loss=None, seed=kw["seed"], max_ticks=kw["max_ticks"],
                   radio=str(radio), stop_on_coverage=False)
    comm = summary["comm"]
    assert comm == sim.summary["comm"] and summary["links"] == sim.radio.link_table()
    assert comm["msgs_in_flight"] > 0 and comm["msgs_dropped_loss"] > 0
    for unit in ("msgs", "bytes"):
        assert comm[f"{unit}_sent"] == sum(comm[f"{unit}_{c}"] for c in REPORTED[1:])
    for row in summary["links"]:
        assert row["sent"] == row["delivered"] + row["dropped_range"] + row["dropped_loss"] + row["in_flight"]
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert on_disk["comm"]["msgs_in_flight"] == comm["msgs_in_flight"]
