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
    buffer)``, made once per map and kept on it (a copy or a pickle of the map drops it,
    KnownMap.__getstate__); None if the map's arrays are not as the kernels expect."""
    got = m._kernel_ptrs
    if got is not None and got[0] is m.walls and got[1] is m.sensed and got[2] is m.visited and k <= got[4]:
        return got
    shape = (m.height, m.width)
    for a, t in ((m.walls, np.uint8), (m.sensed, np.bool_), (m.visited, np.bool_)):
        if a.dtype != t or a.shape != shape or not a.flags.c_contiguous or not a.flags.writeable:
            return None
    cap = max(_CAP, k, 2 * got[4] if got is not None else 0)
    buf = np.empty(8 * cap, dtype=np.int64)  # out (6 cap), cell (cap), wl (cap)
    b = address(buf)
    ctx = np.array([address(m.walls), address(m.sensed), address(m.visited), m.width, m.height,
                    *_scratch_for(m.width * m.height), b, b + 8 * 6 * cap, b + 8 * 7 * cap, cap],
                   dtype=np.int64)
    got = m._kernel_ptrs = (m.walls, m.sensed, m.visited, address(ctx), cap, ctx, buf)
    return got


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
