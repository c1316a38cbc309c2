"""A robot's decode with its deliveries left packed (swarm.robot.wire, batch_merge.Inbox) against
swarm.protocol.decode_obs and the list it gives: the same observation and messages, the same refusals (the
same ProtocolError text) on garbage, mutated and oversized messages; and an agent handed the Inbox ends every
tick exactly as one handed the list (its map, teammates, targets, received and rejected counts), a plug-in
sees the same list, with the kernels on and off."""

from __future__ import annotations

import dataclasses
import random

import msgpack
import pytest

from swarm import protocol as P
from swarm.robot import batch_merge, kernels, wire
from swarm.robot.agent import Agent
from swarm.robot.batch_merge import Inbox
from swarm.robot.strategy import Strategy

pytestmark = pytest.mark.skipif(kernels.load() is None, reason=f"no compiled kernels ({kernels.reason})")


def _obs(blob: bytes, t: int = 7, robot: int = 1, n: int = 4, W: int = 16, H: int = 16, sightings=(),
         setup=None, e: int = 2) -> bytes:
    return P.encode_obs_fields(t, robot, 3, 4, 9, W, H, n, e, blob, setup, sightings)


def _blob(msgs) -> bytes:
    return P.join_deliveries([P.pack_delivery(s, p) for s, p in msgs])


def _outcome(decode, data):
    try:
        obs, inbox = decode(data)
    except P.ProtocolError as err:
        return "refused", str(err)
    msgs = inbox.messages() if type(inbox) is Inbox else inbox
    assert all(type(m) is tuple for m in msgs)
    return obs, repr(obs), msgs


def _same(data: bytes) -> tuple:
    want = _outcome(P.decode_obs, data)
    assert _outcome(wire.decode_obs, data) == want
    return want


MARKS = [(0, P.pack([1, 2, 3])), (2, P.pack([5, 6])), (3, P.pack([0, 0, 15]))]


@pytest.mark.parametrize("kind", ["plain", "sightings", "setup", "empty", "long payloads", "int forms"])
def test_the_decode_gives_the_observation_and_messages_decode_obs_gives(kind):
    msgs, extra = MARKS, {}
    if kind == "sightings":
        extra = {"sightings": ((3, 5, 1), (3, 6, 12))}
    elif kind == "setup":
        extra = {"setup": P.RobotSetup("dfs", "dfs-v3", {"a": 1}, 9), "t": 0}
    elif kind == "empty":
        msgs = []
    elif kind == "long payloads":
        msgs = [(0, b"x" * 300), (3, b"y" * 70000), (2, b"")]
    data = _obs(_blob(msgs), **extra)
    if kind == "int forms":  # a sender may write an int in a longer form: uint 8/16/32, int 8/16/32
        entries = [b"\x92\xcc\x02\xc4\x01a", b"\x92\xcd\x00\x03\xc4\x01b",
                   b"\x92\xce\x00\x00\x00\x00\xc4\x00",
                   b"\x92\xd0\x02\xc5\x00\x01c", b"\x92\xd1\x00\x03\xc6\x00\x00\x00\x01d"]
        data = _obs(b"\xdc\x00\x05" + b"".join(entries))
    obs, _, got = _same(data)
    if kind != "int forms":
        assert got == msgs
    back, inbox = wire.decode_obs(data)
    assert type(inbox) is Inbox and len(inbox) == len(got) and inbox == got and list(inbox) == got
    assert vars(back) == vars(obs) and list(vars(back)) == list(vars(obs)) and type(back) is P.Observation
    if obs.setup is None:
        assert hash(back) == hash(obs)
    with pytest.raises(dataclasses.FrozenInstanceError):
        back.t = 3


def test_the_inbox_says_who_sent():
    data = _obs(_blob([(3, b"\x92\x01\x02"), (0, b"\x92\x80\x01\x02"), (2, b"\x93\x01\x02\x03")]), robot=2)
    _, inbox = wire.decode_obs(data)
    assert (inbox.k, inbox.lo, inbox.hi, inbox.mine, inbox.wrapped, inbox.me) == (3, 0, 3, 1, 1, 2)
    assert not inbox.teammates_only(2, 4) and not inbox.teammates_only(1, 4)
    _, inbox = wire.decode_obs(_obs(_blob([(3, b"a"), (0, b"b")]), robot=1))
    assert inbox.teammates_only(1, 4) and not inbox.teammates_only(1, 3) and not inbox.teammates_only(2, 4)


BAD_ENTRIES = [[1, "ab"], b"ab", "ab", {b"a": 1, b"b": 2}, {"a": b"x", "b": b"y"}, msgpack.ExtType(3, b"xy"),
               [1, b"a", 3], [1], [], 5, None, [True, b"a"], [1.0, b"a"], [[1], b"a"], [2 ** 64 - 1, b"a"],
               [-2 ** 63, b"a"], [2 ** 63, b"a"]]


@pytest.mark.parametrize("entry", BAD_ENTRIES, ids=repr)
@pytest.mark.parametrize("sightings", [(), ((1, 1, 1),)])
def test_a_malformed_or_unusual_entry_is_refused_or_taken_as_decode_obs_does(entry, sightings):
    blob = msgpack.packb([[0, b"\x92\x01\x02"], entry], use_bin_type=True)
    _same(_obs(blob, sightings=sightings))


@pytest.mark.parametrize("blob", [b"\xc1", msgpack.packb({"a": 1}), msgpack.packb(3), b"", b"\x91",
                                  msgpack.packb([[1, b"a"]], use_bin_type=True) + b"x",
                                  msgpack.packb([[1, b"a"]], use_bin_type=True)[:-1],
                                  b"\x91\x92\x01\xc4\x05ab", b"\x91\x92\x01\xc5\xff", b"\xdd\xff\xff\xff\xff",
                                  msgpack.packb(msgpack.Timestamp(1, 0))], ids=repr)
def test_a_malformed_blob_is_refused_as_decode_obs_refuses_it(blob):
    assert _same(_obs(blob))[0] == "refused"
    assert _same(_obs(blob, sightings=((1, 1, 1),)))[0] == "refused"


def test_an_oversized_message_is_refused_as_before():
    data = _obs(_blob([(0, b"x" * (P.MAX_MESSAGE_BYTES // 2))] * 2))
    assert len(data) > P.MAX_MESSAGE_BYTES
    assert _same(data) == ("refused", f"obs: oversized message ({len(data)} bytes)")


def _fields(**kw):
    body = {"v": 1, "e": 2, "t": 7, "r": 1, "x": 3, "y": 4, "w": 9, "W": 16, "H": 16, "n": 4,
            "d": _blob(MARKS)}
    body.update(kw)
    return {k: v for k, v in body.items() if v is not None}


@pytest.mark.parametrize("change", [
    {"v": 2}, {"e": 1 << 31}, {"t": 0}, {"t": 1 << 31}, {"r": 4096}, {"x": 16}, {"y": 16}, {"w": 16},
    {"W": 0}, {"W": 4096}, {"H": 0}, {"n": 0}, {"n": 4097}, {"n": 4096}, {"t": True}, {"x": -1},
    {"d": "text"}, {"d": None}, {"e": None}, {"x": 3.0}, {"t": 2 ** 40}, {"extra": 1},
], ids=repr)
def test_every_field_is_checked_as_decode_obs_checks_it(change):
    _same(msgpack.packb(_fields(**change), use_bin_type=True))


def test_keys_in_another_order_are_the_same_observation():
    body = _fields()
    data = msgpack.packb(dict(reversed(list(body.items()))), use_bin_type=True)
    assert _same(data)[2] == MARKS


def test_mutated_messages_are_decoded_or_refused_as_decode_obs_does():
    rng = random.Random(5)
    bases = [_obs(_blob(MARKS)), _obs(_blob([(j, P.pack([j, j, j % 16])) for j in range(20)]), n=64),
             _obs(_blob(MARKS), sightings=((1, 1, 1),)), _obs(P.EMPTY_DELIVERIES)]
    taken = refused = 0
    for i in range(4000):
        data = bytearray(rng.choice(bases))
        for _ in range(rng.randint(1, 3)):
            what, at = rng.random(), rng.randrange(len(data))
            if what < 0.6:
                data[at] = rng.randrange(256)
            elif what < 0.8:
                del data[at]
            else:
                data.insert(at, rng.randrange(256))
        got = _same(bytes(data))
        refused += got[0] == "refused"
        taken += got[0] != "refused"
    assert taken > 100 and refused > 100  # both kinds of outcome exercised


def test_with_the_kernels_off_the_decode_is_decode_obs():
    data = _obs(_blob(MARKS))
    kernels.set_enabled(False)
    try:
        obs, inbox = wire.decode_obs(data)
        assert type(inbox) is list and (obs, inbox) == P.decode_obs(data)
    finally:
        kernels.set_enabled(True)


# ------------------------------------------------------------------------------- the agent's merge


class Plugin(Strategy):
    """A plug-in with its own vectorised receive: it must see exactly the list it saw before."""

    id = "plugin-inbox-v1"
    seen: list = []

    def receive_packed(self, msgs):
        type(self).seen.append(msgs)
        return False

    def decide(self, t, x, y):
        return 0, []


class Reader(Strategy):
    """A plug-in that reads its messages one by one."""

    id = "reader-inbox-v1"

    def receive(self, src, msg):
        self.got = [*getattr(self, "got", []), (src, msg)]
        if msg == "bad":
            raise ValueError("bad")

    def decide(self, t, x, y):
        return 0, []


def _agents(strategy, params=None, robot=1, n=4, W=16, H=16):
    return [Agent(robot, n, W, H, strategy, seed=3, params=params) for _ in range(2)]


def _state(a: Agent):
    s = a.strategy
    m = s.map
    return (m.walls.tobytes(), m.sensed.tobytes(), m.visited.tobytes(), list(s.teammates.items()),
            list(getattr(s, "targets", {}).items()), a.received, a.rejected, getattr(s, "got", None))


def _sense_both(pair, t, obs_bytes):
    """Sense one tick's message with the Inbox (agent 0) and with decode_obs' list (agent 1)."""
    obs0, inbox = wire.decode_obs(obs_bytes)
    obs1, msgs = P.decode_obs(obs_bytes)
    assert obs0 == obs1
    pair[0].sense(obs0, inbox)
    pair[1].sense(obs1, msgs)
    assert _state(pair[0]) == _state(pair[1])
    return inbox


def test_a_plugin_sees_the_same_list():
    a, b = _agents(Plugin)
    data = _obs(_blob(MARKS))
    Plugin.seen = []
    a.sense(*wire.decode_obs(data))
    b.sense(*P.decode_obs(data))
    assert Plugin.seen[0] == Plugin.seen[1] == MARKS and type(Plugin.seen[0]) is list
    assert all(type(m) is tuple for m in Plugin.seen[0])
    pair = _agents(Reader)
    _sense_both(pair, 7, _obs(_blob([(0, P.pack([1, 2])), (2, P.pack("bad")), (3, b"\xc1"), (1, b"x")])))
    assert pair[0].rejected == 3 and pair[0].strategy.got == [(0, [1, 2]), (2, "bad")]


def _walls(x, y, W, H):
    """An open maze's walls (its border only): marks of it never contradict each other."""
    return (y == 0) * 1 | (x == W - 1) * 2 | (y == H - 1) * 4 | (x == 0) * 8


def _tick_messages(rng, t, n, W, H, kind, clean):
    msgs = []
    for src in range(n):
        if rng.random() < 0.3:
            continue
        x, y = rng.randrange(W), rng.randrange(H)
        w = _walls(x, y, W, H)
        if kind == "marks":
            msg = [x, y] if not clean and rng.random() < 0.3 else [x, y, w]
        else:
            msg = [x, y, w, rng.randrange(W), rng.randrange(H), rng.randrange(40)]
        payload = P.pack(msg)
        r = 1.0 if clean else rng.random()
        if r < 0.03:
            payload = b"\xc1"  # not msgpack
        elif r < 0.06:
            payload = P.pack([x, y, 99])  # a malformed mark
        elif r < 0.08:
            src = rng.choice([n, 1, -1, 4095])  # off the team, or the robot itself
        elif r < 0.10:
            payload = P.pack([msg, bytes([0, 0x11])])  # wrapped with a repeated mark
        msgs.append((src, payload))
    return msgs


@pytest.mark.parametrize("kernels_on", [True, False])
@pytest.mark.parametrize("strategy, params, kind", [
    ("dfs", None, "marks"), ("dfs", {"share_intent": True}, "intents"), ("nearest", None, "marks"),
    ("nearest", {"repeat": 2}, "marks"), ("frontier", None, "intents"),
    ("frontier", {"share_intent": False}, "marks"), ("minpos", None, "marks"),
    ("utility", None, "intents"), ("auction", None, "intents"), ("memory-greedy", None, "marks"),
    ("commrl", None, "marks"), (Reader, None, "marks"),
])
def test_an_agent_handed_the_inbox_ends_every_tick_as_one_handed_the_list(strategy, params, kind, kernels_on,
                                                                           monkeypatch):
    _play(strategy, params, kind, kernels_on, 8, monkeypatch)


@pytest.mark.parametrize("strategy, kind", [("dfs", "marks"), ("utility", "intents")])
def test_a_large_team_two_byte_sources_and_all(strategy, kind, monkeypatch):
    _play(strategy, None, kind, True, 300, monkeypatch)


def _play(strategy, params, kind, kernels_on, n, monkeypatch):
    kernels.set_enabled(kernels_on)
    merged_in_place = []
    inner = batch_merge.merge_inbox

    def counted(*args):
        got = inner(*args)
        merged_in_place.append(got is not None)
        return got

    monkeypatch.setattr(batch_merge, "merge_inbox", counted)
    try:
        rng = random.Random(11)
        W, H = 16, 16
        pair = _agents(strategy, params, robot=1, n=n, W=W, H=H)
        took_inbox = 0
        for t in range(1, 120):
            clean = rng.random() < 0.5  # half the ticks as a healthy run sends them (no malformed message)
            msgs = _tick_messages(rng, t, n, W, H, kind, clean)
            if clean:
                msgs = [(s, p) for s, p in msgs if s != 1]
            x, y = rng.randrange(W), rng.randrange(H)
            data = P.encode_obs_fields(t, 1, x, y, _walls(x, y, W, H), W, H, n, 0, _blob(msgs))
            inbox = _sense_both(pair, t, data)
            took_inbox += type(inbox) is Inbox
        assert took_inbox == (119 if kernels_on else 0)
        assert pair[0].received + pair[0].rejected > 300 and pair[0].rejected > 0
        # the built-ins' clean ticks merged where the payloads lie; a plug-in, commrl and frontier (their own
        # receive_packed) always get the list
        in_place = sum(merged_in_place)
        assert (in_place > 20) == (kernels_on and strategy not in ("commrl", "frontier", Reader)), in_place
    finally:
        kernels.set_enabled(True)


def test_a_strategy_failing_in_its_merge_fails_the_same_way():
    from swarm.robot.agent import StrategyFailure

    data = _obs(_blob([(0, b"\x92\x01\x02"), (2, b"\x92\x01\x03")]))
    errors = []
    for decode in (wire.decode_obs, P.decode_obs):
        a = Agent(1, 4, 16, 16, "dfs", seed=1)
        a.strategy.teammates = None  # broken after the map's merge, on either path
        with pytest.raises(StrategyFailure) as err:
            a.sense(*decode(data))
        errors.append(str(err.value))
    assert errors[0] == errors[1] and "in receive_packed: AttributeError" in errors[0]


def test_the_merge_reads_the_payloads_where_they_lie():
    """merge_inbox gives what merge_messages gives for the same payloads, the sources beside them."""
    from swarm.robot.knowledge import KnownMap

    marks = [(0, P.pack([1, 2, 3])), (2, P.pack([5, 6, 0])), (3, P.pack([0, 0, 9]))]
    far = [(0, P.pack([1, 2, 3])), (200, P.pack([5, 6, 0])), (3, P.pack([0, 0, 9]))]  # a 2-byte source
    mixed = [(0, P.pack([1, 2, 3])), (2, P.pack([5, 6])), (3, P.pack([0, 0, 9]))]  # two payload sizes
    big = [(0, P.pack([1, 2, 3])), (2, P.pack([5, 6, 0])), (3, P.pack([0, 0, 9])), (1, P.pack([13, 200, 0]))]
    intents = [(0, P.pack([1, 2, 3, 4, 4, 5])), (3, P.pack([2, 2, 8, -1, -1, -1]))]
    M, I = batch_merge.MARKS, batch_merge.INTENTS
    for kind, msgs, declined in ((M, marks, False), (M, [(1, P.pack([300, 2]))], True), (I, intents, False),
                                 (M, MARKS, True), (M, [], False), (M, far, False), (M, mixed, True),
                                 (M, big, False)):
        _, inbox = wire.decode_obs(_obs(_blob(msgs)))
        a, b = KnownMap(16, 256), KnownMap(16, 256)
        got = batch_merge.merge_inbox(a, inbox, kind)
        want = batch_merge.merge_messages(b, [p for _, p in msgs], kind)
        assert (got is None) == (want is None) == declined
        if got is not None:
            assert list(got[0]) == [s for s, _ in msgs]
            assert [list(r) for r in got[1]] == [list(r) for r in want]
        assert a.walls.tobytes() == b.walls.tobytes() and a.visited.tobytes() == b.visited.tobytes()
    _, inbox = wire.decode_obs(_obs(_blob([(0, b"\x92" + b"\x01" * 300)])))
    assert batch_merge.merge_inbox(KnownMap(16, 16), inbox, batch_merge.MARKS) is None  # not a mark


def test_the_benchmark_plays_both_ways_on_the_same_messages(capsys):
    from experiments import bench_wire

    assert bench_wire.main(["--robots", "5", "--ticks", "4", "--repeat", "1"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[2:]]
    assert [r[:2] for r in rows] == [["list", "warm"], ["inbox", "warm"], ["list", "cold"], ["inbox", "cold"]]
    assert {r[-1] for r in rows} == {"16"}  # every way merged the same 4 x 4 marks


def test_observe_in_c_is_knownmaps_sense_and_mark():
    """Strategy.observe's map part (batch_merge.observe_cell) against KnownMap.sense and mark on random maps:
    the same arrays, resensed count and visited-before; None (nothing changed) off the map, for walls out of
    range and for what is not a Python int."""
    import numpy as np

    from swarm.robot.knowledge import KnownMap

    rng = random.Random(3)
    for _ in range(300):
        W, H = rng.randint(1, 9), rng.randint(1, 9)
        a, b = KnownMap(W, H), KnownMap(W, H)
        for _ in range(40):
            x, y, w = rng.randrange(-1, W + 1), rng.randrange(-1, H + 1), rng.randrange(-2, 18)
            if rng.random() < 0.3:  # a teammate's mark
                xx, yy = rng.randrange(W), rng.randrange(H)
                a.visited[yy, xx] = b.visited[yy, xx] = True
            got = batch_merge.observe_cell(a, x, y, w)
            assert (got is None) == (not (0 <= x < W and 0 <= y < H and 0 <= w < 16))
            if got is None:
                continue
            before = bool(b.visited.item(y, x))
            b.sense(x, y, w)
            b.mark(x, y, own=True)
            a.resensed += got >> 1
            assert bool(got & 1) == before and a.resensed == b.resensed
            for f in ("walls", "sensed", "visited", "own"):
                assert getattr(a, f).tobytes() == getattr(b, f).tobytes()
    m = KnownMap(4, 4)
    assert [batch_merge.observe_cell(m, x, 1, 3) for x in (np.int64(1), 2 ** 40, True, 1.0)] == [None] * 4
    assert not m.sensed.any()


def test_an_inbox_whose_count_is_not_its_blobs_is_declined_not_overrun():
    """The merge's lists are sized by the inbox's count: a blob holding more entries than that count (an Inbox
    built wrong) is declined, with the map unchanged, instead of written past them."""
    from swarm.robot.knowledge import KnownMap

    msgs = [(s % 60, P.pack([s % 16, s % 16, 0])) for s in range(200)]
    _, whole = wire.decode_obs(_obs(_blob(msgs)))
    assert whole.k == 200
    for k in (1, 2, 199):
        short = batch_merge.Inbox(whole.blob, k, whole.lo, whole.hi, whole.mine, whole.wrapped, whole.me)
        m = KnownMap(16, 16)
        before = (m.walls.tobytes(), m.visited.tobytes())
        assert batch_merge.merge_inbox(m, short, batch_merge.MARKS) is None
        assert (m.walls.tobytes(), m.visited.tobytes()) == before
    assert batch_merge.merge_inbox(KnownMap(16, 16), whole, batch_merge.MARKS) is not None
