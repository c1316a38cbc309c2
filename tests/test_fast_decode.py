"""The robot's per-tick decoding (swarm.protocol.decode_obs, decode_deliveries): its shortcuts give exactly what
the plain construction and checks give, and every malformed delivery entry is still refused."""

from __future__ import annotations

import dataclasses

import msgpack
import pytest

from swarm import protocol as P


def _obs_bytes(setup: P.RobotSetup | None = None, sightings=(), t: int = 7) -> bytes:
    blob = P.join_deliveries([P.pack_delivery(j, P.pack([j, j + 1, j % 16])) for j in (0, 2, 3)])
    return P.encode_obs_fields(t, 1, 3, 4, 9, 16, 16, 4, 2, blob, setup, sightings)


@pytest.mark.parametrize("setup, sightings, t", [
    (None, (), 7),
    (None, ((3, 5, 1), (3, 6, 12)), 7),
    (P.RobotSetup("dfs", "dfs-v3", {"a": 1}, 9), (), 0),
])
def test_decoded_observation_is_the_constructed_one(setup, sightings, t):
    obs, inbox = P.decode_obs(_obs_bytes(setup, sightings, t))
    want = P.Observation(t=t, robot=1, x=3, y=4, walls=9, width=16, height=16, n_robots=4, setup=setup,
                         episode=2, sightings=sightings)
    assert obs == want and repr(obs) == repr(want)
    if setup is None:  # (a setup holds a dict of parameters: unhashable either way)
        assert hash(obs) == hash(want)
    assert vars(obs) == vars(want)  # every field set, nothing more
    assert set(vars(obs)) == {f.name for f in dataclasses.fields(P.Observation)}
    with pytest.raises(dataclasses.FrozenInstanceError):
        obs.t = 3
    assert inbox == [(0, P.pack([0, 1, 0])), (2, P.pack([2, 3, 2])), (3, P.pack([3, 4, 3]))]
    assert all(type(e) is tuple for e in inbox)


BAD_ENTRIES = [
    [1, "ab"],  # payload a str
    b"ab",  # bytes of length 2 (iterates as two ints)
    "ab",  # str of length 2 (iterates as two strs)
    {b"a": 1, b"b": 2},  # a map of two keys
    {"a": b"x", "b": b"y"},
    msgpack.ExtType(3, b"xy"),  # an ext type: (int, bytes) as a tuple-like
    [1, b"a", 3],
    [1],
    [],
    5,
    None,
    [True, b"a"],  # bool is not an int here
    [1.0, b"a"],
    [[1], b"a"],
]


@pytest.mark.parametrize("entry", BAD_ENTRIES, ids=repr)
def test_a_malformed_delivery_entry_is_refused(entry):
    blob = msgpack.packb([[0, b"\x92\x01\x02"], entry], use_bin_type=True)
    with pytest.raises(P.ProtocolError):
        P.decode_deliveries(blob)


@pytest.mark.parametrize("blob", [b"\xc1", msgpack.packb({"a": 1}), msgpack.packb(3),
                                  msgpack.packb([[1, b"a"]], use_bin_type=True) + b"x",
                                  msgpack.packb(msgpack.Timestamp(1, 0))], ids=repr)
def test_malformed_deliveries_are_refused(blob):
    with pytest.raises(P.ProtocolError):
        P.decode_deliveries(blob)


def test_wellformed_deliveries_come_back_in_order():
    msgs = [(3, b"\x93\x01\x02\x03"), (0, b""), (70000, b"x" * 300)]
    assert P.decode_deliveries(P.encode_deliveries(msgs)) == msgs
    assert P.decode_deliveries(P.EMPTY_DELIVERIES) == []
