"""Message decoders under fuzzing, and garbage published on every key of a live run."""

from __future__ import annotations

import os
import threading
import time

import msgpack
import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm import protocol as P
from swarm.sim import simulate
from swarm.zconf import peer_config
from tests.conftest import children_of, cmdline, read_csv, run_swarm, wait_until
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
    assert P.decode_cut(good) == 3
    for bad in (msgpack.packb({"v": P.VERSION + 1, "t": 3}), b"\x00" * (P.MAX_MESSAGE_BYTES + 1)):
        try:
            P.decode_cut(bad)
        except P.ProtocolError:
            continue
        raise AssertionError("accepted")


def test_garbage_on_every_key_during_a_run_is_dropped_and_counted(tmp_path):
    """A hostile peer floods every key of a live run with garbage: the run completes exactly as the simulator
    says, and the processes count what they dropped."""
    run_id = "fuzzrun"
    keys = P.Keys(run_id)
    junk = [b"", b"\xc1", b"not msgpack", msgpack.packb([1, 2, 3]), msgpack.packb({"v": 99, "t": 0}),
            msgpack.packb({"v": P.VERSION, "t": 10**9, "r": 0}), P.encode_cut(10**6), b"\x00" * 70000,
            P.pack({"v": P.VERSION, "t": 0, "why": 5})]  # a 'done' with a bad reason
    targets = [keys.obs(k) for k in range(4)] + [keys.out(k) for k in range(4)] + [
        keys.pos, keys.flush, keys.done, keys.cut]
    stop = threading.Event()
    errors: list[BaseException] = []
    result: dict = {}

    def flood(connect: list[str]) -> None:
        try:
            with zenoh.open(peer_config(connect=connect)) as s:
                pubs = [s.declare_publisher(k) for k in targets]
                end = time.monotonic() + 60
                while not stop.is_set() and time.monotonic() < end:
                    for pub in pubs:
                        for j in junk:
                            pub.put(j)
                    time.sleep(0.001)
        except BaseException as e:  # reported by the test
            errors.append(e)

    def go() -> None:
        try:
            result["s"] = run_swarm(tmp_path, maze="2013japan", loss=0.05, seed=4, record=False, run_id=run_id,
                                    max_ticks=400)
        except BaseException as e:
            errors.append(e)

    runner = threading.Thread(target=go)
    runner.start()
    # The launcher's endpoints are not known up front: read them from the world's and netem's command lines.
    eps = wait_until(lambda: e if len(e := sorted({c[c.index("--listen") + 1] for pid in children_of(os.getpid())
                                                   if "--listen" in (c := cmdline(pid))})) == 2 else None,
                     timeout=30)
    flooder = threading.Thread(target=flood, args=(eps,))
    flooder.start()
    runner.join(timeout=180)
    stop.set()
    flooder.join(timeout=30)
    assert not errors, errors
    s = result["s"]
    sim = simulate(load_maze("2013japan"), "dfs", loss=0.05, seed=4, max_ticks=400)
    assert s["ticks"] == sim.summary["ticks"] and s["coverage"] == sim.summary["coverage"]
    assert [r["coverage"] for r in read_csv(tmp_path / "metrics.csv")] == [repr(r["coverage"]) for r in sim.rows]
    assert sum(s["world_dropped"].values()) > 0 and sum(s["netem_dropped"].values()) > 0
