"""Talking less: when a robot's broadcast goes out, and the repeated marks it carries (pure, no I/O).

Every built-in declares one family of parameters (``swarm.robot.strategy.COMM``), the same names everywhere:

* ``comm=every`` (the default): a broadcast every tick, exactly as without this module;
* ``comm=event``: the robot sends only on news a teammate may lack: a cell it has not announced before (its
  walls with it) and that no teammate announced before it entered it, or a change of its intent (the target it announces, :meth:`Strategy.comm_intent`), plus a
  heartbeat: a message at least every ``heartbeat`` ticks, so teammates keep its position;
* ``comm=voi``: a value-of-information gate (:class:`Gate`, :func:`expected_saving`): it sends when the
  expected ticks its unsent new cells save its teammates exceed ``price`` x the bytes of the message, and on the
  heartbeat;
* ``repeat=M`` (any mode): each message also carries the last M new cells the robot announced before it, so
  one lost message does not lose an explored mark (without it, a lost mark is never repaired and teammates
  chase a frontier that is not one). With ``voi`` a message also carries every new cell not sent yet.

The wire form of a message with repeated marks is ``[base, marks]``: the strategy's own message, then the
marks, either packed, a msgpack bin of 2 bytes per mark (big-endian ``(y * width + x) * 16 + walls``: marks
with walls on maps of up to 4096 cells), or a flat list of (x, y, walls) int triples (walls -1: not shared;
bigger maps). No strategy's own message is a list of two items whose second is a list or bytes, so the form is
unambiguous. Only a receiver that declares the family (``"comm"`` among its parameters) takes wrapped payloads
apart, so a plug-in without it keeps every message form of its own. :func:`split` takes such a payload apart; receivers merge the base as before and the repeated
marks after it (``Strategy.merge_repeats``).
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Mapping
from operator import itemgetter
from typing import Any

import msgpack

MODES = ("every", "event", "voi")
#: The most repeated marks one message carries (a radio payload is small: swarm.protocol.MAX_RADIO_PAYLOAD).
MAX_REPEATS = 32
#: Maps up to this many cells send packed marks (a flat index and the walls in 16 bits).
PACKED_CELLS = 4096


def expected_saving(cell: tuple[int, int], teammates: Mapping[int, tuple[int, int, int]]) -> float:
    """Expected ticks teammates save by learning that ``cell`` is explored.

    The estimate: teammate j, last heard d_j cells away (Manhattan), would otherwise pick the cell as a
    frontier target with probability 1 / (1 + d_j) (robots head for near frontiers), and then walk there and
    back for nothing, 2 d_j ticks; the saving is the sum over the teammates it has heard of
    2 d_j / (1 + d_j) (at most 2 ticks each). A teammate never heard counts as 1 tick. Crude on purpose: it
    needs only what the robot knows, and it is what the ``price`` trades against.
    """
    x, y = cell
    if not teammates:
        return 1.0
    total = 0.0
    for tx, ty, _ in teammates.values():
        d = abs(tx - x) + abs(ty - y)
        total += 2.0 * d / (1.0 + d)
    return total


class Gate:
    """One robot's sending side: decides each tick whether its broadcasts go out, and adds repeated marks.

    ``outgoing(t, mark, intent, out, teammates, known)``: ``mark`` is this tick's own cell ``(x, y, walls)``
    (walls -1 when the strategy shares none), ``intent`` what the strategy announces of its plans (any
    comparable value, None for none), ``out`` the strategy's messages, ``teammates`` where it last heard each
    (robot -> (x, y, tick)), ``known`` whether a teammate had announced the cell before this robot entered it
    (then the cell is not news: its explorer told the team, and with ``repeat`` repeats it). Returns the messages to send: ``out`` unchanged
    (``every`` without repeats), ``[]`` (nothing new, no heartbeat due), or ``out`` with each broadcast
    wrapped with its repeated marks.
    """

    def __init__(self, mode: str, heartbeat: int, repeat: int, price: float, broadcast: int,
                 width: int = 16, height: int = 16) -> None:
        if mode not in MODES:
            raise ValueError(f"comm mode {mode!r} is not one of {', '.join(MODES)}")
        self.mode, self.heartbeat, self.repeat, self.price = mode, heartbeat, repeat, price
        self.width, self._packable = width, width * height <= PACKED_CELLS
        self._broadcast = broadcast
        self.announced: set[tuple[int, int]] = set()  # cells that were news once (sent or pending)
        self._sent_new: deque[tuple[int, int, int]] = deque(maxlen=max(repeat, 1))  # last new cells sent
        self._pending: dict[tuple[int, int], tuple[int, int, int]] = {}  # new cells not sent yet, in order
        self._intent: Any = None
        self._last_sent: int | None = None

    def outgoing(self, t: int, mark: tuple[int, int, int], intent: Any, out: list[tuple[int, Any]],
                 teammates: Mapping[int, tuple[int, int, int]], known: bool = False) -> list[tuple[int, Any]]:
        cell = (mark[0], mark[1])
        news = cell not in self.announced and not known
        if cell not in self.announced:
            self.announced.add(cell)
            if news:
                self._pending[cell] = mark
        changed = intent != self._intent
        due = self._last_sent is None or t - self._last_sent >= self.heartbeat
        if self.mode == "every":
            send = True
        elif self.mode == "event":
            send = news or changed or due
        else:
            send = due or (bool(self._pending) and self._worth_it(out, cell, teammates))
        if not send or not out:
            return []
        sent = self._wrap(out, cell)
        self._last_sent, self._intent = t, intent
        for m in self._pending.values():
            self._sent_new.append(m)
        self._pending.clear()
        return sent

    def _repeats(self, own: tuple[int, int]) -> bytes | list[int]:
        """The marks a message carries (packed, or flat (x, y, walls) triples): the new cells not sent yet
        (other than its own cell, which the base message gives), then the last ``repeat`` new cells sent
        before."""
        cells: list[tuple[int, int, int]] = [m for c, m in self._pending.items() if c != own]
        if self.repeat:
            cells += [m for m in list(self._sent_new)[-self.repeat:] if (m[0], m[1]) != own]
        cells = cells[-MAX_REPEATS:]
        if self._packable and all(w >= 0 for _, _, w in cells):
            W = self.width
            return b"".join(((y * W + x) * 16 + w).to_bytes(2, "big") for x, y, w in cells)
        flat: list[int] = []
        for m in cells:
            flat += m
        return flat

    def _wrap(self, out: list[tuple[int, Any]], own: tuple[int, int]) -> list[tuple[int, Any]]:
        if self.mode == "every" and not self.repeat:
            return out
        flat = self._repeats(own)
        if not flat:
            return out
        return [(dst, [msg, flat]) if dst == self._broadcast else (dst, msg) for dst, msg in out]

    def _worth_it(self, out: list[tuple[int, Any]], own: tuple[int, int],
                  teammates: Mapping[int, tuple[int, int, int]]) -> bool:
        """voi: the expected saving of the unsent new cells against price x the bytes of the message."""
        saving = sum(expected_saving(c, teammates) for c in self._pending)
        size = sum(len(msgpack.packb(msg, use_bin_type=True)) for _, msg in self._wrap(out, own))
        return saving > self.price * size


def is_wrapped(msg: Any) -> bool:
    """Whether a decoded message is the ``[base, marks]`` form."""
    return type(msg) is list and len(msg) == 2 and type(msg[1]) in (list, bytes)


def split(msg: Any, width: int) -> tuple[Any, list[tuple[int, int, int]]]:
    """``[base, marks]`` -> (base, [(x, y, w), ...]), structure checked (coordinates are checked against the
    map by the receiver); ``width`` is the map's, for packed marks.

    Raises:
        ValueError: Not that form, or marks that are neither whole 2-byte marks nor int triples with walls
            -1..15, or more than MAX_REPEATS of them.
    """
    if not is_wrapped(msg):
        raise ValueError("not a [message, marks] form")
    base, flat = msg
    if type(flat) is bytes:
        if len(flat) % 2 or len(flat) > 2 * MAX_REPEATS:
            raise ValueError("packed marks must be up to 32 marks of 2 bytes")
        vals = [int.from_bytes(flat[i:i + 2], "big") for i in range(0, len(flat), 2)]
        return base, [((v >> 4) % width, (v >> 4) // width, v & 15) for v in vals]
    if len(flat) % 3 or len(flat) > 3 * MAX_REPEATS or any(type(v) is not int for v in flat):
        raise ValueError("repeated marks must be up to 32 (x, y, walls) int triples")
    reps = [(flat[i], flat[i + 1], flat[i + 2]) for i in range(0, len(flat), 3)]
    if any(not -1 <= w <= 15 for _, _, w in reps):
        raise ValueError("bad walls in a repeated mark")
    return base, reps


def maybe_wrapped(payload: bytes) -> bool:
    """A cheap look at the bytes: could this payload be the wrapped form? (A fixarray of two whose first item
    is not a one-byte int: the only lists of two the built-ins send are ``[x, y]`` of fixints.)"""
    return len(payload) > 2 and payload[0] == 0x92 and 0x80 <= payload[1] < 0xE0


_payload = itemgetter(1)
_first = itemgetter(slice(0, 1))  # a payload's first byte (none of an empty one)
_WRAPPED_START = re.compile(rb"\x92[\x80-\xdf]")


def unwrap_payloads(msgs: list[tuple[int, bytes]], width: int
                    ) -> tuple[list[tuple[int, bytes]], dict[int, list[tuple[int, int, int]]], int]:
    """A tick's ``(src, payload)`` messages with the wrapped ones taken apart: (the messages with each wrapped
    payload replaced by its base's exact bytes, {index in that list: repeated marks}, how many wrapped
    payloads were malformed and left out). Payloads that are not the wrapped form pass through unchanged;
    ``width`` is the receiver's map's (packed marks)."""
    try:  # a wrapped payload starts with 0x92 and a byte 0x80..0xDF: bytes without that pair hold none, and
        # so do payloads none of which starts with 0x92 (binary records may hold the pair inside)
        payloads = list(map(_payload, msgs))
        none = b"\x92" not in b"".join(map(_first, payloads)) \
            or _WRAPPED_START.search(b"".join(payloads)) is None
    except TypeError:  # a payload that is not bytes-like: the look below skips it
        none = False
    if none or not any(maybe_wrapped(p) for _, p in msgs if type(p) is bytes):
        return msgs, {}, 0
    kept: list[tuple[int, bytes]] = []
    reps: dict[int, list[tuple[int, int, int]]] = {}
    bad = 0
    for src, payload in msgs:
        if type(payload) is not bytes or not maybe_wrapped(payload):
            kept.append((src, payload))
            continue
        try:
            msg = msgpack.unpackb(payload, raw=False)
        except Exception:  # garbage bytes: left for the receiver's own path, which drops and counts them
            kept.append((src, payload))
            continue
        if not is_wrapped(msg):
            kept.append((src, payload))
            continue
        try:
            base, marks = split(msg, width)
        except ValueError:
            bad += 1
            continue
        # The base's bytes exactly as sent: a fixarray header (1 byte), then the base, then the marks.
        unpacker = msgpack.Unpacker(raw=False)
        unpacker.feed(payload[1:])
        unpacker.skip()
        end = 1 + unpacker.tell()
        reps[len(kept)] = marks
        kept.append((src, payload[1:end]))
        del base
    return kept, reps, bad
