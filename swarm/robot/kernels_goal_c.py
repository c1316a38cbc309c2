"""The C source of dfs-v3's decision (swarm.robot.strategies.dfs_v3) and its ctypes types.

:mod:`swarm.robot.kernels` appends this source to its one library and calls :func:`declare` on it. A robot's
whole dfs-v3 tick without a random step is one call: the settling of last tick's move, the forward move, the
cells it keeps out of, the backtracking search and the goal's progress. The state the Python code keeps in
attributes (``_move``, ``_blocked``, ``_refused``, ``_avoid``, ``_refused_until``, ``_goal``,
``_progress``) lives in one int64 array, ``ctx`` (the layout is :data:`CTX`, then :data:`LISTS`), so a call converts a handful of
integers. A random side step needs the strategy's numpy stream: the call then says so and Python takes it.

The backtracking is ``DFSv3._backtrack``'s: the kept goal's distance and first move from its field
(search.GoalField, here on the ctx: built by ``search_goal_field``, updated by the same relaxations) when it
can vouch for them, else ``search_nearest`` (swarm.robot.kernels_search_c, the same translation unit) with
the kept goal. Where a blocked cell may lie on a shortest path the Python field tries a detour of a few
cells first; so does this one (the same A*, the same budget). Integers only,
the same tests in the same order as the Python code: the same bits (tests/test_goal_kernels.py compares
single ticks from random states and whole episodes both ways). Names start with ``dfs3_`` / ``DFS3_``.
"""

from __future__ import annotations

import ctypes

#: Slots of the ``ctx`` array: the map's addresses and size, the parameters, last tick's move, the counters,
#: the kept goal and its progress, the lengths of the lists, the near teammates' cells (up to 4; 8 slots),
#: the searches' scratch, the goal field's goal (-1: none) and limit, the strategy's tick when it is not the
#: decision's.
CTX = ("walls", "sensed", "visited", "width", "height", "n", "skip_after", "escape_after", "avoid_ticks",
       "patience", "has_move", "move_src", "move_dst", "move_forward", "blocked", "refused", "goal", "best",
       "since", "n_avoid", "n_refused", "near0", "near1", "near2", "near3", "near4", "near5", "near6",
       "near7",
       "dist", "first", "queue", "field_goal", "field_limit", "tnow")
SLOT = {name: i for i, name in enumerate(CTX)}
#: Slots before the lists (CTX, rounded up).
HEAD = 40
#: The lists after the head, n int64 entries each: each cell's last tick avoided after a refusal (absent:
#: NONE), the cells of ``_refused_until`` in its order, the cells of ``_avoid`` in the order added, the
#: search's blocked cells, the goal field's distances, its newly sensed cells; then its heap (2 n + 8
#: entries); then n bytes each: the flags of the cells of ``_avoid``, and the field's snapshot of the map's
#: walls and sensed flags, the detour's bits and closed flags. The detour's distances (n int64 entries, -1
#: between calls) come between the heap and the bytes.
LISTS = ("until", "refused_list", "avoid_list", "blocked_list", "field_dist", "field_new")


def size(n: int) -> int:
    """int64 entries of the ctx of a map of n cells."""
    return HEAD + 9 * n + 8 + (5 * n + 7) // 8


def detour_g(n: int) -> slice:
    """Where the detour's distances lie in the ctx (they start at -1)."""
    return slice(HEAD + 8 * n + 8, HEAD + 9 * n + 8)
#: A cell's "until" when it is not in ``_refused_until``.
NONE = -(1 << 62)
#: Return codes of dfs3_decide besides a move: a random open move is due, or the input is not one it takes.
RANDOM, DECLINE = -1, -2

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again; string.h is
#: for memchr and memcpy, stdlib.h for llabs).
SOURCE = r"""
#include <string.h>
#include <stdlib.h>
/* ---- dfs-v3's decision (swarm.robot.strategies.dfs_v3, kernels_goal_c.CTX) ---- */
#define DFS3_NONE (-((int64_t)1 << 62))
#define DFS3_HEAD 40
enum { DFS3_WALLS, DFS3_SENSED, DFS3_VISITED, DFS3_WIDTH, DFS3_HEIGHT, DFS3_N, DFS3_SKIP, DFS3_ESCAPE,
       DFS3_AVOID_TICKS, DFS3_PATIENCE, DFS3_HAS_MOVE, DFS3_MOVE_SRC, DFS3_MOVE_DST, DFS3_MOVE_FWD,
       DFS3_BLOCKED, DFS3_REFUSED, DFS3_GOAL, DFS3_BEST, DFS3_SINCE, DFS3_N_AVOID, DFS3_N_REF, DFS3_NEAR,
       DFS3_DIST = DFS3_NEAR + 8, DFS3_FIRST, DFS3_QUEUE, DFS3_FIELD_GOAL, DFS3_FIELD_LIMIT, DFS3_TNOW };

static int64_t *dfs3_until(int64_t *ctx) { return ctx + DFS3_HEAD; }
static int64_t *dfs3_ref_list(int64_t *ctx) { return ctx + DFS3_HEAD + ctx[DFS3_N]; }
static int64_t *dfs3_avoid_list(int64_t *ctx) { return ctx + DFS3_HEAD + 2 * ctx[DFS3_N]; }
static int64_t *dfs3_blocked_list(int64_t *ctx) { return ctx + DFS3_HEAD + 3 * ctx[DFS3_N]; }
static int64_t *dfs3_fdist(int64_t *ctx) { return ctx + DFS3_HEAD + 4 * ctx[DFS3_N]; }
static int64_t *dfs3_new_list(int64_t *ctx) { return ctx + DFS3_HEAD + 5 * ctx[DFS3_N]; }
static int64_t *dfs3_heap(int64_t *ctx) { return ctx + DFS3_HEAD + 6 * ctx[DFS3_N]; }  /* 2 n + 8 */
static int64_t *dfs3_g(int64_t *ctx) { return ctx + DFS3_HEAD + 8 * ctx[DFS3_N] + 8; }  /* -1 between calls */
static uint8_t *dfs3_avoid_flag(int64_t *ctx) { return (uint8_t *)(ctx + DFS3_HEAD + 9 * ctx[DFS3_N] + 8); }
static uint8_t *dfs3_bits(int64_t *ctx) { return dfs3_avoid_flag(ctx) + 3 * ctx[DFS3_N]; }
static uint8_t *dfs3_closed(int64_t *ctx) { return dfs3_avoid_flag(ctx) + 4 * ctx[DFS3_N]; }
static uint8_t *dfs3_snap_walls(int64_t *ctx) { return dfs3_avoid_flag(ctx) + ctx[DFS3_N]; }
static uint8_t *dfs3_snap_sensed(int64_t *ctx) { return dfs3_avoid_flag(ctx) + 2 * ctx[DFS3_N]; }

/* DFS's _avoid.clear() */
static void dfs3_clear_avoid(int64_t *ctx)
{
    int64_t *list = dfs3_avoid_list(ctx), k = ctx[DFS3_N_AVOID];
    uint8_t *flag = dfs3_avoid_flag(ctx);
    for (int64_t i = 0; i < k; i++) flag[list[i]] = 0;
    ctx[DFS3_N_AVOID] = 0;
}

/* DFSv3._settle3 at flat cell `here`, tick `tnow` (the strategy's self.t). */
void dfs3_settle(int64_t *ctx, int64_t here, int64_t tnow)
{
    if (!ctx[DFS3_HAS_MOVE]) return;
    ctx[DFS3_HAS_MOVE] = 0;
    int64_t src = ctx[DFS3_MOVE_SRC], dst = ctx[DFS3_MOVE_DST];
    if (here == dst) {
        ctx[DFS3_BLOCKED] = 0;
        ctx[DFS3_REFUSED] = 0;
        dfs3_clear_avoid(ctx);
        return;
    }
    ctx[DFS3_BLOCKED]++;
    if (here == src) {
        int64_t *until = dfs3_until(ctx);
        if (until[dst] == DFS3_NONE) dfs3_ref_list(ctx)[ctx[DFS3_N_REF]++] = dst;  /* a new key: last */
        until[dst] = tnow + ctx[DFS3_AVOID_TICKS] - 1;
        if (ctx[DFS3_MOVE_FWD]) {
            ctx[DFS3_REFUSED]++;
            if (ctx[DFS3_REFUSED] >= ctx[DFS3_SKIP]) {
                uint8_t *flag = dfs3_avoid_flag(ctx);
                if (!flag[dst]) { flag[dst] = 1; dfs3_avoid_list(ctx)[ctx[DFS3_N_AVOID]++] = dst; }
            }
        }
    }
}

/* _go: remember a move (not STAY) from `src` to `dst` for the next tick's settling. */
static void dfs3_go(int64_t *ctx, int64_t src, int64_t dst, int64_t forward)
{
    ctx[DFS3_HAS_MOVE] = 1;
    ctx[DFS3_MOVE_SRC] = src;
    ctx[DFS3_MOVE_DST] = dst;
    ctx[DFS3_MOVE_FWD] = forward;
}

/* search.nearest_unvisited (the kernel, with its Python wrapper's shortcut when nothing is unexplored). */
static int64_t dfs3_nearest(int64_t *ctx, int64_t src, const int64_t *blocked, int64_t nb, int64_t keep)
{
    const uint8_t *visited = (const uint8_t *)(intptr_t)ctx[DFS3_VISITED];
    int64_t n = ctx[DFS3_N];
    if (!memchr(visited, 0, (size_t)n)) return -1;
    return search_nearest((const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                          (const uint8_t *)(intptr_t)ctx[DFS3_SENSED],
                          visited, ctx[DFS3_WIDTH], ctx[DFS3_HEIGHT], src, blocked, nb, keep,
                          (int64_t *)(intptr_t)ctx[DFS3_DIST], (int64_t *)(intptr_t)ctx[DFS3_FIRST],
                          (int64_t *)(intptr_t)ctx[DFS3_QUEUE]);
}


/* ---- search.GoalField on the ctx: the kept goal's distances (fdist, up to field_limit), kept while the map
   grows, and the map they are for (the snapshots). Its answers are the search's (search.GoalField). ---- */

/* A binary heap of keys d * (n + 1) + c: the order of heapq's (d, c) tuples. */
static void dfs3_push(int64_t *heap, int64_t *len, int64_t key)
{
    int64_t i = (*len)++;
    while (i > 0) {
        int64_t up = (i - 1) / 2;
        if (heap[up] <= key) break;
        heap[i] = heap[up];
        i = up;
    }
    heap[i] = key;
}

static int64_t dfs3_pop(int64_t *heap, int64_t *len)
{
    int64_t top = heap[0], last = heap[--(*len)], i = 0, k = *len;
    for (;;) {
        int64_t c = 2 * i + 1;
        if (c >= k) break;
        if (c + 1 < k && heap[c + 1] < heap[c]) c++;
        if (last <= heap[c]) break;
        heap[i] = heap[c];
        i = c;
    }
    if (k > 0) heap[i] = last;
    return top;
}

/* GoalField(walls, sensed, width, height, goal, src) */
static void dfs3_field_build(int64_t *ctx, int64_t goal, int64_t src)
{
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                  *sensed = (const uint8_t *)(intptr_t)ctx[DFS3_SENSED];
    int64_t n = ctx[DFS3_N];
    ctx[DFS3_FIELD_LIMIT] = search_goal_field(walls, sensed, ctx[DFS3_WIDTH], ctx[DFS3_HEIGHT], goal, src,
                                              dfs3_fdist(ctx), (int64_t *)(intptr_t)ctx[DFS3_QUEUE]);
    ctx[DFS3_FIELD_GOAL] = goal;
    memcpy(dfs3_snap_walls(ctx), walls, (size_t)n);
    memcpy(dfs3_snap_sensed(ctx), sensed, (size_t)n);
}

/* GoalField._relax of the k newly sensed cells of `new`. */
static void dfs3_field_relax(int64_t *ctx, const int64_t *new, int64_t k)
{
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                  *sensed = (const uint8_t *)(intptr_t)ctx[DFS3_SENSED];
    int64_t n = ctx[DFS3_N], width = ctx[DFS3_WIDTH], limit = ctx[DFS3_FIELD_LIMIT];
    int64_t goal = ctx[DFS3_FIELD_GOAL];
    int64_t *dist = dfs3_fdist(ctx), *heap = dfs3_heap(ctx), len = 0, last_row = n - width;
    for (int64_t i = 0; i < k; i++) {
        int64_t u = new[i];
        if (u == goal) continue;
        int w = walls[u];
        int64_t x = u % width, best = -1;
        int64_t nbs[4] = {u - width, u + 1, u + width, u - 1};
        int ok[4] = {!(w & 1) && u >= width, !(w & 2) && x < width - 1, !(w & 4) && u < last_row,
                     !(w & 8) && x > 0};
        for (int a = 0; a < 4; a++)
            if (ok[a] && dist[nbs[a]] >= 0 && (best < 0 || dist[nbs[a]] < best)) best = dist[nbs[a]];
        if (best >= 0 && best < limit && (dist[u] < 0 || best + 1 < dist[u])) {
            dist[u] = best + 1;
            dfs3_push(heap, &len, (best + 1) * (n + 1) + u);
        }
    }
    while (len > 0) {
        int64_t key = dfs3_pop(heap, &len), d = key / (n + 1), c = key % (n + 1);
        if (d != dist[c] || d >= limit) continue;
        d++;
        int64_t x = c % width, p;
#define DFS3_RELAX(cond, pexpr, facing) \
        if (cond) { p = (pexpr); \
            if (sensed[p] && !(walls[p] & (facing)) && !(dist[p] >= 0 && dist[p] <= d)) { \
            dist[p] = d; dfs3_push(heap, &len, d * (n + 1) + p); } }
        DFS3_RELAX(c >= width, c - width, 4)     /* p north of c moves south into c */
        DFS3_RELAX(x < width - 1, c + 1, 8)      /* p east of c moves west */
        DFS3_RELAX(c < last_row, c + width, 1)   /* p south of c moves north */
        DFS3_RELAX(x > 0, c - 1, 2)              /* p west of c moves east */
#undef DFS3_RELAX
    }
}

/* GoalField.update: 0 if a sensed cell's walls changed (the field is stale). */
static int dfs3_field_update(int64_t *ctx)
{
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                  *sensed = (const uint8_t *)(intptr_t)ctx[DFS3_SENSED];
    uint8_t *sw = dfs3_snap_walls(ctx), *ss = dfs3_snap_sensed(ctx);
    int64_t n = ctx[DFS3_N], k = 0, *new = dfs3_new_list(ctx);
    if (!memcmp(walls, sw, (size_t)n) && !memcmp(sensed, ss, (size_t)n)) return 1;
    for (int64_t c = 0; c < n; c++) {
        if (walls[c] == sw[c] && sensed[c] == ss[c]) continue;
        if (ss[c]) return 0;  /* a sensed cell's walls changed: edges may have gone */
        if (sensed[c]) new[k++] = c;
    }
    memcpy(sw, walls, (size_t)n);
    memcpy(ss, sensed, (size_t)n);
    if (k) dfs3_field_relax(ctx, new, k);
    return 1;
}


/* Cells the detour closes before it leaves the question to the search: search.DETOUR_BUDGET's 24 (the answer
   is the same either way: the budget only decides which search gives it; 12 and 48 were no faster in C,
   256 slower: a long way round costs the A* more than the FIFO). */
#define DFS3_DETOUR_BUDGET 24
#define DFS3_DETOUR_HEAP (4 * DFS3_DETOUR_BUDGET + 8)  /* pushes: at most 4 per cell closed, and the source */

/* GoalField._detour: an A* search from src to the field's goal entering no blocked cell, guided by the
   field, each cell collecting the first moves of its shortest paths (bits N 1, E 2, S 4, W 8). Returns
   distance * 8 + move, -1 when the goal is not reached, -2 after the budget (the search answers). The
   scratch g (-1), bits and closed (0) are left as they were found. */
static int64_t dfs3_detour(int64_t *ctx, int64_t src, const int64_t *blocked, int64_t nb)
{
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                  *sensed = (const uint8_t *)(intptr_t)ctx[DFS3_SENSED];
    const int64_t *dist = dfs3_fdist(ctx);
    int64_t n = ctx[DFS3_N], width = ctx[DFS3_WIDTH], goal = ctx[DFS3_FIELD_GOAL];
    int64_t far = ctx[DFS3_FIELD_LIMIT] + 1;
    int64_t last_row = n - width, *g = dfs3_g(ctx), m = n + 1;
    uint8_t *bits = dfs3_bits(ctx), *closed = dfs3_closed(ctx);
    if (n > (1 << 20)) return -2;  /* (the heap's keys would not fit: the search answers) */
    int64_t heap[DFS3_DETOUR_HEAP], len = 0, touched[DFS3_DETOUR_HEAP], nt = 0, budget = DFS3_DETOUR_BUDGET;
    int64_t result = -1;
    for (int64_t j = 0; j < nb; j++) g[blocked[j]] = -2;  /* never entered */
    g[src] = 0;
    touched[nt++] = src;
    dfs3_push(heap, &len, src);  /* (estimate 0, distance 0, src) */
    while (len > 0) {
        int64_t key = dfs3_pop(heap, &len), c = key % m, d = (key / m) % m;
        if (closed[c]) continue;
        closed[c] = 1;
        if (--budget < 0) { result = -2; break; }
        if (c == goal) {
            int b = bits[c];
            result = d * 8 + ((b & 1) ? 1 : (b & 2) ? 2 : (b & 4) ? 3 : 4);
            break;
        }
        if (!sensed[c]) continue;
        int w = walls[c], root = c == src;
        int64_t x = c % width, d1 = d + 1;
        int64_t nbs[4] = {c - width, c + 1, c + width, c - 1};
        int ok[4] = {!(w & 1) && c >= width, !(w & 2) && x < width - 1, !(w & 4) && c < last_row,
                     !(w & 8) && x > 0};
        for (int a = 0; a < 4; a++) {
            if (!ok[a]) continue;
            int64_t p = nbs[a], gn = g[p];
            int bit = root ? (1 << a) : bits[c];
            if (gn == -1 || d1 < gn) {
                if (gn == -1) touched[nt++] = p;
                g[p] = d1;
                bits[p] = (uint8_t)bit;
                int64_t h = dist[p];
                if (len >= DFS3_DETOUR_HEAP) { result = -2; goto done; }  /* (cannot happen: see above) */
                dfs3_push(heap, &len, ((d1 + (h >= 0 ? h : far)) * m + d1) * m + p);
            } else if (gn == d1) {
                bits[p] |= (uint8_t)bit;
            }
        }
    }
done:
    for (int64_t i = 0; i < nt; i++) { g[touched[i]] = -1; bits[touched[i]] = 0; closed[touched[i]] = 0; }
    for (int64_t j = 0; j < nb; j++) g[blocked[j]] = -1;
    return result;
}

/* GoalField.answer(src, blocked) when it is (distance, first move) with a distance above 0: that, as
   distance * 8 + move; -3 when the goal is not reached (blocked); else -1 (the field cannot say: the search
   answers). */
static int64_t dfs3_field_answer(int64_t *ctx, int64_t src, const int64_t *blocked, int64_t nb)
{
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                  *sensed = (const uint8_t *)(intptr_t)ctx[DFS3_SENSED];
    const int64_t *dist = dfs3_fdist(ctx);
    int64_t n = ctx[DFS3_N], width = ctx[DFS3_WIDTH], D = dist[src];
    if (D <= 0 || !sensed[src]) return -1;
    int64_t sx = src % width, sy = src / width;
    for (int64_t j = 0; j < nb; j++) {
        int64_t b = blocked[j], db = dist[b];
        if (b == ctx[DFS3_FIELD_GOAL]) return -1;
        if (db >= 0 && db + llabs(b % width - sx) + llabs(b / width - sy) <= D) {
            int64_t got = dfs3_detour(ctx, src, blocked, nb);
            return got >= 0 ? got : got == -1 ? -3 : -1;
        }
    }
    int w = walls[src];
    int64_t d1 = D - 1;
    if (!(w & 1) && src >= width && dist[src - width] == d1) return D * 8 + 1;
    if (!(w & 2) && sx < width - 1 && dist[src + 1] == d1) return D * 8 + 2;
    if (!(w & 4) && src < n - width && dist[src + width] == d1) return D * 8 + 3;
    if (!(w & 8) && sx > 0 && dist[src - 1] == d1) return D * 8 + 4;
    return -1;
}

/* DFSv3._backtrack(..., own=True): the search's answer for the kept goal, from its field when it can say. */
static int64_t dfs3_backtrack(int64_t *ctx, int64_t src, const int64_t *blocked, int64_t nb)
{
    const uint8_t *visited = (const uint8_t *)(intptr_t)ctx[DFS3_VISITED];
    int64_t keep = ctx[DFS3_GOAL], n = ctx[DFS3_N], in_avoid = 0;
    for (int64_t j = 0; j < nb; j++) in_avoid |= blocked[j] == keep;
    if (keep < 0 || keep == src || visited[keep] || in_avoid) {
        ctx[DFS3_FIELD_GOAL] = -1;  /* a goal to choose (or none to keep): the search does it */
    } else {
        if (ctx[DFS3_FIELD_GOAL] != keep || !dfs3_field_update(ctx) || dfs3_fdist(ctx)[src] < 0)
            dfs3_field_build(ctx, keep, src);
        int64_t got = dfs3_field_answer(ctx, src, blocked, nb);
        if (got >= 0) return (keep * (n + 1) + got / 8) * 8 + got % 8;
        if (got == -3) keep = -1;  /* not reached around the blocked cells: the nearest unexplored cell */
    }
    return dfs3_nearest(ctx, src, blocked, nb, keep);
}

/* DFSv3._decide without share_intent's claims, at tick t: `packed` is ((here * 256 + near) * 2 + other),
   here its flat cell, near the teammates heard this tick next to it (bit 1 + dx + 3 (1 + dy) for a teammate
   at (x + dx, y + dy): 2 north, 8 west, 32 east, 128 south), other 1 when the strategy's self.t is not t
   (it is then in the tnow slot: the tick a refusal is avoided from). Returns the move (0..4) with what
   it heads for and the walls of its cell (its message's), (((cell * (n + 1) + distance) * 4 + kind) * 16
   + walls) * 8 + move (kind 1: a forward move into cell, distance 1; kind 2: the backtracking goal; kind 0:
   nothing), -1 when a random open move is due (Python takes it from the strategy's stream and remembers
   it), -2 (nothing changed) on a cell off the map or a near teammate off it. */
#define DFS3_CODE(cell, d, kind, move) (((((cell) * (n + 1) + (d)) * 4 + (kind)) * 16 + w) * 8 + (move))
int64_t dfs3_decide(int64_t *ctx, int64_t t, int64_t packed)
{
    int64_t width = ctx[DFS3_WIDTH], height = ctx[DFS3_HEIGHT], n = ctx[DFS3_N];
    int64_t here = packed / 512, mask = (packed / 2) % 256, k_near = 0;
    int64_t tnow = packed % 2 ? ctx[DFS3_TNOW] : t;
    if (packed < 0 || here >= n) return -2;
    int64_t x = here % width, y = here / width;
    if ((mask & ~(2 | 8 | 32 | 128)) || ((mask & 2) && y == 0) || ((mask & 8) && x == 0)
        || ((mask & 32) && x == width - 1) || ((mask & 128) && y == height - 1)) return -2;
    if (mask & 2) ctx[DFS3_NEAR + k_near++] = here - width;
    if (mask & 8) ctx[DFS3_NEAR + k_near++] = here - 1;
    if (mask & 32) ctx[DFS3_NEAR + k_near++] = here + 1;
    if (mask & 128) ctx[DFS3_NEAR + k_near++] = here + width;
    dfs3_settle(ctx, here, tnow);
    if (ctx[DFS3_BLOCKED] > ctx[DFS3_ESCAPE]) {
        ctx[DFS3_BLOCKED] = 0;
        return -1;
    }
    const uint8_t *walls = (const uint8_t *)(intptr_t)ctx[DFS3_WALLS],
                  *visited = (const uint8_t *)(intptr_t)ctx[DFS3_VISITED];
    const uint8_t *avoid = dfs3_avoid_flag(ctx);
    int w = walls[here];
    /* Forward: the first open, unexplored neighbour not avoided, in the order W, N, E, S. */
    int64_t cand[4] = {here - 1, here - width, here + 1, here + width};
    int ok[4] = {!(w & 8) && x > 0, !(w & 1) && y > 0, !(w & 2) && x < width - 1, !(w & 4) && y < height - 1};
    static const int moves[4] = {4, 1, 2, 3};
    for (int i = 0; i < 4; i++) {
        int64_t c = cand[i];
        if (ok[i] && !visited[c] && !avoid[c]) {
            ctx[DFS3_GOAL] = -1;
            dfs3_go(ctx, here, c, 1);
            return DFS3_CODE(c, 1, 1, moves[i]);
        }
    }
    /* Backtrack: the cells refused within avoid_ticks (the others leave _refused_until, in order), and the
       near teammates', but its own. */
    int64_t *until = dfs3_until(ctx), *ref = dfs3_ref_list(ctx), *blocked = dfs3_blocked_list(ctx);
    int64_t kept = 0, nb = 0;
    for (int64_t i = 0; i < ctx[DFS3_N_REF]; i++) {
        int64_t c = ref[i];
        if (until[c] >= t) ref[kept++] = c;
        else until[c] = DFS3_NONE;
    }
    ctx[DFS3_N_REF] = kept;
    for (int64_t j = 0; j < k_near; j++)
        if (ctx[DFS3_NEAR + j] != here) blocked[nb++] = ctx[DFS3_NEAR + j];
    for (int64_t i = 0; i < kept; i++)
        if (ref[i] != here) blocked[nb++] = ref[i];
    int64_t got = dfs3_backtrack(ctx, here, blocked, nb);
    if (got < -1) return -2;  /* (cannot happen: every index was checked) */
    if (got >= 0) {
        int64_t move = got % 8, rest = got / 8, goal = rest / (n + 1), d = rest % (n + 1), best, since;
        if (ctx[DFS3_GOAL] == goal) { best = ctx[DFS3_BEST]; since = ctx[DFS3_SINCE]; }
        else { best = d; since = t; }
        if (d < best) { best = d; since = t; }
        if (t - since >= ctx[DFS3_PATIENCE]) {  /* no step closer for `patience` ticks: a side step */
            ctx[DFS3_GOAL] = -1;
            return -1;
        }
        ctx[DFS3_GOAL] = goal; ctx[DFS3_BEST] = best; ctx[DFS3_SINCE] = since;
        if (move != 0) {
            static const int64_t dx[5] = {0, 0, 1, 0, -1}, dy[5] = {0, -1, 0, 1, 0};
            dfs3_go(ctx, here, (y + dy[move]) * width + x + dx[move], 0);
        }
        return DFS3_CODE(goal, d, 2, move);
    }
    ctx[DFS3_GOAL] = -1;
    if (nb > 0 && dfs3_nearest(ctx, here, 0, 0, -1) >= 0) {  /* the way is behind them: wait, count it */
        ctx[DFS3_BLOCKED]++;
        return DFS3_CODE(0, 0, 0, 0);
    }
    ctx[DFS3_BLOCKED] = 0;
    dfs3_clear_avoid(ctx);
    return k_near > 0 ? -1 : DFS3_CODE(0, 0, 0, 0);  /* nothing left to explore: out of a teammate's way */
}
#undef DFS3_CODE
"""


def declare(lib) -> None:
    """The ctypes signatures of this module's kernels on the loaded library."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.dfs3_settle.argtypes = [p, i64, i64]
    lib.dfs3_settle.restype = None
    lib.dfs3_decide.argtypes = [p, i64, i64]
    lib.dfs3_decide.restype = i64
