"""One merge a tick: a tick's delivered messages read, checked and merged into a robot's map in one call of
the compiled kernels (their C source: ``swarm.robot.kernels``, "One merge a tick").

This module sits below the searches (``swarm.robot.strategy`` uses it; pyproject's layers), so it imports
neither :mod:`swarm.robot.kernels` nor the searches: :mod:`swarm.robot.kernels` hands it the loaded library
(:data:`lib`) when it loads, and takes it back when the kernels are switched off. Until then, and with the
kernels off, every function here answers None and the caller's pure path runs (the same bits:
``tests/test_merge_kernel.py``). The robot's agent loads the kernels when it starts.
"""

from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING

import msgpack
import numpy as np

if TYPE_CHECKING:
    from swarm.robot.knowledge import KnownMap

#: The compiled kernels' library, set by swarm.robot.kernels when it loads them (None: off or not loaded).
lib: ctypes.CDLL | None = None
#: Whether the merge kernels run (with the kernels on): experiments.bench_merge times both sides.
merge_on = True


def address(a: np.ndarray) -> int:
    """The address of an array's data (through the buffer protocol, a few times cheaper than
    ``__array_interface__``, which builds a dict; that for arrays the protocol does not lend writable, or
    empty ones)."""
    try:
        return _addressof(_char.from_buffer(a))
    except (TypeError, ValueError, BufferError):
        return a.__array_interface__["data"][0]


_char, _addressof = ctypes.c_char, ctypes.addressof

_merge_scratch: dict[int, tuple[int, int, int]] = {}  # per map size: mm_merge's isnew, neww, list (addresses)
_merge_arrays: list[np.ndarray] = []  # (keeps the scratch arrays above alive)
#: A batch of up to this many messages fits a context's buffers as first made (more: they grow).
_CAP = 64


def _scratch_for(n: int) -> tuple[int, int, int]:
    got = _merge_scratch.get(n)
    if got is None:
        arrays = (np.zeros(n, dtype=np.uint8), np.zeros(n, dtype=np.uint8), np.empty(n, dtype=np.int64))
        _merge_arrays.extend(arrays)
        got = _merge_scratch[n] = (address(arrays[0]), address(arrays[1]), address(arrays[2]))
    return got


def _map_ctx(m: KnownMap, k: int) -> tuple | None:
    """The map's context for the merge kernels (an int64 array of addresses and sizes, the C source's
    MAP_ARGS), with room for ``k`` messages: ``(walls, sensed, visited, context address, cap, context,
    buffer, context address as a c_void_p, own, its address as a c_void_p)``, made once per map and kept on
    it (a copy or a pickle of the map drops it, KnownMap.__getstate__); None if the map's arrays are not as
    the kernels expect."""
    got = m._kernel_ptrs
    if (got is not None and got[0] is m.walls and got[1] is m.sensed and got[2] is m.visited and k <= got[4]
            and got[8] is m.own):
        return got
    shape = (m.height, m.width)
    for a, t in ((m.walls, np.uint8), (m.sensed, np.bool_), (m.visited, np.bool_), (m.own, np.bool_)):
        if a.dtype != t or a.shape != shape or not a.flags.c_contiguous or not a.flags.writeable:
            return None
    cap = max(_CAP, k, 2 * got[4] if got is not None else 0)
    # out (7 cap: 6 rows of merge_msgs, and the sources of wire_merge), cell (cap), wl (cap)
    buf = np.empty(9 * cap, dtype=np.int64)
    b = address(buf)
    ctx = np.array([address(m.walls), address(m.sensed), address(m.visited), m.width, m.height,
                    *_scratch_for(m.width * m.height), b, b + 8 * 7 * cap, b + 8 * 8 * cap, cap],
                   dtype=np.int64)
    got = m._kernel_ptrs = (m.walls, m.sensed, m.visited, address(ctx), cap, ctx, buf,
                            ctypes.c_void_p(address(ctx)), m.own, ctypes.c_void_p(address(m.own)))
    return got


def observe_cell(m: KnownMap, x: int, y: int, walls: int) -> int | None:
    """``Strategy.observe``'s map part in C, in place on ``m`` (KnownMap.sense, then mark(own=True)): whether
    the cell was visited before, plus 2 x how much ``m.resensed`` must grow; None when the kernels are off,
    the map is not as they expect, or the cell or walls are out of range (the caller's steps decide)."""
    if (lib is None or type(x) is not int or type(y) is not int or type(walls) is not int
            or not (0 <= x < m.width and 0 <= y < m.height and 0 <= walls < 16)):
        return None  # (ctypes passes a Python int as a C int, unchecked: the range is checked here)
    ctx = _map_ctx(m, 0)
    if ctx is None:
        return None
    return lib.wire[3](x, y, walls, ctx[7], ctx[9])  # (kernels_wire_c.declare: no argument converted)


def merge_marks_xyw(m: KnownMap, marks: np.ndarray) -> bool | None:
    """``Strategy._merge_map`` in C, in place on ``m``: every mark (``(k, 3)`` int64: x, y, walls or -1) on
    the map and consistent, then merged (True); or nothing changed (False). None when the kernels are off or
    ``marks`` is not as expected (the caller runs numpy)."""
    if lib is None or not merge_on or marks.dtype != np.int64 or marks.ndim != 2 or marks.shape[1] != 3 \
            or not marks.flags.c_contiguous:
        return None
    ctx = _map_ctx(m, marks.shape[0])
    if ctx is None:
        return None
    return lib.merge_xyw(address(marks), marks.shape[0], ctx[3]) == 0


#: ``merge_messages``' kinds: ``[x, y(, walls)]`` marks, and intent messages
#: ``[x, y, (walls,) tx, ty, cost]``.
MARKS, INTENTS = 0, 1


def merge_messages(m: KnownMap, payloads: list, kind: int):
    """A tick's msgpack payloads read and merged into ``m`` in C, in one call: ``MARKS`` (what
    Strategy.receive does with each, in order, for ``[x, y]`` / ``[x, y, walls]``) or ``INTENTS`` (the map's
    part of swarm.robot.intent.receive). Returns the x and y of each message (``INTENTS``: then tx, ty,
    cost and 1 where a target is announced), as sequences of ints; or None, with nothing changed, when the
    kernels are off or the batch is not one the kernel vouches for (a payload that is not a list of one
    length of ints, a mark off the map, marks that contradict each other or the map, ...): the caller's
    general path then decides."""
    if lib is None or not merge_on:
        return None
    k = len(payloads)
    ctx = _map_ctx(m, k)
    if ctx is None:
        return None
    if not k:
        return [[] for _ in range(2 if kind == MARKS else 6)]
    try:
        lens = bytes(map(len, payloads))  # (a payload over 255 bytes is no mark: ValueError)
        buf = b"".join(payloads)
    except (TypeError, ValueError):
        return None
    done = lib.merge_msgs(buf, lens, k, kind, ctx[3])
    if done == 1:
        return None
    if done == 2 and kind == MARKS:  # x and y are the bytes after each header: read them there
        size = lens[0]
        return buf[1::size], buf[2::size]
    return ctx[6][:(2 if kind == MARKS else 6) * k].reshape(-1, k).tolist()


class Inbox:
    """A tick's delivered messages still packed in netem's deliveries blob (swarm.protocol: an array of
    ``[src, payload]`` entries), whose framing a compiled scan checked (swarm.robot.wire): ``k`` entries,
    their lowest and highest source (``lo``, ``hi``), how many came from ``me`` (``mine``), and how many
    payloads could be the wrapped form of swarm.robot.comm (``wrapped``).

    The built-ins' merges read the payloads where they lie (:func:`merge_inbox`); anything else sees
    :meth:`messages`, the list of ``(src, payload)`` tuples ``swarm.protocol.decode_deliveries`` gives for
    the same blob (the inbox also iterates, compares and indexes as that list)."""

    __slots__ = ("blob", "k", "lo", "hi", "mine", "wrapped", "me")

    def __init__(self, blob: bytes, k: int, lo: int, hi: int, mine: int, wrapped: int, me: int) -> None:
        self.blob, self.k, self.lo, self.hi = blob, k, lo, hi
        self.mine, self.wrapped, self.me = mine, wrapped, me

    def teammates_only(self, me: int, n: int) -> bool:
        """Whether every source is a teammate of robot ``me`` in a team of ``n`` (the usual tick)."""
        return not self.k or (self.me == me and not self.mine and self.lo >= 0 and self.hi < n)

    def messages(self) -> list[tuple[int, bytes]]:
        """The ``(src, payload)`` tuples, in order (a new list each call: the caller may change it)."""
        # The scan vouched for the framing (a fixarray of two, an int, a bin per entry): what
        # decode_deliveries checks holds, and msgpack gives the same tuples.
        return list(msgpack.unpackb(self.blob, use_list=False))

    def __len__(self) -> int:
        return self.k

    def __iter__(self):
        return iter(self.messages())

    def __getitem__(self, i):
        return self.messages()[i]

    def __eq__(self, other) -> bool:
        if isinstance(other, Inbox):
            other = other.messages()
        return self.messages() == other

    __hash__ = None  # (as a list's)

    def __repr__(self) -> str:
        return f"Inbox({self.messages()!r})"


def merge_inbox(m: KnownMap, inbox: Inbox, kind: int) -> tuple:
    """:func:`merge_messages` of an inbox's payloads read where they lie in its blob (one C call: no list of
    messages, no joined copy made in Python): ``(sources, [x, y(, tx, ty, cost, has)])``, sequences of ints,
    or None with nothing changed (kernels off, or a batch merge_messages would not vouch for)."""
    if lib is None or not merge_on:
        return None
    k = inbox.k
    ctx = _map_ctx(m, k)
    if ctx is None:
        return None
    blob = inbox.blob
    done = lib.wire[2](blob, len(blob), k, kind, ctx[7])  # (kernels_wire_c.declare: no argument converted)
    if done == 1:
        return None
    if done & 2:  # marks of one layout: sources, x and y are bytes of the blob at a stride
        stride, head = divmod(done >> 2, 8)
        return blob[head + 1::stride], [blob[head + 5::stride], blob[head + 6::stride]]
    rows = 2 if kind == MARKS else 6
    flat = ctx[6][:(rows + 1) * k].tolist()
    return flat[rows * k:], [flat[r * k:(r + 1) * k] for r in range(rows)]
