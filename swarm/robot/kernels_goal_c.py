"""The C source of dfs-v3's decision (swarm.robot.strategies.dfs_v3) and its ctypes types.

:mod:`swarm.robot.kernels` appends this source to its one library and calls :func:`declare` on it. A robot's
whole dfs-v3 tick without a random step is one call: the settling of last tick's move, the forward move, the
cells it keeps out of, the backtracking search and the goal's progress. The state the Python code keeps in
attributes (``_move``, ``_blocked``, ``_refused``, ``_avoid``, ``_refused_until``, ``_goal``, ``_progress``) lives
in one int64 array, ``ctx`` (the layout is :data:`CTX`, then :data:`LISTS`), so a call converts a handful of
integers. A random side step needs the strategy's numpy stream: the call then says so and Python takes it.

The backtracking search is ``search_nearest`` (swarm.robot.kernels_search_c, the same translation unit) with
the kept goal: what ``DFSv3._backtrack`` answers by its definition (its GoalField only spares the Python
search; in C the search from the robot to its goal costs less than keeping the field). Integers only, the
same tests in the same order as the Python code: the same bits (tests/test_goal_kernels.py plays episodes
both ways). Names start with ``dfs3_`` / ``DFS3_``.
"""

from __future__ import annotations

import ctypes

#: Slots of the ``ctx`` array: the map's addresses and size, the parameters, last tick's move, the counters,
#: the kept goal and its progress, the lengths of the lists, up to 8 near cells, the searches' scratch.
CTX = ("walls", "sensed", "visited", "width", "height", "n", "skip_after", "escape_after", "avoid_ticks",
       "patience", "has_move", "move_src", "move_dst", "move_forward", "blocked", "refused", "goal", "best",
       "since", "n_avoid", "n_refused", "near0", "near1", "near2", "near3", "near4", "near5", "near6", "near7",
       "dist", "first", "queue")
SLOT = {name: i for i, name in enumerate(CTX)}
#: Slots before the lists (CTX, rounded up).
HEAD = 40
#: The lists after the head, n int64 entries each: each cell's last tick avoided after a refusal (absent:
#: DFS3_NONE), the cells of ``_refused_until`` in its order, the cells of ``_avoid`` in the order added, the
#: search's blocked cells, and one byte per cell (n / 8 entries rounded up) flagging the cells of ``_avoid``.
LISTS = ("until", "refused_list", "avoid_list", "blocked_list")
#: A cell's "until" when it is not in ``_refused_until``.
NONE = -(1 << 62)
#: Return codes of dfs3_decide besides a move: a random open move is due, or the input is not one it takes.
RANDOM, DECLINE = -1, -2

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again; string.h is
#: for memchr).
SOURCE = r"""
#include <string.h>
/* ---- dfs-v3's decision (swarm.robot.strategies.dfs_v3, kernels_goal_c.CTX) ---- */
#define DFS3_NONE (-((int64_t)1 << 62))
#define DFS3_HEAD 40
enum { DFS3_WALLS, DFS3_SENSED, DFS3_VISITED, DFS3_WIDTH, DFS3_HEIGHT, DFS3_N, DFS3_SKIP, DFS3_ESCAPE,
       DFS3_AVOID_TICKS, DFS3_PATIENCE, DFS3_HAS_MOVE, DFS3_MOVE_SRC, DFS3_MOVE_DST, DFS3_MOVE_FWD,
       DFS3_BLOCKED, DFS3_REFUSED, DFS3_GOAL, DFS3_BEST, DFS3_SINCE, DFS3_N_AVOID, DFS3_N_REF, DFS3_NEAR,
       DFS3_DIST = DFS3_NEAR + 8, DFS3_FIRST, DFS3_QUEUE };

static int64_t *dfs3_until(int64_t *ctx) { return ctx + DFS3_HEAD; }
static int64_t *dfs3_ref_list(int64_t *ctx) { return ctx + DFS3_HEAD + ctx[DFS3_N]; }
static int64_t *dfs3_avoid_list(int64_t *ctx) { return ctx + DFS3_HEAD + 2 * ctx[DFS3_N]; }
static int64_t *dfs3_blocked_list(int64_t *ctx) { return ctx + DFS3_HEAD + 3 * ctx[DFS3_N]; }
static uint8_t *dfs3_avoid_flag(int64_t *ctx) { return (uint8_t *)(ctx + DFS3_HEAD + 4 * ctx[DFS3_N]); }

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
    return search_nearest((const uint8_t *)(intptr_t)ctx[DFS3_WALLS], (const uint8_t *)(intptr_t)ctx[DFS3_SENSED],
                          visited, ctx[DFS3_WIDTH], ctx[DFS3_HEIGHT], src, blocked, nb, keep,
                          (int64_t *)(intptr_t)ctx[DFS3_DIST], (int64_t *)(intptr_t)ctx[DFS3_FIRST],
                          (int64_t *)(intptr_t)ctx[DFS3_QUEUE]);
}

/* DFSv3._decide without share_intent's claims, at (x, y), tick t (tnow: the strategy's self.t), with k_near
   teammates heard this tick next to it (their cells in the near slots). Returns the move (0..4) with what
   it heads for, ((cell * (n + 1) + distance) * 4 + kind) * 8 + move (kind 1: a forward move into cell,
   distance 1; kind 2: the backtracking goal; kind 0: nothing), -1 when a random open move is due (Python
   takes it from the strategy's stream and remembers it), -2 (nothing changed) on a cell off the map. */
int64_t dfs3_decide(int64_t *ctx, int64_t t, int64_t tnow, int64_t x, int64_t y, int64_t k_near)
{
    int64_t width = ctx[DFS3_WIDTH], height = ctx[DFS3_HEIGHT], n = ctx[DFS3_N];
    if (x < 0 || x >= width || y < 0 || y >= height || k_near < 0 || k_near > 8) return -2;
    for (int64_t j = 0; j < k_near; j++)
        if (ctx[DFS3_NEAR + j] < 0 || ctx[DFS3_NEAR + j] >= n) return -2;
    int64_t here = y * width + x;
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
            return ((c * (n + 1) + 1) * 4 + 1) * 8 + moves[i];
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
    int64_t got = dfs3_nearest(ctx, here, blocked, nb, ctx[DFS3_GOAL]);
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
        return ((goal * (n + 1) + d) * 4 + 2) * 8 + move;
    }
    ctx[DFS3_GOAL] = -1;
    if (nb > 0 && dfs3_nearest(ctx, here, 0, 0, -1) >= 0) {  /* the way is behind them: wait, count it */
        ctx[DFS3_BLOCKED]++;
        return 0;
    }
    ctx[DFS3_BLOCKED] = 0;
    dfs3_clear_avoid(ctx);
    return k_near > 0 ? -1 : 0;  /* nothing left to explore: out of a teammate's way */
}
"""


def declare(lib) -> None:
    """The ctypes signatures of this module's kernels on the loaded library."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.dfs3_settle.argtypes = [p, i64, i64]
    lib.dfs3_settle.restype = None
    lib.dfs3_decide.argtypes = [p, i64, i64, i64, i64, i64]
    lib.dfs3_decide.restype = i64
