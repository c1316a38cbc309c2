"""The C source of the frontier searches' compiled kernels (swarm.robot.frontier_ball) and their ctypes types.

:mod:`swarm.robot.kernels` builds this source into one library with the learners' kernels (one build, one
cache entry, one ``dlopen`` per process) and calls :func:`declare` on the loaded library. The searches keep
their pure-Python reference beside every kernel; the tests compare both.

A search's whole state lives in one int64 array, ``ctx`` (the layout is :data:`CTX`): the addresses of the
map's flat walls, sensed and explored flags and of the search's own lists, and the FIFO's positions. Each call
then passes one address and two numbers (a ctypes call costs about a microsecond per argument it converts).
"""

from __future__ import annotations

import ctypes

#: Slots of a search's ``ctx`` array: map addresses, sizes, the FIFO's positions, the lists' addresses, the
#: size of the first layer holding a frontier cell (``ball_first_layer``); 16 slots, then the lists.
CTX = ("walls", "sensed", "visited", "width", "n", "src", "next", "queued", "found", "done", "dist", "first",
       "queue", "frontier", "first_layer")

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again).
SOURCE = r"""
/* swarm.robot.frontier_ball.FrontierBall._expand on the search state ctx (kernels_ball_c.CTX): expand
   queued cells until `stop` (>= 0) is reached, or (`depth` >= 0) the next cell to expand lies at `depth` or
   beyond, or the queue is exhausted. The same FIFO, neighbours N, E, S, W, the same lists. */
#define BALL_STEP(cond, nbexpr, bit, mv) \
    if (!(w & (bit)) && (cond)) { int64_t nb = (nbexpr); if (dist[nb] == -1) { dist[nb] = d; \
        first[nb] = root ? (mv) : f; queue[qlen++] = nb; if (!visited[nb]) frontier[flen++] = nb; } }
void ball_expand(int64_t *ctx, int64_t stop, int64_t depth)
{
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[0], *sensed = (const uint8_t *)(intptr_t)ctx[1],
                  *visited = (const uint8_t *)(intptr_t)ctx[2];
    int64_t width = ctx[3], n = ctx[4], src = ctx[5], i = ctx[6], qlen = ctx[7], flen = ctx[8];
    int64_t *dist = (int64_t *)(intptr_t)ctx[10], *first = (int64_t *)(intptr_t)ctx[11],
            *queue = (int64_t *)(intptr_t)ctx[12], *frontier = (int64_t *)(intptr_t)ctx[13];
    int64_t last_row = n - width;
    while (i < qlen) {
        int64_t c = queue[i], d = dist[c] + 1;
        if (depth >= 0 && d > depth) break;
        i++;
        if (!sensed[c]) continue;
        int w = walls[c], root = c == src;
        int64_t f = first[c], x = c % width;
        BALL_STEP(c >= width, c - width, 1, 1)          /* N */
        BALL_STEP(x < width - 1, c + 1, 2, 2)           /* E */
        BALL_STEP(c < last_row, c + width, 4, 3)        /* S */
        BALL_STEP(x > 0, c - 1, 8, 4)                   /* W */
        if (stop >= 0 && dist[stop] != -1) break;
    }
    ctx[6] = i; ctx[7] = qlen; ctx[8] = flen; ctx[9] = i >= qlen;
}

/* A new search's state in ctx (kernels_ball_c.CTX: the map's five slots set; its lists follow it, n
   entries each): dist -1 but -2 for the k cells of blocked, 0 at src, first 0, the FIFO holding src. */
void ball_init(int64_t *ctx, int64_t src, const int64_t *blocked, int64_t k)
{
    int64_t n = ctx[4], *dist = ctx + 16, *first = ctx + 16 + n, *queue = ctx + 16 + 2 * n;
    for (int64_t c = 0; c < n; c++) { dist[c] = -1; first[c] = 0; }
    for (int64_t j = 0; j < k; j++)  /* never entered (a cell off the map cannot be: none is written) */
        if (blocked[j] >= 0 && blocked[j] < n) dist[blocked[j]] = -2;
    dist[src] = 0;
    queue[0] = src;
    int64_t base = (int64_t)(intptr_t)ctx;
    ctx[5] = src; ctx[6] = 0; ctx[7] = 1; ctx[8] = 0; ctx[9] = 0;
    ctx[10] = base + 8 * 16; ctx[11] = base + 8 * (16 + n); ctx[12] = base + 8 * (16 + 2 * n);
    ctx[13] = base + 8 * (16 + 3 * n);
}

/* Grow the search of ctx until every cell at a distance of at most d is reached, then the end of that
   layer's frontier cells from position pos of the frontier list (the cells from pos on at distance d). */
int64_t ball_layer(int64_t *ctx, int64_t d, int64_t pos)
{
    if (!ctx[9]) ball_expand(ctx, -1, d);
    const int64_t *dist = (const int64_t *)(intptr_t)ctx[10], *frontier = (const int64_t *)(intptr_t)ctx[13];
    int64_t end = pos, flen = ctx[8];
    while (end < flen && dist[frontier[end]] == d) end++;
    return end;
}

/* The first layer of ctx's search that holds a frontier cell, complete: its distance (ctx[14]: how many
   frontier cells it holds, the first ones of the list), or -1 when the search reaches none. What
   swarm.robot.frontier_ball's layers() gives up to its first non-empty layer. */
int64_t ball_first_layer(int64_t *ctx)
{
    for (int64_t d = 1;; d++) {
        int64_t end = ball_layer(ctx, d, 0);
        if (end > 0) { ctx[14] = end; return d; }
        if (ctx[9] && ctx[8] <= 0) return -1;  /* done, and no frontier cell: the layers end here */
    }
}

/* minpos-v1's rank-0 test: a breadth-first search forwards (the FIFO's edges: they leave sensed cells
   through no known wall) from the k cells of the teammates (ids[j] the id of the one at cells[j]): dist[c]
   = the least distance from any of them (-1: none reaches c), low[c] = the least id among those at that
   distance (a cell's value is final before it is expanded: the FIFO expands layer after layer). queue: n
   entries. Returns 1 (nothing useful written) on a cell out of range. */
int nearest_sources(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t height,
                    const int64_t *cells, const int64_t *ids, int64_t k, int64_t *dist, int64_t *low,
                    int64_t *queue)
{
    int64_t n = width * height, tail = 0, head = 0, last_row = n - width;
    for (int64_t c = 0; c < n; c++) dist[c] = -1;
    for (int64_t j = 0; j < k; j++) {
        int64_t s = cells[j];
        if (s < 0 || s >= n) return 1;
        if (dist[s] < 0) { dist[s] = 0; low[s] = ids[j]; queue[tail++] = s; }
        else if (ids[j] < low[s]) low[s] = ids[j];
    }
    while (head < tail) {
        int64_t c = queue[head++];
        if (!sensed[c]) continue;
        int64_t d = dist[c] + 1, x = c % width, l = low[c];
        int w = walls[c];
#define SRC_STEP(cond, nbexpr, bit) \
        if (!(w & (bit)) && (cond)) { int64_t nb = (nbexpr); \
            if (dist[nb] < 0) { dist[nb] = d; low[nb] = l; queue[tail++] = nb; } \
            else if (dist[nb] == d && l < low[nb]) low[nb] = l; }
        SRC_STEP(c >= width, c - width, 1)
        SRC_STEP(x < width - 1, c + 1, 2)
        SRC_STEP(c < last_row, c + width, 4)
        SRC_STEP(x > 0, c - 1, 8)
#undef SRC_STEP
    }
    return 0;
}

/* search.closer_count (the same count; once it reaches `limit`, some value of at least `limit`), with
   `queue` (n entries) holding its layers one after the other. */
static int64_t closer_c(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t n, int64_t target,
                        int64_t depth, const int64_t *before, const int64_t *at, int64_t limit, int64_t *seen,
                        int64_t stamp, int64_t *queue)
{
    if (depth <= 0) return depth == 0 ? at[target] : 0;
    int64_t count = before[target];
    if (count >= limit) return count;
    seen[target] = stamp;
    queue[0] = target;
    int64_t lo = 0, hi = 1, d = 0, last_row = n - width;
    while (lo < hi && d < depth) {
        d++;
        const int64_t *add = d < depth ? before : at;
        int64_t end = hi;
        for (int64_t i = lo; i < end; i++) {
            int64_t c = queue[i], x = c % width, p;
#define CLOSER_STEP(cond, pexpr, facing) \
            if (cond) { p = (pexpr); if (seen[p] != stamp && sensed[p] && !(walls[p] & (facing))) { \
                seen[p] = stamp; queue[hi++] = p; count += add[p]; } }
            CLOSER_STEP(c >= width, c - width, 4)    /* p north of c moves south into c */
            CLOSER_STEP(x < width - 1, c + 1, 8)     /* p east of c moves west */
            CLOSER_STEP(c < last_row, c + width, 1)  /* p south of c moves north */
            CLOSER_STEP(x > 0, c - 1, 2)             /* p west of c moves east */
#undef CLOSER_STEP
        }
        if (count >= limit) return count;
        lo = end;
    }
    return count;
}

/* minpos-v1's loop (MinPos.choose): the frontier cells fs[k] at the robot's distances ds[k], in the order
   (distance, flat index); each one's rank by closer_c, capped at the best rank so far (from `rank`); the
   first of the least rank wins, and the loop ends at a rank of at most `least` (none can be lower).
   seen, queue: n entries of scratch. Returns the cell (-1: none beat `rank`). */
int64_t minpos_pick(const uint8_t *walls, const uint8_t *sensed, int64_t width, int64_t height,
                    const int64_t *fs, const int64_t *ds, int64_t nf, const int64_t *before,
                    const int64_t *at, int64_t rank, int64_t least, int64_t *seen, int64_t *queue)
{
    int64_t n = width * height, best = -1;
    for (int64_t c = 0; c < n; c++) seen[c] = 0;
    for (int64_t k = 0; k < nf; k++) {
        int64_t r = closer_c(walls, sensed, width, n, fs[k], ds[k], before, at, rank, seen, k + 1, queue);
        if (r < rank) {
            rank = r;
            best = fs[k];
            if (r <= least) break;
        }
    }
    return best;
}
"""


def declare(lib: ctypes.CDLL) -> None:
    """Set the argument and result types of this source's functions on the loaded library."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.ball_init.argtypes = [p, i64, p, i64]
    lib.ball_init.restype = None
    lib.ball_expand.argtypes = [p, i64, i64]
    lib.ball_expand.restype = None
    lib.ball_layer.argtypes = [p, i64, i64]
    lib.ball_layer.restype = i64
    lib.ball_first_layer.argtypes = [p]
    lib.ball_first_layer.restype = i64
    lib.nearest_sources.argtypes = [p, p, i64, i64, p, p, i64, p, p, p]
    lib.nearest_sources.restype = ctypes.c_int
    lib.minpos_pick.argtypes = [p, p, i64, i64, p, p, i64, p, p, i64, i64, p, p]
    lib.minpos_pick.restype = i64
