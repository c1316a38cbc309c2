"""Wire protocol: every Zenoh key and every message schema of a run, in one module.

All keys of one run live under ``mazeswarm/<run_id>/``, so two runs never see each other's traffic even when
they share a router. Messages are msgpack maps with a schema version ``v``. Decoders validate strictly and
raise :class:`ProtocolError`; the processes drop (and count) anything that fails.

Keys (K = robot id):

=====================  ===============  =================  ==============================================
key                    publisher        subscriber         payload
=====================  ===============  =================  ==============================================
``obs/K``              world            robot K            observation for tick t (position, cell walls)
                                                           and netem's deliveries to K due at tick t; at
                                                           tick 0 also the robot's setup (strategy, params,
                                                           seed: its part of the run's configuration)
``pos``                world            netem              live robots and their cells at tick t; at tick 0
                                                           also netem's setup (radio, seed, team, clock)
``out/K``              robot K          netem              robot K's radio batch and its intent for tick t
``flush``              netem            world              netem decided every delivery of tick t; it
                                                           carries each robot's intent, as received, and
                                                           each robot's deliveries due at t + 1 (opaque)
``claim``              world queryable  robot --id auto    hands out the lowest free robot id (and, with
                                                           ``--auth``, that robot's Zenoh password)
``cut``                world            netem              real-time clock only: tick t's deadline passed,
                                                           flush now with the batches that arrived
``done``               world            everyone           the episode is over (reason, last tick)
``netem/stats``        netem queryable  world              final per-link radio statistics
``netem/hello``        netem queryable  world              the radio settings netem was given by hand (its
                                                           flags), merged by world into the configuration
``alive/ROLE/K``       liveliness       world, netem       a process is up and its publishers matched
=====================  ===============  =================  ==============================================

Message fields (msgpack map keys; every message also has ``v``, the schema version, and every tick message
``e``, its episode, and ``t``, its tick). Keys are one or two letters because they travel in every message of
every tick; a letter names a field only within its message (``s`` is the strategy in a robot's setup, the
sightings in an observation and the radio totals in a flush): renaming them would change every message's
bytes, which the golden digests pin, so the table says which is which.

==========  =====  ==================================================================================
message     key    field
==========  =====  ==================================================================================
obs/K       ``r``  robot id K
            ``x``  ``y``: its cell; ``w``: that cell's wall bits; ``W``, ``H``: maze width and height
            ``n``  team size
            ``d``  deliveries due at t (netem's opaque blob: ``[[src, payload], ...]``)
            ``s``  sightings (corridor sensing): flat ``[x, y, walls, ...]``; absent without
            ``c``  tick 0 only: the robot's setup, a map of ``s`` strategy spec, ``id`` strategy id,
                   ``p`` parameters, ``seed``, and with a team ``me`` its own capabilities
                   (``[speed, depth, range]``), ``tm`` every robot's (a known team), ``st`` every start
out/K       ``r``  robot id K
            ``m``  radio messages ``[[dst, payload], ...]`` (dst -1: broadcast)
            ``i``  intent: the move (0 stay, 1 N, 2 E, 3 S, 4 W)
pos         ``p``  live robots ``[[k, x, y], ...]``
            ``c``  tick 0 only: netem's setup: ``radio`` (the profile), ``seed``, ``n`` team size,
                   ``clock``, with the walls loss model ``walls`` and ``size``, with ranges ``rg``
flush       ``s``  stats: the tick's radio counters ``{name: int}``
            ``i``  intents ``[[k, move], ...]`` as received
            ``d``  deliveries for t + 1 ``[[k, blob], ...]``
            ``l``  link states, N x N ``LINK_*`` codes, row-major bytes
hello       ``radio``, ``n``: netem's radio flags and ``--robots``
claim       ``r``  the robot id handed out; ``pw`` its password; ``key``, ``crt`` its TLS key and cert
cut         (``e``, ``t`` only)
done        ``why`` the reason; ``more``: whether another episode follows
==========  =====  ==================================================================================

Episodes: one set of processes may play many episodes in a row (a persistent swarm, swarm.launch.Swarm). Every
tick message carries the episode number ``e`` (0, 1, ...) beside its tick ``t``, and a receiver drops (and
counts) a message of another episode. An episode starts with its tick-0 ``pos`` and ``obs`` (which carry the
setups) and ends with ``done`` for that episode; ``done``'s ``more`` says whether another episode may follow
(False: the processes exit).

The publisher and subscriber columns are enforced, not just documented: with ``--auth`` (the launcher's
default) Zenoh's access control lets robot K publish only ``out/K`` and receive only ``obs/K`` and ``done``
(swarm.transport.access).

DESIGN section 3 has each robot receive two messages a tick (observation, inbox) and send two (batch, intent).
Here each robot receives one and sends one, which the tick benchmark shows is much faster (every message costs
a wake-up in two processes): the intent rides in the robot's ``out/K`` message and netem passes it to world in
its ``flush``; netem's decided deliveries for tick t + 1 ride in that flush as one opaque msgpack blob per
robot, which world copies unopened into the robot's next ``obs/K``. netem still decides every delivery and is
still the only path between robots; world never reads or alters a blob (docs/deviations.md).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, NamedTuple

import msgpack

from swarm.grid import BROADCAST, MAX_ROBOTS
from swarm.team import MAX_DEPTH, RobotSpec, TeamError, spec_from_wire, spec_to_wire

VERSION = 1
ROOT = "mazeswarm"
#: Upper bound on any message we accept; bigger payloads are dropped before decoding.
MAX_MESSAGE_BYTES = 1 << 20
#: Per (sender, receiver) pair of a team: what netem's ``flush`` (each robot's deliveries) and its statistics
#: (one link-table row per pair, ~155 bytes) may add beyond MAX_MESSAGE_BYTES. Both grow with the team's
#: square: at 128 robots the statistics are 2.5 MB.
PAIR_MESSAGE_BYTES = 1024


def team_message_limit(robots: int) -> int:
    """The bound on a message that grows with the square of the team (``flush``, netem's statistics)."""
    return MAX_MESSAGE_BYTES + PAIR_MESSAGE_BYTES * max(0, robots) ** 2
#: Upper bound on one robot-to-robot payload (a radio message), and on messages per batch.
MAX_RADIO_PAYLOAD = 64 * 1024
MAX_BATCH = 256
#: Largest team any message may name (robot ids are 0..MAX_TEAM-1): the one team-size bound.
MAX_TEAM = MAX_ROBOTS
#: Codes of a flush's link states (``l``): what happened on each directed link (src, dst) in the tick.
LINK_NONE, LINK_OUT_OF_RANGE, LINK_LOST, LINK_DELIVERED = 0, 1, 2, 3


class ProtocolError(ValueError):
    """A message that does not match its schema."""


@dataclass(frozen=True)
class Keys:
    """Every key expression of one run."""

    run_id: str

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.run_id}"

    def obs(self, k: int) -> str:
        return f"{self.prefix}/obs/{k}"

    def out(self, k: int) -> str:
        return f"{self.prefix}/out/{k}"

    @property
    def out_all(self) -> str:
        return f"{self.prefix}/out/*"

    @property
    def pos(self) -> str:
        return f"{self.prefix}/pos"

    @property
    def flush(self) -> str:
        return f"{self.prefix}/flush"

    @property
    def claim(self) -> str:
        return f"{self.prefix}/claim"

    @property
    def cut(self) -> str:
        return f"{self.prefix}/cut"

    @property
    def done(self) -> str:
        return f"{self.prefix}/done"

    @property
    def netem_stats(self) -> str:
        return f"{self.prefix}/netem/stats"

    @property
    def netem_hello(self) -> str:
        return f"{self.prefix}/netem/hello"

    def alive(self, role: str, k: int | None = None) -> str:
        return f"{self.prefix}/alive/{role}" + ("" if k is None else f"/{k}")

    @property
    def alive_all(self) -> str:
        return f"{self.prefix}/alive/**"

    def parse_alive(self, key: str) -> tuple[str, int | None] | None:
        """``.../alive/robot/3`` -> ("robot", 3); ``.../alive/netem`` -> ("netem", None)."""
        head = f"{self.prefix}/alive/"
        if not key.startswith(head):
            return None
        parts = key[len(head):].split("/")
        if len(parts) == 1:
            return parts[0], None
        if len(parts) == 2 and parts[1].isdigit():
            return parts[0], int(parts[1])
        return None


def key_index(key: str) -> int | None:
    """The trailing robot id of a key such as ``.../out/3``, or None."""
    tail = key.rsplit("/", 1)[-1]
    return int(tail) if tail.isdigit() and len(tail) < 6 else None


# --------------------------------------------------------------------------------------------- encoding

_packers = threading.local()


def pack(obj: Any) -> bytes:
    """msgpack bytes of ``obj`` (bin type for bytes), the same as ``msgpack.packb(obj, use_bin_type=True)``.

    One Packer per thread, reused: packb builds a new one per call, about 1 us of a tick's few-us messages.
    """
    try:
        packer = _packers.packer
    except AttributeError:
        packer = _packers.packer = msgpack.Packer(use_bin_type=True)
    return packer.pack(obj)


def unpack_map(data: bytes, kind: str, limit: int = MAX_MESSAGE_BYTES) -> dict:
    """Decode a versioned msgpack map of at most ``limit`` bytes, or raise ProtocolError."""
    if len(data) > limit:
        raise ProtocolError(f"{kind}: oversized message ({len(data)} bytes)")
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception as e:  # msgpack raises several unrelated types for garbage
        raise ProtocolError(f"{kind}: not msgpack ({type(e).__name__})") from None
    if not isinstance(obj, dict):
        raise ProtocolError(f"{kind}: not a map")
    if obj.get("v") != VERSION:
        raise ProtocolError(f"{kind}: wrong version {obj.get('v')!r}")
    return obj


def _int(obj: dict, key: str, kind: str, lo: int = 0, hi: int = 1 << 31) -> int:
    val = obj.get(key)
    if type(val) is not int or not lo <= val < hi:
        raise ProtocolError(f"{kind}: bad {key!r}")
    return val


# --------------------------------------------------------------------------------------------- messages

@dataclass(frozen=True)
class RobotSetup:
    """A robot's part of the run's configuration, sent with its tick-0 observation (swarm.config).

    With a heterogeneous team (swarm.team) it also carries the robot's own capabilities (``me``), every
    robot's when the team is known in advance (``team``), and every start cell when they are not the default
    ones (``starts``); capabilities travel without their starts (swarm.team.spec_to_wire). Without a team the
    three are None and the message is the one without a team, byte for byte.
    """

    strategy: str  # the spec the robot loads (swarm.robot.strategies.load)
    strategy_id: str  # the versioned id that spec must give
    params: dict[str, Any]
    seed: int
    me: RobotSpec | list | None = None  # a RobotSpec or its wire form [speed, depth, range]
    team: tuple | None = None  # every robot's, RobotSpecs or wire forms, when the team is known
    starts: tuple[tuple[int, int], ...] | None = None

    def __post_init__(self) -> None:
        # Keep one form, RobotSpec without start, whichever the caller gave (swarm.config gives wire forms).
        def spec(v):
            return spec_from_wire(spec_to_wire(v) if isinstance(v, RobotSpec) else v)

        try:
            if self.me is not None:
                object.__setattr__(self, "me", spec(self.me))
            if self.team is not None:
                object.__setattr__(self, "team", tuple(spec(v) for v in self.team))
        except TeamError as e:
            raise ValueError(f"bad capabilities in a robot setup: {e}") from None
        if self.starts is not None:
            object.__setattr__(self, "starts", tuple((int(x), int(y)) for x, y in self.starts))


@dataclass(frozen=True)
class NetemSetup:
    """netem's part of the run's configuration, sent with the tick-0 ``pos``: the resolved radio (RadioProfile
    fields), the seed, the team size, the clock, the maze's walls (row-major uint8) for the ``walls`` model,
    and each robot's transmit range in px when a team sets ranges (None: every robot at the radio's)."""

    radio: dict[str, Any]
    seed: int
    robots: int
    clock: str
    walls: bytes | None = None
    size: tuple[int, int] | None = None
    ranges: tuple[float, ...] | None = None


#: Most extra cells one observation may carry: four lines of sight of swarm.team.MAX_DEPTH cells.
MAX_SIGHTINGS = 4 * MAX_DEPTH


@dataclass(frozen=True)
class Observation:
    """What world tells robot ``robot`` at tick ``t``: its cell and that cell's walls (N=1 E=2 S=4 W=8); at
    tick 0 also the robot's setup. A robot with corridor sensing (swarm.team) also gets ``sightings``, the
    other cells it sees this tick as ``(x, y, walls)`` (world.core.corridor_view without its own cell); the
    key is absent when there are none, so a cell-sensing robot's message is the one without a team, byte for byte."""

    t: int
    robot: int
    x: int
    y: int
    walls: int
    width: int
    height: int
    n_robots: int
    setup: RobotSetup | None = None
    episode: int = 0
    sightings: tuple[tuple[int, int, int], ...] = ()


class Batch(NamedTuple):
    """A robot's ``out/K`` message: its radio batch and its intent for tick ``t`` of episode ``e``."""

    e: int
    t: int
    robot: int
    msgs: list[tuple[int, bytes]]
    move: int


class Pos(NamedTuple):
    """world's ``pos``: the live robots' cells at tick ``t`` of episode ``e`` (netem's setup at tick 0)."""

    e: int
    t: int
    cells: dict[int, tuple[int, int]]
    setup: NetemSetup | None


class Flush(NamedTuple):
    """netem's ``flush``: it decided every delivery of tick ``t`` of episode ``e``."""

    e: int
    t: int
    stats: dict[str, int]
    intents: dict[int, int]
    deliveries: dict[int, bytes]
    links: bytes


class Done(NamedTuple):
    """world's ``done``: episode ``e`` ended at tick ``t`` (``why``); ``more``: another episode may follow."""

    e: int
    t: int
    why: str
    more: bool


class Cut(NamedTuple):
    """world's ``cut`` (real-time clock): tick ``t`` of episode ``e`` passed its deadline."""

    e: int
    t: int


MAX_EPISODES = 1 << 31


def _episode(m: dict, kind: str) -> int:
    return _int(m, "e", kind, 0, MAX_EPISODES) if "e" in m else 0


EMPTY_DELIVERIES = b"\x90"  # msgpack []
MAX_SETUP_TEXT = 4096
_PARAM_TYPES = (bool, int, float, str)


def _setup_text(m: dict, key: str, kind: str) -> str:
    val = m.get(key)
    if not isinstance(val, str) or not 0 < len(val) <= MAX_SETUP_TEXT:
        raise ProtocolError(f"{kind}: bad {key!r}")
    return val


def _encode_robot_setup(s: RobotSetup) -> dict:
    body = {"s": s.strategy, "id": s.strategy_id, "p": dict(s.params), "seed": s.seed}
    if s.me is not None:
        body["me"] = spec_to_wire(s.me)
    if s.team is not None:
        body["tm"] = [spec_to_wire(r) for r in s.team]
    if s.starts is not None:
        body["st"] = [[x, y] for x, y in s.starts]
    return body


def _decode_capabilities(m: dict) -> dict[str, Any]:
    """The team part of a robot's setup (``me``, ``tm``, ``st``), checked; {} when absent."""
    out: dict[str, Any] = {}
    try:
        if "me" in m:
            out["me"] = spec_from_wire(m["me"])
        if "tm" in m:
            team = m["tm"]
            if not isinstance(team, list) or not 0 < len(team) <= MAX_TEAM or "me" not in m:
                raise ProtocolError("obs: bad team")
            out["team"] = tuple(spec_from_wire(r) for r in team)
    except TeamError:
        raise ProtocolError("obs: bad capabilities") from None
    if "st" in m:
        starts = m["st"]
        if not isinstance(starts, list) or not 0 < len(starts) <= MAX_TEAM or not all(
                isinstance(c, list) and len(c) == 2 and all(type(v) is int and 0 <= v < 4096 for v in c)
                for c in starts):
            raise ProtocolError("obs: bad starts")
        out["starts"] = tuple((x, y) for x, y in starts)
    return out


def _decode_robot_setup(m: Any) -> RobotSetup:
    if not isinstance(m, dict):
        raise ProtocolError("obs: bad setup")
    params = m.get("p")
    if not isinstance(params, dict) or len(params) > 256 or not all(
            isinstance(k, str) and len(k) <= 64 and type(v) in _PARAM_TYPES and
            (not isinstance(v, str) or len(v) <= MAX_SETUP_TEXT) for k, v in params.items()):
        raise ProtocolError("obs: bad strategy parameters")
    return RobotSetup(strategy=_setup_text(m, "s", "obs"), strategy_id=_setup_text(m, "id", "obs"),
                      params=params, seed=_int(m, "seed", "obs", 0, 1 << 63), **_decode_capabilities(m))


def encode_obs(o: Observation, deliveries: bytes = EMPTY_DELIVERIES) -> bytes:
    """World's message to one robot: its observation plus netem's deliveries blob for the tick, unopened."""
    return encode_obs_fields(o.t, o.robot, o.x, o.y, o.walls, o.width, o.height, o.n_robots, o.episode,
                             deliveries, o.setup, o.sightings)


def encode_obs_fields(t: int, robot: int, x: int, y: int, walls: int, width: int, height: int, n_robots: int,
                      episode: int = 0, deliveries: bytes = EMPTY_DELIVERIES, setup: RobotSetup | None = None,
                      sightings: tuple[tuple[int, int, int], ...] = ()) -> bytes:
    """:func:`encode_obs` of the Observation these fields make, without making it (world's tick loop)."""
    body = {"v": VERSION, "e": episode, "t": t, "r": robot, "x": x, "y": y, "w": walls, "W": width,
            "H": height, "n": n_robots, "d": deliveries}
    if setup is not None:
        body["c"] = _encode_robot_setup(setup)
    if sightings:
        body["s"] = [v for cell in sightings for v in cell]
    return pack(body)


def _decode_sightings(m: dict, W: int, H: int) -> tuple[tuple[int, int, int], ...]:
    raw = m.get("s")
    if raw is None:
        return ()
    if (not isinstance(raw, list) or not 0 < len(raw) <= 3 * MAX_SIGHTINGS or len(raw) % 3
            or any(type(v) is not int for v in raw)):
        raise ProtocolError("obs: bad sightings")
    cells = tuple(zip(raw[0::3], raw[1::3], raw[2::3]))
    if not all(0 <= x < W and 0 <= y < H and 0 <= w < 16 for x, y, w in cells):
        raise ProtocolError("obs: bad sightings")
    return cells


def _observation(**fields: Any) -> Observation:
    """``Observation(**fields)`` for fields the caller checked, every one given: the same object (fields,
    equality, repr) without the frozen dataclass's ``__init__``, which sets each field through
    ``object.__setattr__`` (5 us of a robot's ~20 us decode, every tick)."""
    obs = object.__new__(Observation)
    obs.__dict__.update(fields)
    return obs


def decode_obs(data: bytes) -> tuple[Observation, list[tuple[int, bytes]]]:
    """-> (observation, [(source robot, payload)] delivered at the observation's tick)."""
    obs, blob = decode_obs_blob(data)
    return obs, decode_deliveries(blob)


def decode_obs_blob(data: bytes) -> tuple[Observation, bytes]:
    """:func:`decode_obs` with the deliveries left as netem's blob (checked by the caller: a robot reads them
    where they lie, swarm.robot.wire): every check of the observation itself, in the same order."""
    m = unpack_map(data, "obs")
    W = _int(m, "W", "obs", 1, 4096)
    H = _int(m, "H", "obs", 1, 4096)
    setup = _decode_robot_setup(m["c"]) if "c" in m else None
    obs = _observation(t=_int(m, "t", "obs"), robot=_int(m, "r", "obs", 0, MAX_TEAM),
                       x=_int(m, "x", "obs", 0, W), y=_int(m, "y", "obs", 0, H),
                       walls=_int(m, "w", "obs", 0, 16), width=W, height=H,
                       n_robots=_int(m, "n", "obs", 1, MAX_TEAM + 1), setup=setup, episode=_episode(m, "obs"),
                       sightings=_decode_sightings(m, W, H))
    if (setup is None) != (obs.t != 0):
        raise ProtocolError("obs: a setup comes with tick 0, and only then")
    blob = m.get("d")
    if not isinstance(blob, bytes):
        raise ProtocolError("obs: bad deliveries")
    return obs, blob


def encode_batch(t: int, robot: int, msgs: list[tuple[int, bytes]], move: int, e: int = 0) -> bytes:
    """A robot's tick: its radio batch (``msgs``: (destination or BROADCAST, payload)) and its intent ``move``."""
    return pack({"v": VERSION, "e": e, "t": t, "r": robot, "m": [[d, p] for d, p in msgs], "i": move})


def decode_batch(data: bytes) -> Batch:
    """Raises ProtocolError on any malformed entry."""
    m = unpack_map(data, "batch")
    t, r = _int(m, "t", "batch"), _int(m, "r", "batch", 0, MAX_TEAM)
    move = _int(m, "i", "batch", 0, 5)
    raw = m.get("m")
    if not isinstance(raw, list) or len(raw) > MAX_BATCH:
        raise ProtocolError("batch: bad message list")
    msgs = []
    for item in raw:
        if (not isinstance(item, list) or len(item) != 2 or type(item[0]) is not int
                or not isinstance(item[1], bytes) or len(item[1]) > MAX_RADIO_PAYLOAD or item[0] < BROADCAST):
            raise ProtocolError("batch: bad message entry")
        msgs.append((item[0], item[1]))
    return Batch(_episode(m, "batch"), t, r, msgs, move)


def encode_deliveries(msgs: list[tuple[int, bytes]]) -> bytes:
    """netem's deliveries to one robot for one tick: [(source robot, payload)] in a deterministic order."""
    return pack([[src, p] for src, p in msgs])


def pack_delivery(src: int, payload: bytes) -> bytes:
    """One delivered message as it sits inside a deliveries blob: pack it once, join it for every receiver."""
    return pack([src, payload])


def join_deliveries(packed: list[bytes]) -> bytes:
    """:func:`encode_deliveries`, byte for byte, of the messages whose :func:`pack_delivery` bytes these
    are."""
    n = len(packed)
    head = bytes((0x90 | n,)) if n < 16 else (b"\xdc" + n.to_bytes(2, "big") if n < 1 << 16
                                             else b"\xdd" + n.to_bytes(4, "big"))  # msgpack's array header
    return head + b"".join(packed)


def _no_ext(code: int, data: bytes) -> None:
    raise ValueError("an ext type")


def decode_deliveries(blob: bytes) -> list[tuple[int, bytes]]:
    try:
        # Arrays as tuples: the entries as they are. No ext types (an ExtType is a tuple-like (int, bytes)).
        raw = msgpack.unpackb(blob, raw=False, use_list=False, ext_hook=_no_ext)
    except Exception as e:  # msgpack raises several unrelated types for garbage
        raise ProtocolError(f"deliveries: not msgpack ({type(e).__name__})") from None
    if type(raw) is not tuple:
        raise ProtocolError("deliveries: not a list")
    # Every entry must be a 2-array (src int, payload bytes). Unpacking each into two names checks that in
    # fewer steps than testing its type and length (a robot decodes ~60 a tick at 64 robots): of what
    # msgpack decodes, only a 2-tuple yields an int and then bytes (a str yields strs, bytes yields ints, a
    # map's keys are str or bytes, scalars are not iterable, ext types are refused above).
    try:
        for src, payload in raw:
            if type(src) is not int or type(payload) is not bytes:
                raise ProtocolError("deliveries: bad entry")
    except (TypeError, ValueError):  # not iterable, or not two items
        raise ProtocolError("deliveries: bad entry") from None
    return list(raw)


def encode_pos(t: int, cells: dict[int, tuple[int, int]], setup: NetemSetup | None = None, e: int = 0) -> bytes:
    """Live robots and their cells at tick t (netem needs them for range gating); at tick 0 netem's setup."""
    body: dict[str, Any] = {"v": VERSION, "e": e, "t": t,
                            "p": [[k, x, y] for k, (x, y) in sorted(cells.items())]}
    if setup is not None:
        body["c"] = {"radio": dict(setup.radio), "seed": setup.seed, "n": setup.robots, "clock": setup.clock}
        if setup.walls is not None and setup.size is not None:
            body["c"]["walls"], body["c"]["size"] = setup.walls, list(setup.size)
        if setup.ranges is not None:
            body["c"]["rg"] = [float(r) for r in setup.ranges]
    return pack(body)


def _decode_netem_setup(m: Any) -> NetemSetup:
    if not isinstance(m, dict):
        raise ProtocolError("pos: bad setup")
    radio = m.get("radio")
    if not isinstance(radio, dict) or len(radio) > 64 or not all(
            isinstance(k, str) and (v is None or type(v) in _PARAM_TYPES) for k, v in radio.items()):
        raise ProtocolError("pos: bad radio")
    clock = m.get("clock")
    if clock not in ("lockstep", "realtime"):
        raise ProtocolError("pos: bad clock")
    walls, size = m.get("walls"), m.get("size")
    if walls is not None:
        if (not isinstance(walls, bytes) or not isinstance(size, list) or len(size) != 2
                or not all(type(v) is int and 0 < v <= 4096 for v in size) or len(walls) != size[0] * size[1]):
            raise ProtocolError("pos: bad walls")
        size = (size[0], size[1])
    robots = _int(m, "n", "pos", 1, MAX_TEAM + 1)
    ranges = m.get("rg")
    if ranges is not None:
        if (not isinstance(ranges, list) or len(ranges) != robots
                or not all(type(r) is float and 0 <= r < float("inf") for r in ranges)):
            raise ProtocolError("pos: bad ranges")
        ranges = tuple(ranges)
    return NetemSetup(radio=radio, seed=_int(m, "seed", "pos", 0, 1 << 63), robots=robots,
                      clock=clock, walls=walls, size=size if walls is not None else None, ranges=ranges)


def decode_pos(data: bytes) -> Pos:
    """The live robots' cells, and netem's setup at tick 0 (None otherwise)."""
    m = unpack_map(data, "pos")
    t = _int(m, "t", "pos")
    setup = _decode_netem_setup(m["c"]) if "c" in m else None
    if (setup is None) != (t != 0):
        raise ProtocolError("pos: a setup comes with tick 0, and only then")
    raw = m.get("p")
    if not isinstance(raw, list):
        raise ProtocolError("pos: bad list")
    cells = {}
    for item in raw:
        if not isinstance(item, list) or len(item) != 3 or any(type(v) is not int or v < 0 for v in item):
            raise ProtocolError("pos: bad entry")
        cells[item[0]] = (item[1], item[2])
    return Pos(_episode(m, "pos"), t, cells, setup)


def encode_hello(radio: dict[str, Any], robots: int | None) -> bytes:
    """netem's answer to ``netem/hello``: the radio settings it was given by hand, and its ``--robots``."""
    body: dict[str, Any] = {"v": VERSION, "radio": dict(radio)}
    if robots is not None:
        body["n"] = robots
    return pack(body)


def decode_hello(data: bytes) -> tuple[dict[str, Any], int | None]:
    m = unpack_map(data, "hello")
    radio = m.get("radio")
    if not isinstance(radio, dict) or len(radio) > 64 or not all(
            isinstance(k, str) and (v is None or type(v) in _PARAM_TYPES) for k, v in radio.items()):
        raise ProtocolError("hello: bad radio")
    return radio, (_int(m, "n", "hello", 1, MAX_TEAM + 1) if "n" in m else None)


def encode_flush(t: int, stats: dict[str, int], intents: dict[int, int], deliveries: dict[int, bytes],
                 links: bytes = b"", e: int = 0) -> bytes:
    """netem's end of tick t: the tick's radio totals, every live robot's intent as it arrived, each
    robot's deliveries blob for tick t + 1 (see :func:`encode_deliveries`), and the N x N link states of the
    tick (``LINK_*`` codes, row-major uint8) for the recording."""
    return pack({"v": VERSION, "e": e, "t": t, "s": stats, "i": [[k, m] for k, m in sorted(intents.items())],
                 "d": [[k, b] for k, b in sorted(deliveries.items())], "l": links})


def decode_flush(data: bytes, limit: int = MAX_MESSAGE_BYTES) -> Flush:
    """``limit``: the bound on its size (a large team's flush needs :func:`team_message_limit`)."""
    m = unpack_map(data, "flush", limit)
    t = _int(m, "t", "flush")
    s = m.get("s")
    if not isinstance(s, dict) or not all(isinstance(k, str) and type(v) is int for k, v in s.items()):
        raise ProtocolError("flush: bad stats")
    raw = m.get("i")
    if not isinstance(raw, list) or not all(
            isinstance(e, list) and len(e) == 2 and type(e[0]) is int and type(e[1]) is int and 0 <= e[1] < 5
            and 0 <= e[0] < MAX_TEAM for e in raw):
        raise ProtocolError("flush: bad intents")
    dl = m.get("d")
    if not isinstance(dl, list) or not all(
            isinstance(e, list) and len(e) == 2 and type(e[0]) is int and isinstance(e[1], bytes) for e in dl):
        raise ProtocolError("flush: bad deliveries")
    links = m.get("l", b"")
    if not isinstance(links, bytes):
        raise ProtocolError("flush: bad link states")
    return Flush(_episode(m, "flush"), t, s, {k: move for k, move in raw}, {k: b for k, b in dl}, links)


class Claim(NamedTuple):
    """World's answer to ``claim``: the robot id and, with ``--auth``, that robot's Zenoh password and (tls/
    endpoints) its TLS key and certificate, PEM."""

    robot: int
    password: str | None = None
    key: bytes | None = None
    cert: bytes | None = None


def encode_claim(robot: int, password: str | None = None, key: bytes | None = None,
                 cert: bytes | None = None) -> bytes:
    body: dict[str, Any] = {"v": VERSION, "r": robot}
    if password is not None:
        body["pw"] = password
    if key is not None and cert is not None:
        body["key"], body["crt"] = key, cert
    return pack(body)


def decode_claim(data: bytes) -> Claim:
    m = unpack_map(data, "claim")
    pw = m.get("pw")
    if pw is not None and (not isinstance(pw, str) or not 0 < len(pw) <= 256 or ":" in pw):
        raise ProtocolError("claim: bad password")
    key, cert = m.get("key"), m.get("crt")
    if (key is None) != (cert is None) or any(v is not None and (not isinstance(v, bytes) or len(v) > 16384)
                                              for v in (key, cert)):
        raise ProtocolError("claim: bad key pair")
    return Claim(_int(m, "r", "claim", 0, MAX_TEAM), pw, key, cert)


def encode_cut(t: int, e: int = 0) -> bytes:
    return pack({"v": VERSION, "e": e, "t": t})


def decode_cut(data: bytes) -> Cut:
    m = unpack_map(data, "cut")
    return Cut(_episode(m, "cut"), _int(m, "t", "cut"))


def encode_done(t: int, reason: str, e: int = 0, more: bool = False) -> bytes:
    return pack({"v": VERSION, "e": e, "t": t, "why": reason, "more": more})


def decode_done(data: bytes) -> Done:
    m = unpack_map(data, "done")
    why, more = m.get("why"), m.get("more", False)
    if not isinstance(why, str) or len(why) > 256:
        raise ProtocolError("done: bad reason")
    if not isinstance(more, bool):
        raise ProtocolError("done: bad 'more'")
    return Done(_episode(m, "done"), _int(m, "t", "done"), why, more)
