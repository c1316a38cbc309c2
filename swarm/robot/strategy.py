"""The strategy interface every exploration strategy implements.

A strategy sees only what its robot knows: the observation of its own cell each tick and the radio messages it
received (already decoded from msgpack). Each tick the agent loop calls, in order:

1. :meth:`Strategy.receive` once per delivered message (a malformed message may raise ValueError, TypeError,
   KeyError or IndexError: the agent drops and counts it; any other exception is a bug that fails the run);
2. :meth:`Strategy.decide` with the robot's sensed cell, returning the move and the outgoing messages.

Messages are (destination robot or BROADCAST, msgpack-able object); their encoded size is what netem counts.

Heterogeneous teams (swarm.team, docs/teams.md): a strategy knows its own capabilities (``self.me``: start,
speed period, sensing, range), every robot's start (``self.starts``) and its teammates' capabilities only when
the team is known in advance (``self.team``; None in a run without a team file, where every robot is the default
robot). The agent calls :meth:`Strategy.join_team` once, before the first tick, in a run with a team or custom
starts; :meth:`Strategy.see` with the extra cells a corridor-sensing robot sees; and on a tick the robot's
speed period does not let it move (``t % self.me.speed != 0``), :meth:`Strategy.hold` instead of ``decide``.

Parameters: a strategy declares its switches and constants in ``PARAMS`` (name -> :class:`Param`: type,
default, help, bounds, an optional validator). They arrive already checked as ``self.params`` (every declared
name, defaults filled in); an unknown name or a bad value is a :class:`StrategyError` before the run starts
(``--param KEY=VALUE``; the run's configuration records them, see swarm.robot.strategies.label).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from itertools import chain, compress, repeat
from operator import add, is_, itemgetter
from typing import Any, ClassVar

import msgpack
import numpy as np

from swarm.grid import BROADCAST, STAY, start_cells
from swarm.robot import batch_merge, comm
from swarm.robot.knowledge import KnownMap
from swarm.team import RobotSpec, TeamView

Outgoing = list[tuple[int, Any]]


class StrategyError(ValueError):
    """A strategy that cannot be loaded, or parameters it does not accept; ``str(e)`` is one line."""


_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


@dataclass(frozen=True)
class Param:
    """One declared strategy parameter.

    Attributes:
        type: ``bool``, ``int``, ``float`` or ``str``.
        default: The value when the parameter is not given (of ``type``).
        help: What it changes, one line.
        lo: Smallest allowed value (numbers), inclusive.
        hi: Largest allowed value (numbers), inclusive.
        choices: Allowed values (strings).
        check: An optional validator, called with the typed value after the checks above (not for the
            default); it returns the value to use (it may normalise it, e.g. make a path absolute) and raises
            StrategyError or ValueError, with a one-line reason, if the value is unusable. A ``str`` parameter
            naming a file is checked here, when the run's configuration is resolved, so a bad file is one line
            and exit status 2 before anything starts.
        omit_default: Recorded (in a run's configuration and the robots' setup) only when it differs from
            its default, so declaring it changes no record of a run that leaves it alone (the communication
            family, :data:`COMM`, added to strategies whose runs were recorded before).
    """

    type: type
    default: Any
    help: str = ""
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], Any] | None = None
    omit_default: bool = False

    def parse(self, name: str, value: Any) -> Any:
        """``value`` (a command-line string, or a JSON value from a configuration) as this parameter's type.

        Raises:
            StrategyError: The value does not fit.
        """
        t = self.type
        if isinstance(value, str) and t is not str:
            text = value.strip().lower()
            try:
                if t is bool:
                    if text not in _TRUE + _FALSE:
                        raise ValueError
                    value = text in _TRUE
                else:
                    value = t(text)
            except ValueError:
                raise StrategyError(f"parameter {name}: {value!r} is not a {t.__name__}") from None
        if t is float and type(value) is int:
            value = float(value)
        if type(value) is not t:
            raise StrategyError(f"parameter {name}: {value!r} is not a {t.__name__}")
        if t is float and not math.isfinite(value):
            raise StrategyError(f"parameter {name}: {value!r} is not a finite number")
        if self.lo is not None and value < self.lo or self.hi is not None and value > self.hi:
            raise StrategyError(f"parameter {name}: {value!r} is outside [{self.lo}, {self.hi}]")
        if self.choices is not None and value not in self.choices:
            raise StrategyError(f"parameter {name}: {value!r} is not one of {', '.join(self.choices)}")
        if self.check is not None and value != self.default:
            try:
                value = self.check(value)
            except (StrategyError, ValueError) as e:
                raise StrategyError(f"parameter {name}: {e}") from None
        return value


#: The switch every built-in declares: whether its broadcast carries the walls of the sender's cell.
SHARE_WALLS = Param(bool, True, "the broadcast carries the walls of the sender's cell (receivers can plan "
                                "through cells teammates explored); false: the position only")

#: The communication family every built-in that talks declares (swarm.robot.comm): when its broadcast goes
#: out and which repeated marks it carries. At their defaults nothing changes and nothing more is recorded.
COMM = {
    "comm": Param(str, "every", "when to broadcast: every tick; event: only on news (a cell not announced, a "
                                "changed intent) and heartbeats; voi: when the expected ticks saved exceed "
                                "price x bytes, and heartbeats", choices=comm.MODES, omit_default=True),
    "heartbeat": Param(int, 10, "event, voi: a message at least every this many ticks (teammates keep its "
                                "position)", lo=1, hi=100000, omit_default=True),
    "repeat": Param(int, 0, "each message repeats the last this many new cells it announced (a lost mark "
                            "is repaired)", lo=0, hi=comm.MAX_REPEATS, omit_default=True),
    "price": Param(float, 0.1, "voi: ticks of teammates' time one byte is worth", lo=0.0, hi=1e6,
                   omit_default=True),
}


class Strategy(ABC):
    """Base class: keeps the robot's :class:`KnownMap` and the last known cells of teammates."""

    #: Versioned id, e.g. "dfs-v1": bump the version whenever behaviour changes results.
    id: ClassVar[str] = "base-v0"
    #: Declared parameters (name -> Param); subclasses extend their parent's: ``{**Base.PARAMS, ...}``.
    PARAMS: ClassVar[dict[str, Param]] = {}

    def __init__(self, robot_id: int, n_robots: int, width: int, height: int, rng: np.random.Generator,
                 params: Mapping[str, Any] | None = None) -> None:
        #: Every declared parameter's value, checked, defaults filled in.
        self.params: dict[str, Any] = check_params(type(self), params or {}, recorded=False)
        self.robot_id = robot_id
        self.n_robots = n_robots
        self.map = KnownMap(width, height)
        self.rng = rng
        self.teammates: dict[int, tuple[int, int, int]] = {}  # robot -> (x, y, tick heard)
        self.t = 0
        #: Its own capabilities (swarm.team.RobotSpec); the default robot unless join_team says otherwise.
        self.me = RobotSpec()
        #: Each robot's capabilities as far as it knows them (None entries: unknown), or None: no team file.
        self.team: tuple[RobotSpec | None, ...] | None = None
        self._starts: tuple[tuple[int, int], ...] | None = None
        #: Payloads :meth:`receive_packed` merged, -> (x, y): while no sensed cell's walls change (the map's
        #: ``resensed`` count), such a mark again changes nothing on the map.
        self._merged_marks: dict[bytes, tuple[int, int]] = {}
        self._merged_for: tuple[KnownMap, int] | None = None
        p = self.params
        #: The sending side of the communication family (swarm.robot.comm), or None: a broadcast every tick.
        self.comm_gate: comm.Gate | None = None
        if "comm" in p and (p["comm"] != "every" or p["repeat"] > 0):
            self.comm_gate = comm.Gate(p["comm"], p["heartbeat"], p["repeat"], p["price"], BROADCAST, width,
                                       height)

    @classmethod
    def check_maze(cls, params: dict[str, Any], width: int, height: int) -> None:
        """Refuse, with a one-line StrategyError, a maze size these checked parameters cannot run on (a policy
        trained for another size); called when a run's configuration is resolved. Default: any size."""

    # -- what the robot knows of its team (heterogeneous teams, swarm.team) ---------------------------------
    @property
    def starts(self) -> tuple[tuple[int, int], ...]:
        """Every robot's start cell (always known; the default ones unless the run set others)."""
        if self._starts is None:
            self._starts = tuple(start_cells(self.map.width, self.map.height, self.n_robots))
        return self._starts

    def join_team(self, view: TeamView) -> None:
        """What the robot knows of its team (swarm.team.TeamView), given once before the first tick.
        Strategies that plan with starts or capabilities override it (calling this first)."""
        self.me, self.team, self._starts = view.me, view.team, view.starts

    def moves_at(self, t: int) -> bool:
        """Whether its speed period lets it move at tick t (the agent then calls decide, else hold)."""
        return t % self.me.speed == 0

    def see(self, sightings) -> None:
        """Corridor sensing: the walls of the other cells it sees this tick, ``(x, y, walls)`` each. They are
        sensed, not explored: only cells it stands in are marked (called by the agent after observe)."""
        m = self.map
        sensed, known, sense = m.sensed, m.walls, m.sense
        for x, y, walls in sightings:
            # A cell seen again (most of a corridor view, tick after tick) changes nothing: skip the update.
            if not (sensed[y, x] and known[y, x] == walls):
                sense(x, y, walls)

    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: the messages to send, and STAY.

        The default runs :meth:`decide` and discards its move, so a strategy that does not override this sees
        the held move as refused on its next tick (which it must handle anyway). The built-ins override it to
        keep their bookkeeping of moves exact.
        """
        _, out = self.decide(t, x, y)
        return STAY, out

    def receive(self, src: int, msg: Any) -> None:
        """Merge one received message. The default understands ``[x, y]`` and ``[x, y, walls]`` marks."""
        if not isinstance(msg, list) or len(msg) not in (2, 3) or any(type(v) is not int for v in msg):
            raise ValueError("not an [x, y] or [x, y, walls] mark")
        self.merge_cell(src, msg[0], msg[1], msg[2] if len(msg) == 3 else None)

    def receive_packed(self, msgs: list[tuple[int, bytes]]) -> bool:
        """Merge a tick's messages ``(src, msgpack payload)`` in one vectorised step, exactly as decoding each
        and calling :meth:`receive` in order would; or change nothing and return False when it cannot vouch
        for that (a strategy that overrides ``receive`` without this, a malformed message, marks that
        contradict each other or the map): the agent then goes message by message, rejecting and counting
        each bad one."""
        if type(self).receive is not Strategy.receive:
            return False
        return self.receive_marks_packed(msgs)

    def receive_inbox(self, inbox: batch_merge.Inbox) -> bool:
        """:meth:`receive_packed` of a tick's messages still packed in their deliveries blob
        (swarm.robot.wire), read where they lie in one compiled call, without a list of messages; or nothing
        changed and False: the agent then hands :meth:`receive_packed` the list, as without it. A strategy
        that overrides ``receive`` or ``receive_packed`` (a plug-in) gets False here, so it sees the list."""
        cls = type(self)
        if (cls.receive is not Strategy.receive or cls.receive_packed is not Strategy.receive_packed
                or "receive_packed" in self.__dict__):  # (an instance's own, a harness's wrapper)
            return False
        return self.receive_marks_inbox(inbox)

    def receive_marks_inbox(self, inbox: batch_merge.Inbox) -> bool:
        """:meth:`receive_marks_packed` by :meth:`receive_inbox`: the compiled merge of the payloads where
        they lie, or False when it does not vouch for them (then the list goes through receive_marks_packed's
        steps, which decide)."""
        if type(self).receive_marks_packed is not Strategy.receive_marks_packed:
            return False  # a plug-in's own merge of marks: it gets the list
        got = batch_merge.merge_inbox(self.map, inbox, batch_merge.MARKS)
        if got is None:
            return False
        srcs, (xs, ys) = got
        self.teammates.update(zip(srcs, zip(xs, ys, repeat(self.t))))
        return True

    def receive_marks_packed(self, msgs: list[tuple[int, bytes]]) -> bool:
        """:meth:`receive_packed` for messages that are ``[x, y]`` / ``[x, y, walls]`` marks, whatever the
        subclass's ``receive`` (a strategy whose own messages reduce to marks in some mode, e.g. without
        ``share_intent``, calls it directly)."""
        m = self.map
        # In C, one call: every payload read, checked and merged (None: kernels off, or a batch it does not
        # vouch for, which the steps below decide; they remember merged payloads, which the call needs not).
        got = batch_merge.merge_messages(m, list(map(_PAYLOAD, msgs)), batch_merge.MARKS)
        if got is not None:
            self.teammates.update(zip(map(_SRC, msgs), zip(got[0], got[1], repeat(self.t))))
            return True
        merged = self._merged_marks
        if self._merged_for != (m, m.resensed) or len(merged) > 4 * m.width * m.height:
            merged.clear()
            self._merged_for = (m, m.resensed)
        try:
            # Most of a tick's marks repeat payloads merged before (a teammate in a cell this robot heard of
            # or sensed): the map already holds them, and only the sender's position changes.
            payloads = list(map(_PAYLOAD, msgs))
            known = list(map(merged.get, payloads))
        except TypeError:  # an unhashable payload (a bytearray): the vectorised step below takes them all
            fresh, merged = msgs, {}
        else:
            if None not in known:  # nothing fresh (every message at once, without a Python loop)
                self.teammates.update(zip(map(_SRC, msgs), map(add, known, repeat((self.t,)))))
                return True
            idx = list(compress(range(len(known)), map(is_, known, repeat(None))))
            fresh = [msgs[i] for i in idx]
        xs: list[int] = []
        ys: list[int] = []
        small = _small_marks(fresh, m.width, m.height) if fresh is not msgs else None
        if small is not None:  # a few fresh marks of small ints: merged in Python, without numpy's overhead
            xs, ys, walls = small
            if not m.merge_mark_list([y * m.width + x for x, y in zip(xs, ys)], walls):
                return False
        elif fresh:
            cells = int_lists(fresh, (2, 3))
            if cells is None or (cells.shape[1] == 3 and (cells[:, 2] < 0).any()):
                return False
            if cells.shape[1] == 2:
                cells = np.concatenate([cells, np.full((cells.shape[0], 1), -1, dtype=np.int64)], axis=1)
            if not self._merge_map(cells):
                return False
            xs, ys = cells[:, 0].tolist(), cells[:, 1].tolist()
        t, teammates = self.t, self.teammates
        # In order, as merge_cell would: the last message of a sender wins.
        if fresh is msgs:  # (an unhashable payload: nothing is remembered)
            teammates.update(zip(map(_SRC, msgs), zip(xs, ys, repeat(t))))
            return True
        fresh_payloads = list(map(_PAYLOAD, fresh))
        if set(map(type, fresh_payloads)) == {bytes}:  # remembered now, so every payload has its cell
            merged.update(zip(fresh_payloads, zip(xs, ys)))
            known = list(map(merged.__getitem__, payloads))
        else:
            for i, xy in zip(idx, zip(xs, ys)):
                known[i] = xy
            merged.update((p, xy) for p, xy in zip(fresh_payloads, zip(xs, ys)) if type(p) is bytes)
        teammates.update(zip(map(_SRC, msgs), map(add, known, repeat((t,)))))
        return True

    def merge_cells(self, srcs: list[int], marks: np.ndarray) -> bool:
        """:meth:`merge_cell` of every message at once, or nothing and False (see :meth:`receive_all`);
        ``marks`` is ``(k, 3)``: x, y, walls (-1: none) of the mark ``srcs[i]`` sent."""
        if not self._merge_map(marks):
            return False
        self.teammates.update(zip(srcs, zip(marks[:, 0].tolist(), marks[:, 1].tolist(), repeat(self.t))))
        return True

    def _merge_map(self, marks: np.ndarray) -> bool:
        """The map's part of :meth:`merge_cells`: every mark in bounds and consistent, then merged; or
        nothing and False."""
        m = self.map
        fast = batch_merge.merge_marks_xyw(m, marks)  # the same checks and changes in C (None: kernels off)
        if fast is not None:
            return fast
        xs, ys, walls = marks[:, 0], marks[:, 1], marks[:, 2]
        # Unsigned views: a negative coordinate is out of range too; walls -1 (none) .. 15.
        if not ((marks[:, :2].view(np.uint64) < m.shape_xy).all()
                and ((walls + 1).view(np.uint64) <= 16).all()):
            return False
        return m.merge_marks(ys * m.width + xs, walls)

    def cell_message(self, x: int, y: int) -> list[int]:
        """The explored mark of (x, y): ``[x, y, walls]`` if ``share_walls`` is declared and on, else
        ``[x, y]``."""
        if self.params.get("share_walls", False):
            return [x, y, self.map.walls.item(y, x)]
        return [x, y]

    # -- the communication family (swarm.robot.comm) -----------------------------------------------------
    def comm_intent(self, out: Outgoing) -> Any:
        """What this tick's messages announce of its plans, compared tick to tick by ``comm=event``: a change
        is news. None (the default): nothing but its cell."""
        return None

    def own_mark(self, x: int, y: int) -> tuple[int, int, int]:
        """Its cell as a repeated mark: ``(x, y, walls)``, walls -1 without ``share_walls``."""
        return (x, y, int(self.map.walls[y, x]) if self.params.get("share_walls", False) else -1)

    def talk(self, t: int, x: int, y: int, out: Outgoing) -> Outgoing:
        """The messages that go out this tick: ``out`` itself without a gate, else the gate's choice."""
        gate = self.comm_gate
        if gate is None:
            return out
        return gate.outgoing(t, self.own_mark(x, y), self.comm_intent(out), out, self.teammates,
                             getattr(self, "known_before", False))

    def merge_repeats(self, marks: list[tuple[int, int, int]]) -> None:
        """Repeated explored marks a teammate's message carried (swarm.robot.comm): each cell is marked explored
        and its walls learnt, as :meth:`merge_cell` does, but the sender's position is left alone (it was not
        there this tick). A repeat is old news: one whose walls contradict what this robot knows is ignored,
        and one outside the map is ignored; the agent merges them after every message of the tick on either
        receive path, so both agree."""
        m = self.map
        for x, y, walls in marks:
            if not m.inside(x, y):
                continue
            if walls >= 0:
                if m.sensed[y, x]:
                    if int(m.walls[y, x]) != walls:
                        continue
                else:
                    m.sense(x, y, walls)
            m.mark(x, y)

    def merge_cell(self, src: int, x: int, y: int, walls: int | None = None) -> None:
        """A teammate stood in (x, y) (and saw ``walls`` there): mark it explored, learn its walls.

        Walls that contradict what this robot sensed itself are rejected (ValueError), never merged.
        """
        if not self.map.inside(x, y) or (walls is not None and not 0 <= walls <= 15):
            raise ValueError("bad cell or walls")
        if walls is not None:
            if self.map.sensed[y, x]:
                if int(self.map.walls[y, x]) != walls:
                    raise ValueError("walls contradict what this robot knows of the cell")
            else:
                self.map.sense(x, y, walls)
        self.map.mark(x, y)
        self.teammates[src] = (x, y, self.t)

    def observe(self, t: int, x: int, y: int, walls: int) -> None:
        """Sense the current cell (called by the agent before decide)."""
        self.t = t
        m = self.map
        # known_before: whether the cell was already explored as far as it heard (a teammate announced it):
        # then it is not news for ``comm=event`` (swarm.robot.comm).
        # In C, one call (None: kernels off, another kind of map, or a cell off the map: the steps below).
        got = batch_merge.observe_cell(m, x, y, walls) if type(m) is KnownMap else None
        if got is not None:
            self.known_before = bool(got & 1)
            m.resensed += got >> 1
            return
        self.known_before = bool(m.visited.item(y, x))
        m.sense(x, y, walls)
        m.mark(x, y, own=True)

    @abstractmethod
    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """Choose the move (STAY, NORTH, EAST, SOUTH, WEST) and the messages to send at tick t."""


class Idle(Strategy):
    """Stays put and says nothing: a baseline for benchmarks of the runtime itself."""

    id = "idle-v1"

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        return STAY, []


def check_params(cls: type[Strategy], given: Mapping[str, Any], recorded: bool = True) -> dict[str, Any]:
    """Every parameter ``cls`` declares, typed: ``given`` (strings or JSON values) over the defaults; with
    ``recorded`` (what a run's configuration records) less the ``omit_default`` ones left at their default.

    Raises:
        StrategyError: An undeclared name or a value that does not fit.
    """
    declared = cls.PARAMS
    unknown = sorted(set(given) - set(declared))
    if unknown:
        known = ", ".join(sorted(declared)) or "none"
        raise StrategyError(f"{cls.id}: unknown parameter{'s' if len(unknown) > 1 else ''} "
                            f"{', '.join(unknown)} (declared: {known})")
    out = {name: (p.parse(name, given[name]) if name in given else p.default) for name, p in declared.items()}
    if recorded:
        for name, p in declared.items():
            if p.omit_default and out[name] == p.default:
                del out[name]
    return out


def parse_param_args(items: list[str]) -> dict[str, str]:
    """``["k=v", ...]`` (``--param KEY=VALUE``, repeatable) -> {k: v}, values still text.

    Raises:
        StrategyError: An item without ``=``, an empty key, or a key given twice.
    """
    out: dict[str, str] = {}
    for item in items:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise StrategyError(f"--param {item!r}: expected KEY=VALUE")
        if key in out:
            raise StrategyError(f"--param {key} given twice")
        out[key] = value.strip()
    return out


_SRC, _PAYLOAD = itemgetter(0), itemgetter(1)

#: At most this many fresh marks are decoded in Python by :func:`_small_marks` (more: one numpy step).
_FEW_MARKS = 32


def _small_marks(msgs: list[tuple[int, bytes]], width: int, height: int
                 ) -> tuple[list[int], list[int], list[int]] | None:
    """The x, y and walls (-1: none) of ``[x, y]`` and ``[x, y, walls]`` marks of one-byte ints ``0..127``
    inside a ``width x height`` map, walls ``0..15``, read from the bytes; None for anything else (or
    more than ``_FEW_MARKS``): the caller's general path decides."""
    if len(msgs) > _FEW_MARKS:
        return None
    xs: list[int] = []
    ys: list[int] = []
    walls: list[int] = []
    for _, p in msgs:
        if type(p) is not bytes:
            return None
        n = len(p)
        if n == 4 and p[0] == 0x93:
            x, y, w = p[1], p[2], p[3]
            if w > 15:
                return None
        elif n == 3 and p[0] == 0x92:
            x, y, w = p[1], p[2], -1
        else:
            return None
        if not (x < width and y < height and x < 0x80 and y < 0x80):  # 0x80..: not a positive fixint
            return None
        xs.append(x)
        ys.append(y)
        walls.append(w)
    return xs, ys, walls


#: The bytes that are a one-byte msgpack int (a positive or a negative fixint: -32..127).
_FIXINTS = bytes(range(0x80)) + bytes(range(0xE0, 0x100))


def int_lists(msgs: list[tuple[int, bytes]], lengths: tuple[int, ...]) -> np.ndarray | None:
    """The msgpack lists of ints ``msgs`` carry, as a ``(k, L)`` int64 array; None unless every payload is a
    list of ``L`` ints (bools are not ints here, as in ``type(v) is int``), one ``L`` of ``lengths`` for all.

    Payloads of small ints only (msgpack's fixints, -32..127: cells and walls of mazes up to 128 x 128) are
    read straight from the bytes, in one step; anything else is decoded one by one and checked.
    """
    if not msgs:
        return np.zeros((0, lengths[0]), dtype=np.int64)
    payloads = [p for _, p in msgs]
    sizes = set(map(len, payloads))
    if (len(sizes) == 1 and (size := sizes.pop()) - 1 in lengths and size <= 16
            and set(map(type, payloads)) == {bytes}):
        joined = b"".join(payloads)
        # Every payload a fixarray of L items (0x90 | L), and nothing else in them but one-byte ints: deleting
        # the fixints leaves exactly the headers.
        header = bytes((0x90 | (size - 1),))
        k = len(payloads)
        if joined[::size] == header * k and len(joined.translate(None, _FIXINTS)) == k:
            return np.frombuffer(joined, dtype=np.int8).reshape(-1, size)[:, 1:].astype(np.int64)
    try:
        lists = [msgpack.unpackb(p, raw=False) for p in payloads]
    except Exception:
        return None
    if set(map(type, lists)) != {list}:
        return None
    sizes = set(map(len, lists))
    if len(sizes) != 1 or sizes.pop() not in lengths:
        return None
    if set(map(type, chain.from_iterable(lists))) != {int}:
        return None
    try:
        return np.array(lists, dtype=np.int64)
    except OverflowError:
        return None
