"""The C source of commrl's tick kernels and their ctypes types (appended to swarm.robot.kernels' library).

A commrl robot's tick was a dozen calls of small kernels (the model's refresh, the goal distances, the
repelling field, the rewards, the sweeps, the receive), each converting five to twelve arguments and looking
up the addresses of the arrays it reads, plus the Python lists of the teammates' cells the repelling field
stamps. Here the tick is three calls, each given one context array (:data:`CTX`): the addresses of every
array the robot keeps for its life, its constant parameters, and its state between calls (the number of
legal pairs; the phase is passed). The kernels are the learners' kernels (``kernels._LEARNERS_SOURCE``: the
same statements, so the same bits) called in the order CommRL.decide calls them.

The repelling field's centres come from two *mirrors* (int64 arrays the strategy keeps): the teammates' and
the intents' dicts as C arrays, each robot's cell and tick heard and the dict's order (a dict keeps the
order in which its keys were first inserted; a pop and a later insert move a key to the end). The receive
kernel updates a mirror as the dict is updated (``dict.update`` of the tick's senders in order; an intent
set or popped in order); ``CommRL._mirror_state`` rebuilds it from the dict whenever anything else changed
the dict (``commrl._Watched``). The intents have no dict at all until something asks for one
(``CommRL._intents``): until then their mirror is their only copy. Names start with ``crt_`` / ``CRT_``
(the source is one translation unit with the others').
"""

from __future__ import annotations

import ctypes

#: Slots of the context (an int64 array): the map's arrays, the model's, the pairs' lists and their count,
#: the search's, the repelling field's (its stencil table, row length, costs), the rewards' and the sweeps'
#: scratch, the blocked-until ticks, the two mirrors and the team size, the centres' scratch, the float
#: parameters (an array of doubles: alpha_r, beta_r, revisit, collision, alpha, gamma, 1 - alpha), the sweeps,
#: repel_ticks, flags (UNSEEN, AHEAD, INTENTS), a free slot, the rewards of the current cell's
#: pairs (4 doubles out), the record size and share_q of the receive.
CTX = ("walls", "sensed", "visited", "width", "height", "known", "seen_walls", "inside", "legal", "Qa",
       "nxt_a", "li", "src", "nl", "k", "mine", "dist", "queue", "table", "m", "val", "wval", "repel", "inv",
       "R", "V", "blocked", "mates", "intents", "nrob", "centres", "params", "sweeps", "repel_ticks", "flags",
       "unused", "rs", "size", "share_q")
SLOT = {name: i for i, name in enumerate(CTX)}
#: Flags: with nothing unexplored reachable, go to see the unsensed cells; the intents repel; the receive
#: keeps the intents' mirror.
UNSEEN, AHEAD, INTENTS = 1, 2, 4
#: A mirror's tick heard for a robot not in its dict.
ABSENT = -(1 << 63)

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again).
SOURCE = r"""
/* ---- commrl's tick (kernels_commrl_c) ---- */
enum { CRT_WALLS, CRT_SENSED, CRT_VISITED, CRT_WIDTH, CRT_HEIGHT, CRT_KNOWN, CRT_SEEN, CRT_INSIDE, CRT_LEGAL,
       CRT_QA, CRT_NXTA, CRT_LI, CRT_SRC, CRT_NL, CRT_K, CRT_MINE, CRT_DIST, CRT_QUEUE, CRT_TABLE, CRT_M,
       CRT_VAL, CRT_WVAL, CRT_REPEL, CRT_INV, CRT_R, CRT_V, CRT_BLOCKED, CRT_MATES, CRT_INTENTS, CRT_NROB,
       CRT_CENTRES, CRT_PARAMS, CRT_SWEEPS, CRT_REPEL_TICKS, CRT_FLAGS, CRT_UNUSED, CRT_RS, CRT_SIZE,
       CRT_SHARE_Q };
#define CRT_UNSEEN 1
#define CRT_AHEAD 2
#define CRT_INTENTS_ON 4
#define CRT_ABSENT INT64_MIN
#define CRT_P(T, slot) ((T *)(intptr_t)ctx[slot])

/* A mirror (nrob robots): order[nrob] (its dict's keys in order), cell[nrob], heard[nrob] (CRT_ABSENT: not
   in the dict), then its length. */
static void crt_set(int64_t *mr, int64_t nrob, int64_t r, int64_t cell, int64_t heard)
{
    if (mr[2 * nrob + r] == CRT_ABSENT) mr[mr[3 * nrob]++] = r;  /* a new key goes last */
    mr[nrob + r] = cell;
    mr[2 * nrob + r] = heard;
}

static void crt_pop(int64_t *mr, int64_t nrob, int64_t r)
{
    if (mr[2 * nrob + r] == CRT_ABSENT) return;
    mr[2 * nrob + r] = CRT_ABSENT;
    int64_t len = mr[3 * nrob], j = 0;
    while (mr[j] != r) j++;
    for (; j + 1 < len; j++) mr[j] = mr[j + 1];
    mr[3 * nrob] = len - 1;
}

/* The mirror's cells heard at `recent` or later, in its dict's order, into out; returns how many. */
static int64_t crt_recent(const int64_t *mr, int64_t nrob, int64_t recent, int64_t *out)
{
    int64_t len = mr[3 * nrob], c = 0;
    for (int64_t j = 0; j < len; j++) {
        int64_t r = mr[j];
        if (mr[2 * nrob + r] >= recent) out[c++] = mr[nrob + r];
    }
    return c;
}

/* CommRL._refresh_model: commrl_refresh into the context's pair lists (their count in ctx); then, for
   pa >= 0, Eq. 1 on last tick's transition (CommRL._eq1: pair (ps, pa), reward r, next cell s2, whose
   value is 0 unless known, else the max of its row as numpy's max gives it). The max is left to the caller
   where numpy's could differ from a plain one: a NaN in the row, or a maximum of zero that both zeros
   reach (numpy's choice of sign is its own). Returns 2 (k + 1) + todo: k the number of pairs, -1 if no
   cell was new (the lists unchanged); todo 1 if the caller is to make Eq. 1's update (nothing done). */
int64_t crt_refresh(int64_t *ctx, int64_t ps, int64_t pa, double r, int64_t s2)
{
    int64_t n = ctx[CRT_WIDTH] * ctx[CRT_HEIGHT];
    double *Qa = CRT_P(double, CRT_QA);
    const uint8_t *known = CRT_P(uint8_t, CRT_KNOWN);
    int64_t k = commrl_refresh(CRT_P(uint8_t, CRT_SENSED), CRT_P(uint8_t, CRT_WALLS),
                               CRT_P(uint8_t, CRT_KNOWN), CRT_P(uint8_t, CRT_SEEN),
                               CRT_P(uint8_t, CRT_INSIDE), CRT_P(uint8_t, CRT_LEGAL), Qa,
                               CRT_P(int64_t, CRT_NXTA), n, CRT_P(int64_t, CRT_LI), CRT_P(int64_t, CRT_SRC),
                               CRT_P(int64_t, CRT_NL));
    if (k >= 0) ctx[CRT_K] = k;
    int64_t out = 2 * (k + 1);
    if (pa < 0) return out;
    if (pa > 3 || ps < 0 || ps >= n || s2 < 0 || s2 >= n) return out + 1;
    double next = 0.0;
    if (known[s2]) {
        double m = Qa[s2];
        int pos = 0, neg = 0;
        for (int a = 0; a < 4; a++) {
            double v = Qa[a * n + s2];
            if (v != v) return out + 1;
            if (v > m) m = v;
        }
        for (int a = 0; a < 4; a++) {
            double v = Qa[a * n + s2];
            if (v == 0.0 && m == 0.0) { if (signbit(v)) neg = 1; else pos = 1; }
        }
        if (pos && neg) return out + 1;
        next = m;
    }
    const double *prm = CRT_P(double, CRT_PARAMS);
    double alpha = prm[4], gamma = prm[5], *q = Qa + pa * n + ps;
    *q = (1.0 - alpha) * *q + alpha * (r + gamma * next);
    return out;
}

/* The goal distances from the sources among the cells the pairs lead to (nl): kind 0, unvisited cells of
   the own sub-maze; 1, unvisited cells; 2, cells not sensed. Kind 2 leaves dist alone and returns 0 when
   there is no such cell. Returns the number of sources, -1 on a cell off the map. */
static int64_t crt_search(const int64_t *ctx, int kind, int64_t *dist)
{
    const uint8_t *walls = CRT_P(uint8_t, CRT_WALLS), *sensed = CRT_P(uint8_t, CRT_SENSED),
                  *visited = CRT_P(uint8_t, CRT_VISITED), *mine = CRT_P(uint8_t, CRT_MINE);
    const int64_t *nl = CRT_P(int64_t, CRT_NL);
    int64_t *queue = CRT_P(int64_t, CRT_QUEUE), width = ctx[CRT_WIDTH], n = width * ctx[CRT_HEIGHT];
    int64_t k = ctx[CRT_K], tail = 0;
    for (int64_t j = 0; j < k; j++)
        if (nl[j] < 0 || nl[j] >= n) return -1;
    if (kind == 2) {
        int64_t any = 0;
        for (int64_t j = 0; j < k && !any; j++) any = !sensed[nl[j]];
        if (!any) return 0;
    }
    for (int64_t c = 0; c < n; c++) dist[c] = -1;
    for (int64_t j = 0; j < k; j++) {
        int64_t c = nl[j];
        int seed = kind == 2 ? !sensed[c] : !visited[c] && (kind == 1 || mine[c]);
        if (seed && dist[c] < 0) { dist[c] = 0; queue[tail++] = c; }
    }
    bfs_from(walls, sensed, width, n, dist, queue, tail);
    return tail;
}

/* CommRL.decide after Eq. 1 on the last transition, at cell s and tick t: the goal distances of the phase
   (CommRL._goal_distances, from `phase`), the repelling field (CommRL._repel: the mirrors' centres
   stamped; `given`: the caller wrote it into the repel buffer), the rewards of every pair (commrl_rewards,
   then, if `blocking` (a pair may be blocked at t), the collision cost of the blocked pairs), and the
   sweeps (q_sweep). The rewards of s's pairs go to
   rs (per action; others untouched). Returns bit 0: a goal is reachable from s; bit 1: q_sweep declined
   (nothing swept: the caller runs numpy on the rewards); bit 2: the phase is now 2; bit 7: bits 3 to 6
   hold the greedy actions of s after the sweeps (the legal actions whose Q is the largest, CommRL._policy;
   not when the sweeps declined or a Q of s is not finite); -1 (nothing useful written) on s or a pair's
   cell off the map. */
int crt_plan(int64_t *ctx, int64_t s, int64_t t, int64_t phase, int64_t given, int64_t blocking)
{
    int64_t width = ctx[CRT_WIDTH], n = width * ctx[CRT_HEIGHT], k = ctx[CRT_K], flags = ctx[CRT_FLAGS];
    int64_t *dist = CRT_P(int64_t, CRT_DIST);
    if (s < 0 || s >= n) return -1;
    if (phase == 1) {
        if (crt_search(ctx, 0, dist) < 0) return -1;
        if (dist[s] < 0) phase = 2;
    }
    if (phase == 2) {
        if (crt_search(ctx, 1, dist) < 0) return -1;
        if (dist[s] < 0 && (flags & CRT_UNSEEN)) crt_search(ctx, 2, dist);
    }
    double *repel = CRT_P(double, CRT_REPEL);
    if (!given) {
        int64_t nrob = ctx[CRT_NROB], *centres = CRT_P(int64_t, CRT_CENTRES);
        int64_t recent = t - ctx[CRT_REPEL_TICKS];
        int64_t kn = crt_recent(CRT_P(int64_t, CRT_MATES), nrob, recent, centres);
        int64_t ka = (flags & CRT_AHEAD) ? crt_recent(CRT_P(int64_t, CRT_INTENTS), nrob, recent, centres + kn)
                                         : 0;
        stamp(CRT_P(int64_t, CRT_TABLE), ctx[CRT_M], centres, kn, ka, CRT_P(double, CRT_VAL),
              CRT_P(double, CRT_WVAL), repel, n + 1);
    }
    const double *prm = CRT_P(double, CRT_PARAMS);
    const int64_t *li = CRT_P(int64_t, CRT_LI), *src = CRT_P(int64_t, CRT_SRC), *nl = CRT_P(int64_t, CRT_NL);
    const int64_t *blocked = CRT_P(int64_t, CRT_BLOCKED);
    double *inv = CRT_P(double, CRT_INV), *R = CRT_P(double, CRT_R), *rs = CRT_P(double, CRT_RS);
    double alpha_r = prm[0], beta_r = prm[1], revisit = prm[2], collision = prm[3];
    const uint8_t *visited = CRT_P(uint8_t, CRT_VISITED);
    /* commrl_rewards' statements, with the collision cost of CommRL.decide after them (x - 0.0 is x, so
       subtracting collision * 0.0 from an unblocked pair, as numpy does, changes no bit: skipped) */
    for (int64_t c = 0; c < n; c++) {
        double d = (double)dist[c];
        inv[c] = d >= 0 ? 1.0 / npmax(d + 1.0, 1.0) : 0.0;
    }
    for (int64_t j = 0; j < k; j++) {
        int64_t e = nl[j];
        double in = inv[e], r = alpha_r * (in - inv[src[j]]) + beta_r * (1.0 - in);
        r = r - revisit * (double)(visited[e] != 0);
        r = r - repel[e];
        if (blocking && blocked[li[j]] > t) r = r - collision * 1.0;
        R[j] = r;
        if (src[j] == s) rs[li[j] / n] = r;
    }
    int declined = q_sweep(CRT_P(double, CRT_QA), n, li, nl, R, k, prm[4], prm[5], prm[6], ctx[CRT_SWEEPS],
                           CRT_P(double, CRT_V));
    int64_t got = (dist[s] >= 0) | (declined ? 2 : 0) | (phase == 2 ? 4 : 0);
    if (!declined) {
        const double *Qa = CRT_P(double, CRT_QA);
        const uint8_t *legal = CRT_P(uint8_t, CRT_LEGAL);
        double top = -INFINITY;
        int any = 0, finite = 1, best = 0;
        for (int a = 0; a < 4; a++)
            if (legal[a * n + s]) {
                double v = Qa[a * n + s];
                if (!isfinite(v)) finite = 0;
                if (!any || v > top) top = v;
                any = 1;
            }
        for (int a = 0; a < 4; a++)
            if (legal[a * n + s] && Qa[a * n + s] == top) best |= 1 << a;
        if (finite) got |= 128 | (best << 3);
    }
    return (int)got;
}

/* CommRL.receive_packed's records (commrl_receive on its context rctx), then the mirrors: every sender
   (srcs, one byte each) set in the teammates' mirror at its cell and tick t, in order; with CRT_INTENTS_ON
   its intent set (a unique Q maximum: the cell it leads to) or popped, in order. Returns 1 (nothing changed)
   as commrl_receive does, or on a sender not below nrob. */
int crt_receive(const uint8_t *raw, const uint8_t *srcs, int64_t k, int64_t t, const int64_t *rctx,
                int64_t *ctx)
{
    int64_t nrob = ctx[CRT_NROB], width = ctx[CRT_WIDTH];
    for (int64_t i = 0; i < k; i++)
        if (srcs[i] >= nrob) return 1;
    if (commrl_receive(raw, k, ctx[CRT_SIZE], ctx[CRT_SHARE_Q], rctx)) return 1;
    const int64_t *out = (const int64_t *)(intptr_t)rctx[14];
    int64_t *mates = CRT_P(int64_t, CRT_MATES), *intents = CRT_P(int64_t, CRT_INTENTS);
    for (int64_t i = 0; i < k; i++) crt_set(mates, nrob, srcs[i], out[k + i] * width + out[i], t);
    if (ctx[CRT_FLAGS] & CRT_INTENTS_ON)
        for (int64_t i = 0; i < k; i++) {
            if (out[2 * k + i]) crt_set(intents, nrob, srcs[i], out[4 * k + i] * width + out[3 * k + i], t);
            else crt_pop(intents, nrob, srcs[i]);
        }
    return 0;
}
"""


def declare(lib) -> None:
    """The ctypes signatures of this module's kernels on the loaded library."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.crt_refresh.argtypes = [p, i64, i64, ctypes.c_double, i64]
    lib.crt_refresh.restype = i64
    lib.crt_plan.argtypes = [p, i64, i64, i64, i64, i64]
    lib.crt_plan.restype = ctypes.c_int
    lib.crt_receive.argtypes = [ctypes.c_char_p, ctypes.c_char_p, i64, i64, p, p]
    lib.crt_receive.restype = ctypes.c_int
