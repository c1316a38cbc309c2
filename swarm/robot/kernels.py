"""Optional compiled kernels for the learners' per-tick planning: the value sweeps and the goal distances.

commrl's 12 and memory-greedy's 24 value sweeps a tick, and commrl's multi-source search for its reward's
distance field, are loops over every known cell that numpy runs as a dozen calls a sweep (each ~1-3 us at
this size) and Python as an interpreted FIFO. Here they are a few lines of C, built once per machine with
the system C compiler (``cc``) into a shared library in a cache directory and loaded with ctypes: no new
dependency, about 1 MB of RSS per process (numba cost 36-99 MB, docs/performance.md), and a start-up of a
``dlopen`` once the library is built (the first process builds it in ~0.3 s under a file lock; the others
wait for it and load it).

Every kernel has a pure fallback that gives the same bits: the numpy sweep (``commrl.sweep_numpy``) and the
Python / csgraph searches (``swarm.robot.search``). The fallback runs when no compiler is found, the build
fails, ``MAZESWARM_KERNELS=0`` is set, or a kernel declines its input (see :func:`sweep`); the tests compare
both on the same inputs.

Why the bits are the same:

* **Sweeps.** Per legal pair ``k`` the kernel computes ``stay * Q + alpha * (R + gamma * V[next])`` with the
  same IEEE double operations as numpy's elementwise calls (built with ``-ffp-contract=off`` and without
  fast-math, so nothing is fused or reassociated), all of ``V`` before any ``Q`` is written, as numpy's
  whole-array steps do. ``V`` is a max, which selects, never rounds; the only way two max implementations
  can differ is the sign of a zero (or which NaN) when the operands tie. A tie's zero sign only reaches the
  result through ``R + gamma * V``, where it changes nothing unless ``R`` is -0.0 itself; so the kernel
  declines (and numpy runs) when any ``R`` is -0.0 or any input is not finite.
* **Distances.** A breadth-first distance is unique: any correct search gives the same integers.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import subprocess
import sys
import tempfile
import weakref
from pathlib import Path

import numpy as np

from swarm.robot import kernels_ball_c, kernels_search_c, search
from swarm.robot.knowledge import KnownMap

_LEARNERS_SOURCE = r"""
#include <stdint.h>
#include <math.h>

/* numpy's maximum for doubles: NaN propagates; on a tie, the first operand. */
static inline double npmax(double a, double b) { return (a >= b || a != a) ? a : b; }

/* `sweeps` synchronous sweeps of Eq. 1 over the legal pairs of the action-major table Qa (4 x n):
   Qa[li[k]] = stay * Qa[li[k]] + alpha * (R[k] + gamma * V[nxt[k]]), V = max over the four actions,
   V[n] = 0.
   Returns 1 without changing anything if an input is not finite or an R is -0.0 (see kernels.py). */
int q_sweep(double *Qa, int64_t n, const int64_t *li, const int64_t *nxt, const double *R, int64_t k,
            double alpha, double gamma, double stay, int64_t sweeps, double *V)
{
    for (int64_t j = 0; j < k; j++) {
        double r = R[j];
        if (!isfinite(r) || (r == 0.0 && signbit(r))) return 1;
        if (li[j] < 0 || li[j] >= 4 * n || nxt[j] < 0 || nxt[j] > n) return 1;
    }
    for (int64_t c = 0; c < 4 * n; c++)
        if (!isfinite(Qa[c])) return 1;
    const double *q0 = Qa, *q1 = Qa + n, *q2 = Qa + 2 * n, *q3 = Qa + 3 * n;
    V[n] = 0.0;
    for (int64_t s = 0; s < sweeps; s++) {
        for (int64_t c = 0; c < n; c++)
            V[c] = npmax(npmax(q0[c], q1[c]), npmax(q2[c], q3[c]));
        for (int64_t j = 0; j < k; j++) {
            double add = alpha * (R[j] + gamma * V[nxt[j]]);
            Qa[li[j]] = stay * Qa[li[j]] + add;
        }
    }
    return 0;
}

/* The FIFO of search.bfs_to_sources_reference from the `tail` sources already in queue (with distance 0):
   a cell p gets d + 1 when it is sensed and no known wall of p faces the cell c it moves into. */
#define STEP(cond, nb, facing) \
    if (cond) { p = (nb); if (dist[p] < 0 && sensed[p] && !(walls[p] & (facing))) { dist[p] = d; \
                                                                                 queue[tail++] = p; } }
static void bfs_from(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t n, int64_t *dist,
                     int64_t *queue, int64_t tail)
{
    int64_t head = 0, last_row = n - width;
    while (head < tail) {
        int64_t c = queue[head++], d = dist[c] + 1, x = c % width, p;
        STEP(c >= width, c - width, 4)    /* p north of c moves south into c */
        STEP(x < width - 1, c + 1, 8)     /* p east of c moves west */
        STEP(c < last_row, c + width, 1)  /* p south of c moves north */
        STEP(x > 0, c - 1, 2)             /* p west of c moves east */
    }
}

/* Multi-source BFS on the reversed known-open edges (search.bfs_to_sources_reference): dist[c] = moves
   from c to the nearest source, -1 if none is reachable. queue needs n entries. Returns 1 on a source out
   of range (nothing useful written). */
int to_sources(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t height,
               const int64_t *src, int64_t k, int64_t *dist, int64_t *queue)
{
    int64_t n = width * height, tail = 0;
    for (int64_t c = 0; c < n; c++) dist[c] = -1;
    for (int64_t j = 0; j < k; j++) {
        int64_t s = src[j];
        if (s < 0 || s >= n) return 1;
        if (dist[s] < 0) { dist[s] = 0; queue[tail++] = s; }
    }
    bfs_from(walls, sensed, width, n, dist, queue, tail);
    return 0;
}

/* commrl's reward of every legal pair (CommRL.decide, the same operations in the same order): inv = 1/(d+1)
   of the goal distance (0 where none), then alpha_r (inv' - inv) + beta_r (1 - inv') - revisit visited'
   - repel' of the cell entered ('). inv: n doubles of scratch. */
void commrl_rewards(const double *dist, int64_t n, const int64_t *nl, const int64_t *src,
                    const uint8_t *visited, const double *repel, int64_t k, double alpha_r, double beta_r,
                    double revisit, double *inv, double *R)
{
    for (int64_t c = 0; c < n; c++)
        inv[c] = dist[c] >= 0 ? 1.0 / npmax(dist[c] + 1.0, 1.0) : 0.0;
    for (int64_t j = 0; j < k; j++) {
        int64_t e = nl[j];
        double in = inv[e], r = alpha_r * (in - inv[src[j]]) + beta_r * (1.0 - in);
        r = r - revisit * (double)(visited[e] != 0);
        R[j] = r - repel[e];
    }
}

/* commrl's repelling field: out (n + 1 doubles, the last one the bin of cells off the map) = the sum, in
   order, of each centre's row of the stencil table (m cells) with its costs: val for the first kn centres,
   wval for the others; the same additions in the same order as numpy's bincount over the same lists. */
void stamp(const int64_t *table, int64_t m, const int64_t *centres, int64_t kn, int64_t ka,
           const double *val, const double *wval, double *out, int64_t n1)
{
    for (int64_t c = 0; c < n1; c++) out[c] = 0.0;
    for (int64_t i = 0; i < kn + ka; i++) {
        const double *v = i < kn ? val : wval;
        const int64_t *row = table + centres[i] * m;
        for (int64_t j = 0; j < m; j++) out[row[j]] += v[j];
    }
}

/* Goal distances from the frontier (CommRL._goal_distances): the sources are the cells the legal pairs lead
   to (nl) that are not visited and, with mine (else NULL), in the own sub-maze; then to_sources' search.
   Returns 1 on an index off the map. */
int frontier_distances(const uint8_t *walls, const uint8_t *sensed, const uint8_t *visited,
                       const uint8_t *mine, const int64_t *nl, int64_t k, int64_t width, int64_t height,
                       int64_t *dist, int64_t *queue)
{
    int64_t n = width * height, tail = 0;
    for (int64_t c = 0; c < n; c++) dist[c] = -1;
    for (int64_t j = 0; j < k; j++) {
        int64_t c = nl[j];
        if (c < 0 || c >= n) return 1;
        if (!visited[c] && (!mine || mine[c]) && dist[c] < 0) { dist[c] = 0; queue[tail++] = c; }
    }
    bfs_from(walls, sensed, width, n, dist, queue, tail);
    return 0;
}

/* commrl's model refresh (CommRL._refresh_model): the cells newly sensed, or known with changed walls, get
   their legal actions from their walls and the border (a blocked action -1e9 in Qa, an open one that was
   blocked 0); then, if any cell was new, every legal pair's flat index, cell and next cell, in order, into
   li, src, nxt (4 n entries each). Returns the number of pairs, or -1 if no cell was new. */
int64_t commrl_refresh(const uint8_t *sensed, const uint8_t *walls, uint8_t *known, uint8_t *seen_walls,
                       const uint8_t *inside, uint8_t *legal, double *Qa, const int64_t *nxt_a, int64_t n,
                       int64_t *li, int64_t *src, int64_t *nxt)
{
    static const int bits[4] = {1, 2, 4, 8};
    int64_t changed = 0;
    for (int64_t c = 0; c < n; c++) {
        if (!((sensed[c] && !known[c]) || (known[c] && walls[c] != seen_walls[c]))) continue;
        changed++;
        seen_walls[c] = walls[c];
        for (int a = 0; a < 4; a++) {
            int open = !(walls[c] & bits[a]) && inside[4 * c + a];
            legal[a * n + c] = (uint8_t)open;
            double *q = Qa + a * n + c;
            *q = open ? (*q <= -1e9 ? 0.0 : *q) : -1e9;
        }
        known[c] = 1;
    }
    if (!changed) return -1;
    int64_t k = 0;
    for (int64_t i = 0; i < 4 * n; i++)
        if (legal[i]) { li[k] = i; src[k] = i % n; nxt[k] = nxt_a[i]; k++; }
    return k;
}

/* An IEEE half as a double (exact). */
static double half(const uint8_t *p)
{
    unsigned h = p[0] | (p[1] << 8), e = (h >> 10) & 31, m = h & 1023;
    double v = e == 0 ? ldexp((double)m, -24)
             : e == 31 ? (m ? NAN : INFINITY)
             : ldexp((double)(m | 1024), (int)e - 25);
    return (h & 0x8000) ? -v : v;
}

/* commrl's records (msgpack bin 8: 0xc4, size, then x, y uint16, mark uint8, 4 halves), `stride` bytes
   apart: checked as CommRL.receive_packed checks them, then decoded. Returns 1 (nothing useful written) if
   any record is malformed, or (unique) two records give one cell. inside: n x 4, seen: n bytes of zeros
   (left zeroed). marks: k x 3 (x, y, walls or -1), q: k x 4, wall: k x 4, cell: k; ahead/nx/ny: the
   sender's next cell when its Q maximum is unique. */
int commrl_decode(const uint8_t *raw, int64_t k, int64_t stride, int64_t size, int64_t width,
                  int64_t height, const uint8_t *inside, int64_t unique, uint8_t *seen, int64_t *marks,
                  double *q, uint8_t *wall, int64_t *cell, uint8_t *ahead, int64_t *nx, int64_t *ny)
{
    static const int bits[4] = {1, 2, 4, 8}, dx[4] = {0, 1, 0, -1}, dy[4] = {-1, 0, 1, 0};
    int bad = 0;
    for (int64_t i = 0; i < k && !bad; i++) {
        const uint8_t *r = raw + i * stride;
        if (r[0] != 0xC4 || r[1] != size) { bad = 1; break; }
        int64_t x = r[2] | (r[3] << 8), y = r[4] | (r[5] << 8), mark = r[6];
        if ((mark != 1 && mark != 2) || x >= width || y >= height) { bad = 1; break; }
        int64_t c = y * width + x, walls = 0;
        double best = -INFINITY;
        for (int a = 0; a < 4; a++) {
            double v = half(r + 7 + 2 * a);
            if (!(v < INFINITY)) { bad = 1; break; }
            int w = v == -INFINITY, in = inside[4 * c + a] != 0;
            if ((w && in && mark != 1) || (!w && !in)) { bad = 1; break; }
            q[4 * i + a] = v;
            wall[4 * i + a] = (uint8_t)w;
            if (w) walls += bits[a];
            if (a == 0 || v > best) best = v;
        }
        if (bad) break;
        int count = 0, first = -1;
        for (int a = 0; a < 4; a++)
            if (q[4 * i + a] == best) { count++; if (first < 0) first = a; }
        ahead[i] = best != -INFINITY && count == 1;
        nx[i] = x + dx[first];
        ny[i] = y + dy[first];
        marks[3 * i] = x;
        marks[3 * i + 1] = y;
        marks[3 * i + 2] = mark == 1 ? walls : -1;
        cell[i] = c;
    }
    if (!bad && unique) {
        for (int64_t i = 0; i < k; i++) {
            if (seen[cell[i]]) { bad = 1; break; }
            seen[cell[i]] = 1;
        }
        for (int64_t i = 0; i < k; i++) seen[cell[i]] = 0;
    }
    return bad;
}

/* commrl's merge of received Q-vectors into the action-major table Qa (4 x n): where the record gives no
   wall and the robot does not know the action blocked, its own sub-maze averages (0.5 * (own + received)),
   elsewhere the received value replaces it. Cells are distinct. */
void commrl_merge_q(double *Qa, int64_t n, const int64_t *cell, const double *q, const uint8_t *wall,
                    const uint8_t *known, const uint8_t *legal, const uint8_t *mine, int64_t k)
{
    for (int64_t i = 0; i < k; i++) {
        int64_t c = cell[i];
        for (int a = 0; a < 4; a++) {
            if (wall[4 * i + a] || (known[c] && !legal[a * n + c])) continue;
            double cur = Qa[a * n + c], v = q[4 * i + a];
            Qa[a * n + c] = mine[c] ? 0.5 * (cur + v) : v;
        }
    }
}
"""

#: Every kernel's source, built into one library: the learners' and the searches'.
_SOURCE = _LEARNERS_SOURCE + kernels_search_c.SOURCE + kernels_ball_c.SOURCE

#: commrl's and memory-greedy's Q of a blocked action (the refresh kernel writes it).
BIG = 1e9

_FLAGS = ["-O3", "-std=c99", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math"]

_lib: ctypes.CDLL | None = None
_tried = False
#: Why the kernels are off (None while they are on or not tried yet).
reason: str | None = None
#: How ``reason`` starts when a compiler was found and rejected the source.
BUILD_FAILED = "the compiled kernels failed to build"


def _cache_dir() -> Path:
    env = os.environ.get("MAZESWARM_KERNEL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache" if Path.home().is_dir() else None)
    if base:
        return Path(base) / "mazeswarm"
    return Path(tempfile.gettempdir()) / f"mazeswarm-{os.getuid()}"


def _private(folder: Path) -> bool:
    """Whether only this user can write the folder: a library loaded from it runs as this process, so a
    folder another user can write (a shared /tmp) would let them plant code."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = folder.stat()
    return st.st_uid == os.getuid() and not st.st_mode & 0o022


def _build(target: Path) -> None:
    """Compile the source into ``target`` (atomically: a half-written library is never loaded)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    src = target.with_suffix(f".{os.getpid()}.c")
    tmp = target.with_suffix(f".{os.getpid()}.tmp")
    try:
        src.write_text(_SOURCE)
        cc = os.environ.get("CC", "cc")
        subprocess.run([cc, *_FLAGS, "-o", str(tmp), str(src), "-lm"], check=True, timeout=120,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        os.replace(tmp, target)
    finally:
        for f in (src, tmp):
            f.unlink(missing_ok=True)


def load() -> ctypes.CDLL | None:
    """The compiled kernels (built on first use), or None when they are off (``reason`` says why)."""
    global _lib, _tried, reason
    if _tried:
        return _lib
    _tried = True
    if os.environ.get("MAZESWARM_KERNELS", "1") == "0":
        reason = "MAZESWARM_KERNELS=0"
        return None
    key = hashlib.sha256((_SOURCE + " ".join(_FLAGS) + sys.platform).encode()).hexdigest()[:16]
    target = _cache_dir() / f"kernels-{key}.so"
    try:
        if not _private(target.parent):
            reason = f"no compiled kernels (their cache {target.parent} is writable by other users)"
            return None
        if not target.exists():
            with open(target.with_suffix(".lock"), "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # bounded: the holder's compiler has a timeout
                if not target.exists():
                    _build(target)
        lib = ctypes.CDLL(str(target))
    except subprocess.CalledProcessError as e:
        # A compiler that rejects the source is a bug here, not a machine without one: say so (stderr),
        # the learners go on with their fallback (same bits), and the tests fail on it (tests/test_kernels).
        first = (e.stderr or b"").decode(errors="replace").strip().splitlines()[:1]
        reason = f"{BUILD_FAILED}: {' '.join(e.cmd[:1])} exited {e.returncode}: {first[0] if first else ''}"
        print(f"mazeswarm: {reason}; commrl and memory-greedy run their numpy fallback", file=sys.stderr)
        return None
    except (OSError, subprocess.SubprocessError) as e:
        reason = f"no compiled kernels ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
        return None
    p, i64, dbl = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
    lib.q_sweep.argtypes = [p, i64, p, p, p, i64, dbl, dbl, dbl, i64, p]
    lib.q_sweep.restype = ctypes.c_int
    lib.to_sources.argtypes = [p, p, i64, i64, p, i64, p, p]
    lib.to_sources.restype = ctypes.c_int
    lib.commrl_decode.argtypes = [p, i64, i64, i64, i64, i64, p, i64, p, p, p, p, p, p, p, p]
    lib.commrl_decode.restype = ctypes.c_int
    lib.commrl_merge_q.argtypes = [p, i64, p, p, p, p, p, p, i64]
    lib.commrl_merge_q.restype = None
    lib.commrl_rewards.argtypes = [p, i64, p, p, p, p, i64, dbl, dbl, dbl, p, p]
    lib.commrl_rewards.restype = None
    lib.stamp.argtypes = [p, i64, p, i64, i64, p, p, p, i64]
    lib.stamp.restype = None
    lib.frontier_distances.argtypes = [p, p, p, p, p, i64, i64, i64, p, p]
    lib.frontier_distances.restype = ctypes.c_int
    lib.commrl_refresh.argtypes = [p, p, p, p, p, p, p, p, i64, p, p, p]
    lib.commrl_refresh.restype = i64
    kernels_search_c.declare(lib)
    kernels_ball_c.declare(lib)
    _lib = lib
    return lib


def set_enabled(on: bool) -> None:
    """Switch the kernels on (loading them if needed) or off in this process (tests compare both paths)."""
    global _lib, _tried, reason
    if on:
        _lib, _tried, reason = None, False, None
        load()
    else:
        _lib, _tried, reason = None, True, "switched off"


def _ptr(a: np.ndarray) -> int:
    """The address of an array made for this call."""
    return a.__array_interface__["data"][0]


#: id -> (weak reference, address) of the arrays a strategy keeps for its life (its table, its map's arrays):
#: each keeps its address, so it is taken once (a simulator's robots each have their own). An entry goes when
#: its array does, before its id can be reused.
_held: dict[int, tuple[weakref.ref, int]] = {}


def _addr(a: np.ndarray) -> int:
    key = id(a)
    got = _held.get(key)
    if got is not None and got[0]() is a:
        return got[1]
    address = a.__array_interface__["data"][0]
    _held[key] = (weakref.ref(a, lambda _, key=key: _held.pop(key, None)), address)
    return address


_queues: dict[int, np.ndarray] = {}  # per map size: the search's FIFO
_scratch: dict[int, np.ndarray] = {}  # per map size: the sweeps' V
_seen: dict[int, np.ndarray] = {}  # per map size: zeros, the duplicate-cell check's marks
_inv: dict[int, np.ndarray] = {}  # per map size: commrl_rewards' scratch
_decoded: dict[int, tuple] = {}  # per batch size: commrl_decode's output buffers and their addresses


def sweep(Qa: np.ndarray, nxt: np.ndarray, li: np.ndarray, R: np.ndarray, alpha: float, gamma: float,
          stay: float, sweeps: int) -> bool:
    """The value sweeps of ``commrl.sweep`` in C, in place on ``Qa`` (``nxt``: the cell each pair leads to,
    ``n`` for a terminal one). False (nothing changed) when the kernels are off or decline the input; then
    the caller runs numpy."""
    lib = _lib if _tried else load()
    if lib is None:
        return False
    n = Qa.shape[-1]
    V = _scratch.get(n)
    if V is None:
        V = _scratch[n] = np.empty(n + 1)
    for a, t in ((Qa, np.float64), (nxt, np.int64), (li, np.int64), (R, np.float64), (V, np.float64)):
        if a.dtype != t or not a.flags.c_contiguous:
            return False
    n = Qa.shape[1]
    if Qa.shape[0] != 4 or V.size != n + 1 or nxt.size != li.size or R.size != li.size:
        return False
    return lib.q_sweep(_addr(Qa), n, _addr(li), _addr(nxt), _ptr(R), li.size, alpha, gamma,
                       stay, sweeps, _addr(V)) == 0


def distances_to_sources(walls: np.ndarray, sensed: np.ndarray, width: int, height: int,
                         sources: np.ndarray) -> np.ndarray:
    """:func:`swarm.robot.search.distances_to_sources` (the same integers), in C when the kernels are on."""
    return _distances(walls, sensed, width, height, sources, None)


def map_distances(m: KnownMap, sources: np.ndarray) -> np.ndarray:
    """:func:`distances_to_sources` on a robot's map (whose arrays are passed to C without a look-up)."""
    return _distances(m.walls, m.sensed, m.width, m.height, sources, m)


def _distances(walls: np.ndarray, sensed: np.ndarray, width: int, height: int, sources: np.ndarray,
               m: KnownMap | None) -> np.ndarray:
    lib = _lib if _tried else load()
    n = width * height
    if (lib is None or walls.dtype != np.uint8 or sensed.dtype != np.bool_ or walls.size != n
            or sensed.size != n or not isinstance(sources, np.ndarray)):
        return search.distances_to_sources(walls.reshape(-1), sensed.reshape(-1), width, height, sources)
    if m is None or not (walls.flags.c_contiguous and sensed.flags.c_contiguous):
        walls, sensed = np.ascontiguousarray(walls), np.ascontiguousarray(sensed)
        w_ptr, s_ptr = _ptr(walls), _ptr(sensed)
    else:
        w_ptr, s_ptr = _addr(walls), _addr(sensed)
    src = sources if sources.dtype == np.int64 and sources.flags.c_contiguous else \
        np.ascontiguousarray(sources, dtype=np.int64)
    dist = np.empty(n, dtype=np.int64)
    queue = _queues.get(n)
    if queue is None:
        queue = _queues[n] = np.empty(n, dtype=np.int64)
    if lib.to_sources(w_ptr, s_ptr, width, height, _ptr(src), src.size, _ptr(dist),
                      _addr(queue)) != 0:
        return search.distances_to_sources(walls.reshape(-1), sensed.reshape(-1), width, height, sources)
    return dist


def commrl_decode(raw: np.ndarray, size: int, width: int, height: int, inside: np.ndarray, unique: bool):
    """commrl's records checked and decoded in C (``raw``: ``(k, size + 2)`` bytes, msgpack bin headers
    included): None when the kernels are off, False when a record is malformed (or, ``unique``, two give one
    cell), else ``(marks, q, wall, cell, ahead, nx, ny)`` as CommRL.receive_packed computes them, in buffers
    the next call of the same size overwrites."""
    lib = _lib if _tried else load()
    if lib is None:
        return None
    k, n = raw.shape[0], width * height
    if not raw.flags.c_contiguous or inside.shape != (n, 4) or inside.dtype != np.bool_ \
            or not inside.flags.c_contiguous:
        return None
    seen = _seen.get(n)
    if seen is None:
        seen = _seen[n] = np.zeros(n, dtype=np.uint8)
    # Output buffers reused per batch size (the caller reads them before the next batch): their addresses
    # are taken once.
    got = _decoded.get(k)
    if got is None:
        if len(_decoded) > 512:
            _decoded.clear()
        bufs = (np.empty((k, 3), dtype=np.int64), np.empty((k, 4)), np.empty((k, 4), dtype=np.bool_),
                np.empty(k, dtype=np.int64), np.empty(k, dtype=np.bool_), np.empty(k, dtype=np.int64),
                np.empty(k, dtype=np.int64))
        got = _decoded[k] = (bufs, [_ptr(b) for b in bufs])
    bufs, ptrs = got
    if lib.commrl_decode(_ptr(raw), k, raw.shape[1], size, width, height, _addr(inside), int(unique),
                         _addr(seen), *ptrs) != 0:
        return False
    return bufs


def commrl_merge_q(Qa: np.ndarray, cell: np.ndarray, q: np.ndarray, wall: np.ndarray, known: np.ndarray,
                   legal_a: np.ndarray, mine: np.ndarray) -> None:
    """The Q-vector merge of CommRL.receive_packed in C (the kernels must be on; cells distinct)."""
    n = Qa.shape[1]
    _lib.commrl_merge_q(_addr(Qa), n, _addr(cell), _addr(q), _addr(wall), _addr(known),
                        _addr(legal_a), _addr(mine), cell.size)


def commrl_rewards(dist: np.ndarray, nl: np.ndarray, src: np.ndarray, visited: np.ndarray, repel: np.ndarray,
                   alpha_r: float, beta_r: float, revisit: float) -> np.ndarray | None:
    """commrl's rewards of the legal pairs in C (see CommRL.decide for the numpy lines), or None when the
    kernels are off or an array is not as expected."""
    lib = _lib if _tried else load()
    n = dist.size
    if (lib is None or dist.dtype != np.float64 or visited.dtype != np.bool_ or repel.dtype != np.float64
            or nl.dtype != np.int64 or src.dtype != np.int64 or visited.size != n or repel.size != n
            or src.size != nl.size or not (dist.flags.c_contiguous and visited.flags.c_contiguous
                                           and repel.flags.c_contiguous and nl.flags.c_contiguous
                                           and src.flags.c_contiguous)):
        return None
    inv = _inv.get(n)
    if inv is None:
        inv = _inv[n] = np.empty(n)
    R = np.empty(nl.size)
    lib.commrl_rewards(_ptr(dist), n, _addr(nl), _addr(src), _ptr(visited), _ptr(repel), nl.size,
                       alpha_r, beta_r, revisit, _addr(inv), _ptr(R))
    return R


def stamp(table: np.ndarray, centres: list[int], kn: int, val: np.ndarray,
          wval: np.ndarray) -> np.ndarray | None:
    """commrl's repelling field in C: ``np.bincount(table[centres].ravel(), weights)[:n]`` with weights
    ``val`` per stencil for the first ``kn`` centres and ``wval`` for the rest (``table``: ``(n, m)``, off-map
    cells ``n``); None when the kernels are off."""
    lib = _lib if _tried else load()
    if lib is None or table.dtype != np.int64 or not table.flags.c_contiguous:
        return None
    n, m = table.shape
    cells = np.array(centres, dtype=np.int64)
    out = np.empty(n + 1)
    lib.stamp(_addr(table), m, _ptr(cells), kn, cells.size - kn, _addr(val), _addr(wval), _ptr(out),
              n + 1)
    return out[:n]


def frontier_distances(m: KnownMap, nl: np.ndarray, mine: np.ndarray | None) -> np.ndarray | None:
    """Distances to the unvisited cells among ``nl`` (and in ``mine``), as
    ``map_distances(m, np.flatnonzero(goals))`` gives them; None when the kernels are off."""
    lib = _lib if _tried else load()
    n = m.width * m.height
    if lib is None or nl.dtype != np.int64 or not nl.flags.c_contiguous or not m.walls.flags.c_contiguous \
            or not m.sensed.flags.c_contiguous or not m.visited.flags.c_contiguous:
        return None
    dist = np.empty(n, dtype=np.int64)
    queue = _queues.get(n)
    if queue is None:
        queue = _queues[n] = np.empty(n, dtype=np.int64)
    mp = 0 if mine is None else _addr(mine)
    if lib.frontier_distances(_addr(m.walls), _addr(m.sensed), _addr(m.visited),
                              mp, _addr(nl), nl.size, m.width, m.height, _ptr(dist),
                              _addr(queue)) != 0:
        return None
    return dist


def commrl_refresh(m: KnownMap, known: np.ndarray, seen_walls: np.ndarray, inside: np.ndarray,
                   legal_a: np.ndarray, Qa: np.ndarray, nxt_a: np.ndarray):
    """CommRL._refresh_model in C, in place: None when the kernels are off (nothing changed), False when no
    cell was new, else the new ``(li, src, nxt)``."""
    lib = _lib if _tried else load()
    n = m.width * m.height
    arrays = ((m.sensed, np.bool_, (m.height, m.width)), (m.walls, np.uint8, (m.height, m.width)),
              (known, np.bool_, (n,)), (seen_walls, np.uint8, (n,)), (inside, np.bool_, (n, 4)),
              (legal_a, np.bool_, (4, n)), (Qa, np.float64, (4, n)), (nxt_a, np.int64, (4 * n,)))
    if lib is None or not all(a.dtype == t and a.shape == shape and a.flags.c_contiguous
                              for a, t, shape in arrays):
        return None
    out = np.empty((3, 4 * n), dtype=np.int64)
    k = lib.commrl_refresh(_addr(m.sensed), _addr(m.walls), _addr(known), _addr(seen_walls), _addr(inside),
                           _addr(legal_a), _addr(Qa), _addr(nxt_a), n, _ptr(out), _ptr(out[1]), _ptr(out[2]))
    if k < 0:
        return False
    return out[0, :k], out[1, :k], out[2, :k]


search.attach_kernels(sys.modules[__name__])  # the searches run in this library (search cannot import it)
