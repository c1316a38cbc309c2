"""The C source of the grid searches' compiled kernels and their ctypes signatures.

:mod:`swarm.robot.kernels` builds this source into one library with the learners' kernels (one build, one
cache entry, one ``dlopen`` per process) and calls :func:`declare` on the loaded library. The searches keep
their pure-Python reference beside every kernel; the tests compare both.

Each kernel is its reference's loop written again in C, statement for statement: the same FIFO (a queue
array walked from its head while its tail grows), neighbours in the order N, E, S, W, the same tests in the
same order, the same early stops. Integers only, so the results are the reference's bits, tie orders
included. Every function checks the indices it is given (source, target, blocked cells, kept goal) and
returns a code that sends the caller to the reference instead (which then fails or wraps as Python does).
Wall bits: N 1, E 2, S 4, W 8; moves: NORTH 1, EAST 2, SOUTH 3, WEST 4 (swarm.grid). Names start with
``search_`` / ``SRCH_`` (the source is one translation unit with the others' kernels).
"""

from __future__ import annotations

import ctypes

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again).
SOURCE = r"""
/* ---- the grid searches (swarm.robot.search) ---- */

/* A neighbour reached from c by move mv: the plain FIFO's visit (bfs_flat_reference). */
#define SRCH_VISIT(cond, nbexpr, mv) \
    if (cond) { int64_t p = (nbexpr); if (dist[p] == -1) { dist[p] = d; first[p] = root ? (mv) : f; \
                if (parent) parent[p] = (int32_t)c; queue[tail++] = p; } }

/* search.bfs_flat_reference: dist (-1 unreached), first move (0 for src and unreached cells) and, when
   parent is not NULL, each cell's parent in the FIFO's tree (-1: src and unreached cells). The nb blocked
   cells are never entered (src is, even when blocked). queue: n entries. Returns 1 (nothing useful
   written) if src or a blocked cell is off the map. */
int search_bfs(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t height, int64_t src,
               const int64_t *blocked, int64_t nb, int64_t *dist, int64_t *first, int32_t *parent,
               int64_t *queue)
{
    int64_t n = width * height, last_row = n - width, head = 0, tail = 0;
    if (src < 0 || src >= n) return 1;
    for (int64_t j = 0; j < nb; j++)
        if (blocked[j] < 0 || blocked[j] >= n) return 1;
    for (int64_t c = 0; c < n; c++) { dist[c] = -1; first[c] = 0; }
    if (parent) for (int64_t c = 0; c < n; c++) parent[c] = -1;
    for (int64_t j = 0; j < nb; j++) dist[blocked[j]] = -2;  /* never entered */
    dist[src] = 0;
    queue[tail++] = src;
    while (head < tail) {
        int64_t c = queue[head++];
        if (!sensed[c]) continue;
        int w = walls[c], root = c == src;
        int64_t d = dist[c] + 1, f = first[c], x = c % width;
        SRCH_VISIT(!(w & 1) && c >= width, c - width, 1)
        SRCH_VISIT(!(w & 2) && x < width - 1, c + 1, 2)
        SRCH_VISIT(!(w & 4) && c < last_row, c + width, 3)
        SRCH_VISIT(!(w & 8) && x > 0, c - 1, 4)
    }
    for (int64_t j = 0; j < nb; j++)
        if (dist[blocked[j]] == -2) dist[blocked[j]] = -1;
    return 0;
}

/* search.nearest_unvisited: the same FIFO, with its early stops. Returns -2 on an index off the map (keep
   -1: none), -1 for no goal, else (goal * (n + 1) + distance) * 8 + first move. */
int64_t search_nearest(const uint8_t *walls, const uint8_t *sensed, const uint8_t *visited, int64_t width,
                       int64_t height, int64_t src, const int64_t *blocked, int64_t nb, int64_t keep,
                       int64_t *dist, int64_t *first, int64_t *queue)
{
    int64_t n = width * height, last_row = n - width, head = 0, tail = 0, found = -1, best = -1;
    int32_t *parent = 0;
    if (src < 0 || src >= n || keep < -1 || keep >= n) return -2;
    for (int64_t j = 0; j < nb; j++)
        if (blocked[j] < 0 || blocked[j] >= n) return -2;
    for (int64_t c = 0; c < n; c++) { dist[c] = -1; first[c] = 0; }
    for (int64_t j = 0; j < nb; j++) dist[blocked[j]] = -2;
    int want = keep >= 0 && keep != src && !visited[keep] && dist[keep] != -2;
    dist[src] = 0;
    queue[tail++] = src;
    while (head < tail) {
        int64_t c = queue[head++], d = dist[c] + 1;
        if (found >= 0 && d > found && !want) break;  /* the nearest layer is complete */
        if (!sensed[c]) continue;
        int w = walls[c], root = c == src;
        int64_t f = first[c], x = c % width, m0 = tail;
        SRCH_VISIT(!(w & 1) && c >= width, c - width, 1)
        SRCH_VISIT(!(w & 2) && x < width - 1, c + 1, 2)
        SRCH_VISIT(!(w & 4) && c < last_row, c + width, 3)
        SRCH_VISIT(!(w & 8) && x > 0, c - 1, 4)
        for (int64_t i = m0; i < tail; i++) {  /* the cells just reached, in the order N, E, S, W */
            int64_t p = queue[i];
            if (visited[p]) continue;
            if (want && p == keep) return (keep * (n + 1) + d) * 8 + first[p];
            if (found < 0) found = d;
            if (d == found && (best < 0 || p < best)) best = p;
        }
    }
    (void)parent;
    if (best >= 0) return (best * (n + 1) + found) * 8 + first[best];
    return -1;
}

#undef SRCH_VISIT

/* A cell p that moves into c (reversed edge): p sensed, no known wall of p facing c. */
#define SRCH_BACK(cond, pexpr, facing) \
    if (cond) { int64_t p = (pexpr); if (!mark[p] && sensed[p] && !(walls[p] & (facing))) { mark[p] = 1; \
                queue[tail++] = p; count += add[p]; } }

/* search.closer_count for depth > 0 (before, at: one byte per cell). mark: n zero bytes (left zeroed).
   Returns -1 if target is off the map. */
int64_t search_closer(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t height,
                      int64_t target, int64_t depth, const uint8_t *before, const uint8_t *at, int64_t limit,
                      uint8_t *mark, int64_t *queue)
{
    int64_t n = width * height, last_row = n - width, count, lo = 0, hi = 1, tail = 1, d = 0;
    if (target < 0 || target >= n) return -1;
    count = before[target];
    if (count >= limit) return count;
    mark[target] = 1;
    queue[0] = target;
    while (lo < hi && d < depth) {
        d++;
        const uint8_t *add = d < depth ? before : at;
        for (int64_t i = lo; i < hi; i++) {
            int64_t c = queue[i], x = c % width;
            SRCH_BACK(c >= width, c - width, 4)     /* p north of c moves south into c */
            SRCH_BACK(x < width - 1, c + 1, 8)      /* p east of c moves west */
            SRCH_BACK(c < last_row, c + width, 1)   /* p south of c moves north */
            SRCH_BACK(x > 0, c - 1, 2)              /* p west of c moves east */
        }
        if (count >= limit) break;
        lo = hi;
        hi = tail;
    }
    for (int64_t i = 0; i < tail; i++) mark[queue[i]] = 0;
    return count;
}
#undef SRCH_BACK

/* The build of search.GoalField: distances to goal over the reversed edges, whole layers, until src has
   one. dist: n entries. Returns the greatest distance stored (the field's limit), -1 if goal or src is off
   the map. */
int64_t search_goal_field(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t height,
                          int64_t goal, int64_t src, int64_t *dist, int64_t *queue)
{
    int64_t n = width * height, last_row = n - width, lo = 0, hi = 1, tail = 1, d = 0;
    if (goal < 0 || goal >= n || src < 0 || src >= n) return -1;
    for (int64_t c = 0; c < n; c++) dist[c] = -1;
    dist[goal] = 0;
    queue[0] = goal;
    while (lo < hi && dist[src] < 0) {
        d++;
        for (int64_t i = lo; i < hi; i++) {
            int64_t c = queue[i], x = c % width, p;
            if (c >= width) {
                p = c - width;
                if (dist[p] < 0 && sensed[p] && !(walls[p] & 4)) { dist[p] = d; queue[tail++] = p; }
            }
            if (x < width - 1) {
                p = c + 1;
                if (dist[p] < 0 && sensed[p] && !(walls[p] & 8)) { dist[p] = d; queue[tail++] = p; }
            }
            if (c < last_row) {
                p = c + width;
                if (dist[p] < 0 && sensed[p] && !(walls[p] & 1)) { dist[p] = d; queue[tail++] = p; }
            }
            if (x > 0) {
                p = c - 1;
                if (dist[p] < 0 && sensed[p] && !(walls[p] & 2)) { dist[p] = d; queue[tail++] = p; }
            }
        }
        lo = hi;
        hi = tail;
    }
    return d;
}
"""


def declare(lib: ctypes.CDLL) -> None:
    """Set the argument and result types of this source's functions on the loaded library."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.search_bfs.argtypes = [p, p, i64, i64, i64, p, i64, p, p, p, p]
    lib.search_bfs.restype = ctypes.c_int
    lib.search_nearest.argtypes = [p, p, p, i64, i64, i64, p, i64, i64, p, p, p]
    lib.search_nearest.restype = i64
    lib.search_closer.argtypes = [p, p, i64, i64, i64, i64, p, p, i64, p, p]
    lib.search_closer.restype = i64
    lib.search_goal_field.argtypes = [p, p, i64, i64, i64, i64, p, p]
    lib.search_goal_field.restype = i64
