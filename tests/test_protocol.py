"""Message decoders under fuzzing, and garbage published on every key of a live run."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import msgpack
import pytest
import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm import protocol as P
from swarm.sim import simulate
from swarm.transport.session import client_config, endpoint, free_port
from tests.conftest import REPO, read_csv, run_swarm
from world.maze import load_maze

DECODERS = [P.decode_obs, P.decode_batch, P.decode_pos, P.decode_flush, P.decode_done, P.decode_cut,
            P.decode_claim, P.decode_deliveries]

# Any msgpack-able value, nested a little: what a confused or hostile publisher could send.
values = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-2**63, max_value=2**64 - 1) | st.floats() | st.text(max_size=8)
    | st.binary(max_size=16),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=4),
    max_leaves=12)
keys = st.sampled_from(["v", "t", "r", "x", "y", "w", "W", "H", "n", "d", "m", "i", "p", "s", "l", "why"])
maps = st.dictionaries(keys, values, max_size=10).map(lambda d: {**d, "v": P.VERSION} if d.get("v") is None else d)


def only_protocol_errors(decode, data: bytes) -> None:
    try:
        decode(data)
    except P.ProtocolError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=256))
def test_decoders_survive_arbitrary_bytes(data):
    for decode in DECODERS:
        only_protocol_errors(decode, data)


@settings(max_examples=400, deadline=None)
@given(maps)
def test_decoders_survive_wrong_schemas(m):
    data = msgpack.packb(m, use_bin_type=True)
    for decode in DECODERS:
        only_protocol_errors(decode, data)


def test_wrong_version_and_oversized_messages_are_rejected():
    good = P.encode_cut(3)
    assert P.decode_cut(good) == P.Cut(0, 3)
    for bad in (msgpack.packb({"v": P.VERSION + 1, "t": 3}), b"\x00" * (P.MAX_MESSAGE_BYTES + 1)):
        try:
            P.decode_cut(bad)
        except P.ProtocolError:
            continue
        raise AssertionError("accepted")


@pytest.mark.e2e
def test_garbage_on_every_key_during_a_run_is_dropped_and_counted(tmp_path):
    """A hostile client of the run's router floods every key with garbage from before the run starts to its end
    (puts on every subscribed key, queries on both queryables, liveliness tokens on malformed keys):
    the run completes exactly as the simulator says, and world and netem count what they dropped."""
    run_id = "fuzzrun"
    keys = P.Keys(run_id)
    junk = [b"", b"\xc1", b"not msgpack", msgpack.packb([1, 2, 3]), msgpack.packb({"v": 99, "t": 0}),
            msgpack.packb({"v": P.VERSION, "t": 10**9, "r": 0}), P.encode_cut(10**6), b"\x00" * 70000,
            P.pack({"v": P.VERSION, "t": 0, "why": 5})]  # a 'done' with a bad reason
    targets = [keys.obs(k) for k in range(4)] + [keys.out(k) for k in range(4)] + [
        keys.pos, keys.flush, keys.done, keys.cut]
    ep = endpoint("127.0.0.1", free_port())
    router = subprocess.Popen([sys.executable, "-m", "swarm.transport.router", "--listen", ep], cwd=REPO,
                              stderr=subprocess.PIPE, text=True)
    stop = threading.Event()
    flooding = threading.Event()
    errors: list[BaseException] = []

    def flood() -> None:
        try:
            with zenoh.open(client_config(ep)) as s:
                pubs = [s.declare_publisher(k) for k in targets]
                # Liveliness tokens on keys world and netem watch: unparsable, out-of-range and unknown roles.
                tokens = [s.liveliness().declare_token(f"{keys.prefix}/alive/{k}")
                          for k in ("robot/x", "robot/99999", "robot/1/2", "bogus", "world/3")]
                end = time.monotonic() + 120
                rounds = 0
                while not stop.is_set() and time.monotonic() < end:
                    for pub in pubs:
                        for j in junk:
                            pub.put(j)
                    if rounds % 20 == 0:  # and the queryables: garbage queries, answered or refused, no crash
                        for q in (keys.claim, keys.netem_stats):
                            for j in junk[:4]:
                                list(s.get(q, payload=j, timeout=0.5))
                    rounds += 1
                    flooding.set()
                    time.sleep(0.001)
                for tok in tokens:
                    tok.undeclare()
        except BaseException as e:  # reported by the test
            errors.append(e)

    flooder = threading.Thread(target=flood)
    try:
        assert "listening" in router.stderr.readline()
        flooder.start()
        assert flooding.wait(30)
        s = run_swarm(tmp_path, maze="2013japan", loss=0.05, seed=4, record=False, run_id=run_id, router=ep)
    finally:
        stop.set()
        flooder.join(timeout=30)
        router.send_signal(signal.SIGTERM)
        router.wait(timeout=10)
    assert not errors, errors
    sim = simulate(load_maze("2013japan"), "dfs", loss=0.05, seed=4)
    assert s["ticks"] == sim.summary["ticks"] and s["coverage"] == sim.summary["coverage"]
    assert [r["coverage"] for r in read_csv(tmp_path / "metrics.csv")] == [repr(r["coverage"]) for r in sim.rows]
    assert sum(s["world_dropped"].values()) > 0 and sum(s["netem_dropped"].values()) > 0
