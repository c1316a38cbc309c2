"""Messages that grow with the square of the team (netem's flush and its statistics) are accepted up to a
bound that grows with the team (swarm.protocol.team_message_limit); every other message keeps the fixed bound."""

from __future__ import annotations

import numpy as np
import pytest

from netem.core import Radio, RadioProfile
from swarm import protocol as P
from swarm.grid import BROADCAST


def _stats_body(n: int) -> bytes:
    """netem's netem/stats reply after one tick of ``n`` robots all broadcasting (netem.process._on_stats)."""
    radio = Radio(n, RadioProfile(loss=0.05), np.random.default_rng(1))
    radio.submit(0, {k: (k % 32, k // 32) for k in range(n)}, {k: [(BROADCAST, b"m" * 20)] for k in range(n)})
    return P.pack({"v": P.VERSION, "e": 0, "t": 1, "totals": dict(radio.totals), "links": radio.link_table(),
                   "dropped": {}, "missed": 0, "profile": radio.profile.to_dict()})


def test_a_128_robot_teams_statistics_fit_its_bound_and_not_the_fixed_one():
    body = _stats_body(128)
    assert len(body) > P.MAX_MESSAGE_BYTES  # 128 x 127 link rows: why the bound must grow
    got = P.unpack_map(body, "netem stats", P.team_message_limit(128))
    assert len(got["links"]) == 128 * 127
    with pytest.raises(P.ProtocolError, match="oversized"):
        P.unpack_map(body, "netem stats")


def test_a_large_teams_flush_decodes_with_its_bound():
    n = 128
    packed = [P.pack_delivery(k, b"p" * 70) for k in range(n)]
    blobs = {k: P.join_deliveries([packed[j] for j in range(n) if j != k]) for k in range(n)}
    data = P.encode_flush(7, {"msgs_sent": n}, {k: 0 for k in range(n)}, blobs, bytes(n * n), e=0)
    assert len(data) > P.MAX_MESSAGE_BYTES
    f = P.decode_flush(data, P.team_message_limit(n))
    assert f.t == 7 and f.deliveries == blobs
    with pytest.raises(P.ProtocolError, match="oversized"):
        P.decode_flush(data)


def test_the_bound_grows_with_the_square_of_the_team_and_still_refuses_garbage():
    assert P.team_message_limit(0) == P.MAX_MESSAGE_BYTES
    assert P.team_message_limit(128) == P.MAX_MESSAGE_BYTES + P.PAIR_MESSAGE_BYTES * 128 * 128
    with pytest.raises(P.ProtocolError, match="oversized"):
        P.decode_flush(b"\x00" * (P.team_message_limit(4) + 1), P.team_message_limit(4))
