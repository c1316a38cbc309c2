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

#: Slots of a search's ``ctx`` array: map addresses, sizes, the FIFO's positions, the lists' addresses.
CTX = ("walls", "sensed", "visited", "width", "n", "src", "next", "queued", "found", "done", "dist", "first",
       "queue", "frontier")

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
"""


def declare(lib: ctypes.CDLL) -> None:
    """Set the argument and result types of this source's functions on the loaded library."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.ball_expand.argtypes = [p, i64, i64]
    lib.ball_expand.restype = None
    lib.ball_layer.argtypes = [p, i64, i64]
    lib.ball_layer.restype = i64
