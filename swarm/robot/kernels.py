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
import threading
import weakref
from operator import is_
from pathlib import Path

import numpy as np

from swarm.robot import (batch_merge, kernels_ball_c, kernels_commrl_c, kernels_goal_c, kernels_search_c,
                         kernels_wire_c, search)
from swarm.robot.batch_merge import _CAP, _scratch_for
from swarm.robot.knowledge import KnownMap

_LEARNERS_SOURCE = r"""
#include <stdint.h>
#include <math.h>

/* numpy's maximum for doubles: NaN propagates; on a tie, the first operand. */
static inline double npmax(double a, double b) { return (a >= b || a != a) ? a : b; }

/* npmax where neither operand is NaN (the same result, ties included: the first): the form the compiler
   turns into the processor's max instruction, with no branch to mispredict on the sweeps' data. */
static inline double finite_max(double a, double b) { return b > a ? b : a; }

/* `sweeps` synchronous sweeps of Eq. 1 over the legal pairs of the action-major table Qa (4 x n):
   Qa[li[k]] = stay * Qa[li[k]] + alpha * (R[k] + gamma * V[nxt[k]]), V = max over the four actions,
   V[n] = 0.
   Returns 1 without changing anything if an input is not finite or an R is -0.0 (see kernels.py). */
int q_sweep(double *Qa, int64_t n, const int64_t *li, const int64_t *nxt, const double *R, int64_t k,
            double alpha, double gamma, double stay, int64_t sweeps, double *V)
{
    double big = 0.0;  /* the largest magnitude of an R or a Q */
    for (int64_t j = 0; j < k; j++) {
        double r = R[j];
        if (!isfinite(r) || (r == 0.0 && signbit(r))) return 1;
        if (li[j] < 0 || li[j] >= 4 * n || nxt[j] < 0 || nxt[j] > n) return 1;
        big = fabs(r) > big ? fabs(r) : big;
    }
    for (int64_t c = 0; c < 4 * n; c++) {
        if (!isfinite(Qa[c])) return 1;
        big = fabs(Qa[c]) > big ? fabs(Qa[c]) : big;
    }
    /* No Q can become inf or NaN when |stay| + |alpha gamma| <= 1 (each sweep then adds at most |alpha| max|R|
       to the largest magnitude): V may then take finite_max, numpy's maximum on numbers. */
    int finite = fabs(stay) + fabs(alpha) * fabs(gamma) <= 1.0 && fabs(alpha) <= 1.0 && big < 1e290
                 && sweeps < 1000000;
    const double *q0 = Qa, *q1 = Qa + n, *q2 = Qa + 2 * n, *q3 = Qa + 3 * n;
    V[n] = 0.0;
    for (int64_t s = 0; s < sweeps; s++) {
        if (finite)
            for (int64_t c = 0; c < n; c++)
                V[c] = finite_max(finite_max(q0[c], q1[c]), finite_max(q2[c], q3[c]));
        else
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

/* ---- One merge a tick: a tick's explored marks checked and merged into the map's arrays in place. ---- */

/* KnownMap.merge_marks in C: k marks, flat cells cell[i] (on the map) and walls w[i] (0..15, or -1: none).
   The same checks, all before any change: a mark of a sensed cell gives its walls, two marks of one new
   cell agree, every side of a new cell agrees with its sensed or newly marked neighbour's; then the facing
   walls of the neighbours not known (an OR), the new cells' walls and sensed, and visited for every mark.
   Returns 1 (nothing changed) if a check fails. isnew: n bytes of zeros (left zeroed); neww: n bytes;
   list: k entries. */
static int mm_merge(uint8_t *walls, uint8_t *sensed, uint8_t *visited, int64_t width, int64_t height,
                    const int64_t *cell, const int64_t *w, int64_t k, uint8_t *isnew, uint8_t *neww,
                    int64_t *list)
{
    static const uint8_t bit[4] = {1, 2, 4, 8}, back[4] = {4, 8, 1, 2};
    int64_t nn = 0, n = width * height;
    int bad = 0;
    for (int64_t i = 0; i < k && !bad; i++) {
        if (w[i] < 0) continue;
        int64_t c = cell[i];
        if (sensed[c]) bad = walls[c] != w[i];
        else if (isnew[c]) bad = neww[c] != w[i];
        else { isnew[c] = 1; neww[c] = (uint8_t)w[i]; list[nn++] = c; }
    }
    for (int64_t j = 0; j < nn && !bad; j++) {
        int64_t c = list[j], x = c % width;
        int64_t nb[4] = {c - width, c + 1, c + width, c - 1};
        int ins[4] = {c >= width, x < width - 1, c < n - width, x > 0};
        for (int a = 0; a < 4 && !bad; a++) {
            if (!ins[a]) continue;
            int64_t p = nb[a];
            int side = (neww[c] & bit[a]) != 0;
            if (isnew[p]) bad = ((neww[p] & back[a]) != 0) != side;
            else if (sensed[p]) bad = ((walls[p] & back[a]) != 0) != side;
        }
    }
    if (!bad) {
        for (int64_t j = 0; j < nn; j++) {
            int64_t c = list[j], x = c % width;
            int64_t nb[4] = {c - width, c + 1, c + width, c - 1};
            int ins[4] = {c >= width, x < width - 1, c < n - width, x > 0};
            for (int a = 0; a < 4; a++)
                if (ins[a] && (neww[c] & bit[a]) && !isnew[nb[a]] && !sensed[nb[a]]) walls[nb[a]] |= back[a];
        }
        for (int64_t j = 0; j < nn; j++) { walls[list[j]] = neww[list[j]]; sensed[list[j]] = 1; }
        for (int64_t i = 0; i < k; i++) visited[cell[i]] = 1;
    }
    for (int64_t j = 0; j < nn; j++) isnew[list[j]] = 0;
    (void)height;
    return bad;
}

/* The map context a merge reads (an array of int64, kernels._map_ctx): the addresses of walls, sensed,
   visited, then width, height, mm_merge's scratch isnew, neww, list, the outputs out (6 cap), cell (cap),
   wl (cap), and cap. */
#define MAP_ARGS(ctx) (uint8_t *)(ctx)[0], (uint8_t *)(ctx)[1], (uint8_t *)(ctx)[2], (ctx)[3], (ctx)[4]
#define MERGE_SCRATCH(ctx) (uint8_t *)(ctx)[5], (uint8_t *)(ctx)[6], (int64_t *)(ctx)[7]

/* Marks (k x 3: x, y, walls or -1) checked on the map (x, y inside, walls -1..15) into cell and wl, or 1. */
static int mm_xyw(const int64_t *marks, int64_t k, int64_t width, int64_t height, int64_t *cell, int64_t *wl)
{
    for (int64_t i = 0; i < k; i++) {
        int64_t x = marks[3 * i], y = marks[3 * i + 1], v = marks[3 * i + 2];
        if (x < 0 || x >= width || y < 0 || y >= height || v < -1 || v > 15) return 1;
        cell[i] = y * width + x;
        wl[i] = v;
    }
    return 0;
}

/* Strategy._merge_map in C: marks (k x 3, k <= cap), checked (mm_xyw), then mm_merge. Returns 1 (nothing
   changed) on a mark off the map or a failed check. */
int merge_xyw(const int64_t *marks, int64_t k, const int64_t *ctx)
{
    int64_t *cell = (int64_t *)ctx[9], *wl = (int64_t *)ctx[10];
    if (k > ctx[11] || mm_xyw(marks, k, ctx[3], ctx[4], cell, wl)) return 1;
    return mm_merge(MAP_ARGS(ctx), cell, wl, k, MERGE_SCRATCH(ctx));
}

/* One msgpack int at p (end: the payload's end): its value in *v and its size, or 0 if it is not an int
   this reader takes (fixints, uint 8/16/32, int 8/16/32; bools and 64-bit ints decline). */
static int mm_int(const uint8_t *p, const uint8_t *end, int64_t *v)
{
    if (p >= end) return 0;
    uint8_t b = p[0];
    if (b < 0x80) { *v = b; return 1; }
    if (b >= 0xE0) { *v = (int64_t)b - 256; return 1; }
    int64_t left = end - p;
    switch (b) {
    case 0xCC: if (left < 2) return 0; *v = p[1]; return 2;
    case 0xCD: if (left < 3) return 0; *v = (p[1] << 8) | p[2]; return 3;
    case 0xCE: if (left < 5) return 0;
        *v = ((int64_t)p[1] << 24) | ((int64_t)p[2] << 16) | ((int64_t)p[3] << 8) | p[4]; return 5;
    case 0xD0: if (left < 2) return 0; *v = (int8_t)p[1]; return 2;
    case 0xD1: if (left < 3) return 0; *v = (int16_t)((p[1] << 8) | p[2]); return 3;
    case 0xD2: if (left < 5) return 0;
        *v = (int32_t)(((uint32_t)p[1] << 24) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 8) | p[4]);
        return 5;
    default: return 0;
    }
}

/* A tick's messages (k payloads joined in buf, lens[i] bytes each) read as msgpack lists of ints and merged
   into the map: kind 0, [x, y] / [x, y, walls] marks (Strategy.receive); kind 1, intent messages
   [x, y, (walls,) tx, ty, cost] (swarm.robot.intent). Every payload must be a fixarray of one length L for
   all (2 or 3; 5 or 6), of ints only, exactly lens[i] bytes; cells on the map, walls 0..15, a target
   (tx, ty) != (-1, -1) on the map with cost >= 0. Then mm_merge. The context's out (6 x k, column-major):
   x, y, tx, ty, cost, and 1 where a target is announced. Returns 1 (nothing changed) when a payload is not
   that, a check fails or k > cap; else 2 when every payload has one size and x, y as one byte each after
   the header (the caller may read them from the bytes), 0 otherwise. */
int merge_msgs(const uint8_t *buf, const uint8_t *lens, int64_t k, int64_t kind, const int64_t *ctx)
{
    int64_t width = ctx[3], height = ctx[4], *out = (int64_t *)ctx[8], *cell = (int64_t *)ctx[9];
    int64_t *wl = (int64_t *)ctx[10];
    int plain = 1;  /* every payload of one size, x and y one byte each right after the header */
    if (k > ctx[11]) return 1;
    const uint8_t *p = buf;
    int64_t L = -1;
    for (int64_t i = 0; i < k; i++) {
        const uint8_t *end = p + lens[i];
        if (lens[i] < 1 || (p[0] & 0xF0) != 0x90) return 1;
        int64_t l = p[0] & 0x0F;
        if (L < 0) {
            if (kind == 0 ? (l != 2 && l != 3) : (l != 5 && l != 6)) return 1;
            L = l;
        } else if (l != L) return 1;
        int64_t v[6];
        p++;
        for (int64_t j = 0; j < L; j++) {
            int s = mm_int(p, end, &v[j]);
            if (!s) return 1;
            p += s;
        }
        if (p != end) return 1;
        if (lens[i] != lens[0] || end[-lens[i] + 1] >= 0x80 || end[-lens[i] + 2] >= 0x80) plain = 0;
        int64_t x = v[0], y = v[1], wv = (L == 3 || L == 6) ? v[2] : -1;
        if (x < 0 || x >= width || y < 0 || y >= height) return 1;
        if ((L == 3 || L == 6) && (wv < 0 || wv > 15)) return 1;
        out[i] = x;
        out[k + i] = y;
        if (kind == 1) {
            int64_t tx = v[L - 3], ty = v[L - 2], cost = v[L - 1];
            int has = tx != -1 || ty != -1;
            if (has && (tx < 0 || tx >= width || ty < 0 || ty >= height || cost < 0)) return 1;
            out[2 * k + i] = tx;
            out[3 * k + i] = ty;
            out[4 * k + i] = cost;
            out[5 * k + i] = has;
        }
        cell[i] = y * width + x;
        wl[i] = wv;
    }
    if (mm_merge(MAP_ARGS(ctx), cell, wl, k, MERGE_SCRATCH(ctx))) return 1;
    return plain ? 2 : 0;
}

/* commrl's whole receive of a tick's records in one call (CommRL.receive_packed without share_intent):
   commrl_decode's checks and decoding, the map merge (mm_xyw, mm_merge), then (share_q) commrl_merge_q.
   raw: k records of `size` bytes after their 2-byte bin header. ctx (kernels.commrl_context): the map's
   walls, sensed, visited, width, height, isnew, neww, list, then inside, seen (n zero bytes), Qa, known,
   legal, mine, out (5 x cap, column-major: x, y, ahead, nx, ny), scratch (13 cap int64), cap. Returns 1
   (nothing changed) on a malformed record, two records of one cell (share_q), a failed map check, or
   k > cap. */
int commrl_receive(const uint8_t *raw, int64_t k, int64_t size, int64_t share_q, const int64_t *ctx)
{
    int64_t width = ctx[3], height = ctx[4];
    const uint8_t *inside = (const uint8_t *)ctx[8];
    uint8_t *seen = (uint8_t *)ctx[9];
    double *Qa = (double *)ctx[10];
    const uint8_t *known = (const uint8_t *)ctx[11], *legal = (const uint8_t *)ctx[12];
    const uint8_t *mine = (const uint8_t *)ctx[13];
    int64_t *out = (int64_t *)ctx[14], *scratch = (int64_t *)ctx[15];
    if (k > ctx[16]) return 1;
    int64_t *marks = scratch, *cell = scratch + 3 * k, *nx = scratch + 4 * k, *ny = scratch + 5 * k;
    int64_t *mcell = scratch + 6 * k, *wl = scratch + 7 * k;
    double *q = (double *)(scratch + 8 * k);
    uint8_t *wall = (uint8_t *)(scratch + 12 * k), *ahead = wall + 4 * k;
    if (commrl_decode(raw, k, size + 2, size, width, height, inside, share_q, seen, marks, q, wall, cell,
                      ahead, nx, ny))
        return 1;
    if (mm_xyw(marks, k, width, height, mcell, wl)) return 1;
    if (mm_merge(MAP_ARGS(ctx), mcell, wl, k, MERGE_SCRATCH(ctx))) return 1;
    if (share_q) commrl_merge_q(Qa, width * height, cell, q, wall, known, legal, mine, k);
    for (int64_t i = 0; i < k; i++) {
        out[i] = marks[3 * i];
        out[k + i] = marks[3 * i + 1];
        out[2 * k + i] = ahead[i];
        out[3 * k + i] = nx[i];
        out[4 * k + i] = ny[i];
    }
    return 0;
}

/* memory-greedy's replay (MemoryGreedy._learn after Eq. 1): the rewards and terminal cells of the legal
   pairs, then q_sweep. Per pair j entering e = nl[j]: R = taken[e] ? revisit : fresh; where occupied (occ,
   or NULL) refused; where blocked_until[li[j]] > t (blocked, or NULL) refused; with use_ml, R - ml *
   (visited[e] && !own[e]); with pen (or NULL), R - pen[e]: the numpy lines' operations in their order.
   nxt = visited[e] && known[e] ? e : n (terminal). R, nxt: k entries of scratch. Returns 1 (nothing
   changed) on an index off the table, or when q_sweep declines. */
int mg_replay(double *Qa, int64_t n, const int64_t *li, const int64_t *nl, int64_t k, const uint8_t *taken,
              const uint8_t *occ, const int64_t *blocked, int64_t t, double fresh, double revisit,
              double refused, int64_t use_ml, double ml, const uint8_t *visited, const uint8_t *own,
              const uint8_t *known, const double *pen, double alpha, double gamma, double stay,
              int64_t sweeps, double *V, double *R, int64_t *nxt)
{
    for (int64_t j = 0; j < k; j++) {
        int64_t e = nl[j];
        if (e < 0 || e >= n || li[j] < 0 || li[j] >= 4 * n) return 1;
        double r = taken[e] ? revisit : fresh;
        if (occ && occ[e]) r = refused;
        if (blocked && blocked[li[j]] > t) r = refused;
        if (use_ml) r = r - ml * (double)(visited[e] && !own[e]);
        if (pen) r = r - pen[e];
        R[j] = r;
        nxt[j] = visited[e] && known[e] ? e : n;
    }
    return q_sweep(Qa, n, li, nxt, R, k, alpha, gamma, stay, sweeps, V);
}
"""

#: Every kernel's source, built into one library: the learners' and the searches'.
_SOURCE = (_LEARNERS_SOURCE + kernels_search_c.SOURCE + kernels_ball_c.SOURCE + kernels_goal_c.SOURCE
           + kernels_commrl_c.SOURCE + kernels_wire_c.SOURCE)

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


_LOAD_LOCK = threading.Lock()


def load() -> ctypes.CDLL | None:
    """The compiled kernels (built on first use), or None when they are off (``reason`` says why)."""
    global _tried
    if _tried:
        return _lib
    with _LOAD_LOCK:  # (threads building agents at once: the second waits for the library, not for None)
        if not _tried:
            _load()
            _tried = True  # (only now: a thread that reads it without the lock must find the library set)
        return _lib


def _load() -> ctypes.CDLL | None:
    global _lib, reason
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
    lib.merge_xyw.argtypes = [p, i64, p]
    lib.merge_xyw.restype = ctypes.c_int
    lib.merge_msgs.argtypes = [ctypes.c_char_p, ctypes.c_char_p, i64, i64, p]
    lib.merge_msgs.restype = ctypes.c_int
    lib.commrl_receive.argtypes = [ctypes.c_char_p, i64, i64, i64, p]
    lib.commrl_receive.restype = ctypes.c_int
    lib.mg_replay.argtypes = [p, i64, p, p, i64, p, p, p, i64, dbl, dbl, dbl, i64, dbl, p, p, p, p, dbl, dbl,
                              dbl, i64, p, p, p]
    lib.mg_replay.restype = ctypes.c_int
    kernels_search_c.declare(lib)
    kernels_ball_c.declare(lib)
    kernels_goal_c.declare(lib)
    kernels_commrl_c.declare(lib)
    kernels_wire_c.declare(lib)
    _lib = batch_merge.lib = lib
    return lib


def set_enabled(on: bool) -> None:
    """Switch the kernels on (loading them if needed) or off in this process (tests compare both paths)."""
    global _lib, _tried, reason
    batch_merge.lib = None
    if on:
        _lib, _tried, reason = None, False, None
        load()
    else:
        _lib, _tried, reason = None, True, "switched off"


#: The address of an array made for this call.
_ptr = batch_merge.address


#: id -> (weak reference, address) of the arrays a strategy keeps for its life (its table, its map's arrays):
#: each keeps its address, so it is taken once (a simulator's robots each have their own). An entry goes when
#: its array does, before its id can be reused.
_held: dict[int, tuple[weakref.ref, int]] = {}


def _addr(a: np.ndarray) -> int:
    key = id(a)
    got = _held.get(key)
    if got is not None and got[0]() is a:
        return got[1]
    address = _ptr(a)
    _held[key] = (weakref.ref(a, lambda _, key=key: _held.pop(key, None)), address)
    return address


#: (id of an owner, what for) -> (weak reference to the owner, its arrays, their addresses): a strategy's
#: arrays that a kernel reads every tick, checked and their addresses taken once, while they are the same
#: arrays (by the owner's identity, so a copy of the strategy never reads another's addresses).
_owned: dict[tuple[int, str], tuple] = {}


def _owned_ptrs(owner: object, what: str, arrays: tuple, expected: tuple) -> tuple[int, ...] | None:
    """The addresses of ``arrays`` (``expected``: each one's dtype and shape), or None if one is not as
    expected or not C-contiguous."""
    key = (id(owner), what)
    got = _owned.get(key)
    if got is not None and got[0]() is owner and all(map(is_, got[1], arrays)):
        return got[2]
    for a, (t, shape) in zip(arrays, expected):
        if a.dtype != t or (shape is not None and a.shape != shape) or not a.flags.c_contiguous:
            return None
    ptrs = tuple(_ptr(a) for a in arrays)
    _owned[key] = (weakref.ref(owner, lambda _, key=key: _owned.pop(key, None)), arrays, ptrs)
    return ptrs


_queues: dict[int, np.ndarray] = {}  # per map size: the search's FIFO
_scratch: dict[int, np.ndarray] = {}  # per map size: the sweeps' V
_F8, _I8 = np.dtype(np.float64), np.dtype(np.int64)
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
    # The checks of every call, written out (a loop over the arrays cost a third of a small map's sweeps);
    # V is this module's own float64 buffer of n + 1.
    if not ((Qa.dtype is _F8 or Qa.dtype == _F8) and (R.dtype is _F8 or R.dtype == _F8)
            and (nxt.dtype is _I8 or nxt.dtype == _I8) and (li.dtype is _I8 or li.dtype == _I8)
            and Qa.flags.c_contiguous and R.flags.c_contiguous and nxt.flags.c_contiguous
            and li.flags.c_contiguous):
        return False
    n = Qa.shape[1]
    if Qa.shape[0] != 4 or nxt.size != li.size or R.size != li.size:
        return False
    V = _scratch.get(n)
    if V is None:
        V = _scratch[n] = np.empty(n + 1)
    return lib.q_sweep(_addr(Qa), n, _addr(li), _ptr(nxt), _ptr(R), li.size, alpha, gamma, stay,
                       sweeps, _addr(V)) == 0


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


def frontier_distances(m: KnownMap, nl: np.ndarray, mine: np.ndarray | None,
                       owner: object | None = None) -> np.ndarray | None:
    """Distances to the unvisited cells among ``nl`` (and in ``mine``), as
    ``map_distances(m, np.flatnonzero(goals))`` gives them; None when the kernels are off. ``owner``: the
    strategy whose map and ``mine`` these are (their addresses kept, :func:`_owned_ptrs`)."""
    lib = _lib if _tried else load()
    n = m.width * m.height
    if lib is None or nl.dtype != np.int64 or not nl.flags.c_contiguous:
        return None
    queue = _queues.get(n)
    if queue is None:
        queue = _queues[n] = np.empty(n, dtype=np.int64)
    if owner is not None:
        hw = (m.height, m.width)
        arrays = (m.walls, m.sensed, m.visited, queue) + (() if mine is None else (mine,))
        ptrs = _owned_ptrs(owner, "frontier" if mine is None else "frontier mine", arrays,
                           ((np.uint8, hw), (np.bool_, hw), (np.bool_, hw), (np.int64, (n,)),
                            (np.bool_, (n,))))
        if ptrs is None:
            return None
        ptrs = (ptrs[0], ptrs[1], ptrs[2], ptrs[4] if mine is not None else 0, ptrs[3])
    else:
        if not (m.walls.flags.c_contiguous and m.sensed.flags.c_contiguous and m.visited.flags.c_contiguous):
            return None
        ptrs = (_addr(m.walls), _addr(m.sensed), _addr(m.visited), 0 if mine is None else _addr(mine),
                _addr(queue))
    dist = np.empty(n, dtype=np.int64)
    if lib.frontier_distances(ptrs[0], ptrs[1], ptrs[2], ptrs[3], _addr(nl), nl.size, m.width, m.height,
                              _ptr(dist), ptrs[4]) != 0:
        return None
    return dist


def commrl_refresh(m: KnownMap, known: np.ndarray, seen_walls: np.ndarray, inside: np.ndarray,
                   legal_a: np.ndarray, Qa: np.ndarray, nxt_a: np.ndarray, owner: object | None = None):
    """CommRL._refresh_model in C, in place: None when the kernels are off (nothing changed), False when no
    cell was new, else the new ``(li, src, nxt)``. ``owner``: the strategy whose arrays these are, which
    keeps their addresses from tick to tick (:func:`_owned_ptrs`)."""
    lib = _lib if _tried else load()
    if lib is None:
        return None
    n = m.width * m.height
    arrays = (m.sensed, m.walls, known, seen_walls, inside, legal_a, Qa, nxt_a)
    hw = (m.height, m.width)
    expected = ((np.bool_, hw), (np.uint8, hw), (np.bool_, (n,)), (np.uint8, (n,)), (np.bool_, (n, 4)),
                (np.bool_, (4, n)), (np.float64, (4, n)), (np.int64, (4 * n,)))
    if owner is not None:
        ptrs = _owned_ptrs(owner, "refresh", arrays, expected)
        if ptrs is None:
            return None
    else:
        if not all(a.dtype == t and a.shape == shape and a.flags.c_contiguous
                   for a, (t, shape) in zip(arrays, expected)):
            return None
        ptrs = tuple(map(_addr, arrays))
    out = np.empty((3, 4 * n), dtype=np.int64)
    base = _ptr(out)
    k = lib.commrl_refresh(*ptrs, n, base, base + 8 * 4 * n, base + 16 * 4 * n)
    if k < 0:
        return False
    return out[0, :k], out[1, :k], out[2, :k]


#: id of a strategy -> (weak reference, its arrays, the context array, its address, cap, its buffers).
_contexts: dict[int, tuple] = {}


def commrl_context(owner: object, m: KnownMap, inside: np.ndarray, Qa: np.ndarray, known: np.ndarray,
                   legal_a: np.ndarray, mine: np.ndarray, k: int) -> tuple | None:
    """:func:`commrl_receive`'s context for ``owner`` (a CommRL), with room for ``k`` records: the addresses
    of its map's and its model's arrays, taken once and kept while they are the same arrays (kept here, by
    the owner's identity, so a copy of the strategy never reads another's addresses); None when the kernels
    are off or an array is not as the kernel expects."""
    lib = _lib if _tried else load()
    if lib is None or not batch_merge.merge_on:
        return None
    arrays = (m.walls, m.sensed, m.visited, inside, Qa, known, legal_a, mine)
    key = id(owner)
    got = _contexts.get(key)
    if got is not None and got[0]() is owner and k <= got[4] and all(map(is_, got[1], arrays)):
        return got
    n = m.width * m.height
    hw = (m.height, m.width)
    expected = ((np.uint8, hw), (np.bool_, hw), (np.bool_, hw), (np.bool_, (n, 4)), (np.float64, (4, n)),
                (np.bool_, (n,)), (np.bool_, (4, n)), (np.bool_, (n,)))
    for a, (t, shape) in zip(arrays, expected):
        if a.dtype != t or a.shape != shape or not a.flags.c_contiguous or not a.flags.writeable:
            return None
    seen = _seen.get(n)
    if seen is None:
        seen = _seen[n] = np.zeros(n, dtype=np.uint8)
    cap = max(_CAP, k, 2 * got[4] if got is not None and got[0]() is owner else 0)
    buf = np.empty(18 * cap, dtype=np.int64)  # out (5 cap), scratch (13 cap)
    ctx = np.array([_ptr(m.walls), _ptr(m.sensed), _ptr(m.visited), m.width, m.height, *_scratch_for(n),
                    _ptr(inside), _ptr(seen), _ptr(Qa), _ptr(known), _ptr(legal_a), _ptr(mine), _ptr(buf),
                    _ptr(buf) + 8 * 5 * cap, cap], dtype=np.int64)
    got = (weakref.ref(owner, lambda _, key=key: _contexts.pop(key, None)), arrays, ctx, _ptr(ctx), cap, buf)
    _contexts[key] = got
    return got


def commrl_receive(ctx: tuple, raw: bytes, k: int, size: int, share_q: bool, tick: tuple | None = None,
                   srcs: bytes = b"", t: int = 0, xy: bool = False) -> list[list[int]] | tuple | None:
    """CommRL.receive_packed's records (``raw``: ``k`` msgpack bin 8 of ``size`` bytes, joined) checked,
    decoded and merged in one call (``ctx``: :func:`commrl_context`'s): the map, and with ``share_q`` the
    Q-vectors; with a ``tick`` context (:func:`commrl_tick`, made with this size and share_q) also its
    mirrors of the teammates and intents (``srcs``: the senders, a byte each; ``t``: the tick). Returns each
    record's x, y, whether its Q maximum is unique, and the cell that maximum leads to (lists), or with
    ``xy`` (a map at most 256 cells wide and high) only x and y, as the records' low bytes; None when a
    record is malformed, two give one cell (``share_q``) or a mark contradicts the map: nothing changed."""
    if tick is not None:
        if _lib.crt_receive(raw, srcs, k, t, ctx[3], tick[3]) != 0:
            return None
        if xy:
            stride = size + 2  # checked: each x, y is below 256, its high byte 0
            return raw[2::stride], raw[4::stride]
    elif _lib.commrl_receive(raw, k, size, int(share_q), ctx[3]) != 0:
        return None
    return ctx[5][:5 * k].reshape(5, k).tolist()


#: id of a CommRL -> (weak reference, the objects it was made for, the context array (kernels_commrl_c.CTX),
#: its address, its pair lists (li, src, nl: 4 n each), the rewards (4 n), the repelling field (n + 1), the
#: rewards of the current cell's pairs (4), the arrays it points into, [the li array the strategy was last
#: given: while it has that one, the context's lists are its lists]).
_ticks: dict[int, tuple] = {}
#: Per map size and thread: the tick kernels' distances, rewards and repelling field.
_tick_scratch: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def commrl_tick(owner: object, check: tuple, make) -> tuple | None:
    """``owner``'s (a CommRL's) tick context, or None when the kernels are off or ``make`` says the strategy
    cannot use one. It is made once (``make()``: the context's slots, :data:`kernels_commrl_c.CTX` names to
    arrays or ints, and ``pairs``, the strategy's legal pairs' lists li, src, nl; or None) and kept while
    the objects in ``check`` are the ones it was made for; kept here, by the owner's identity, so a copy of
    the strategy never reads another's addresses."""
    lib = _lib if _tried else load()
    if lib is None:
        return None
    key = id(owner)
    got = _ticks.get(key)
    if got is not None and got[0]() is owner and all(map(is_, got[1], check)):
        return got
    slots = make()
    if slots is None:
        return None
    n = int(slots["width"]) * int(slots["height"])
    # The distances, rewards and field are scratch shared by the robots of a thread (a simulator's 64 robots
    # then read the same few kilobytes, in cache, where each its own missed it; robots of other threads do
    # not share them); the search's FIFO, the inverse distances and the sweeps' V are shared per map size,
    # as the other kernels share them.
    key_t = (n, threading.get_ident())
    scratch = _tick_scratch.get(key_t)
    if scratch is None:
        scratch = _tick_scratch[key_t] = (np.empty(n, dtype=np.int64), np.empty(4 * n), np.empty(n + 1))
    dist, R, repel = scratch
    queue = _queues.get(n)
    if queue is None:
        queue = _queues[n] = np.empty(n, dtype=np.int64)
    inv = _inv.get(n)
    if inv is None:
        inv = _inv[n] = np.empty(n)
    V = _scratch.get(n)
    if V is None:
        V = _scratch[n] = np.empty(n + 1)
    pairs = np.empty((3, 4 * n), dtype=np.int64)
    given = slots.pop("pairs")  # the lists the strategy has (a copy's: its original's)
    _set_pairs(pairs, given)
    rs = np.zeros(4)
    centres = np.empty(2 * int(slots["nrob"]), dtype=np.int64)
    slots = dict(slots, li=pairs[0], src=pairs[1], nl=pairs[2], k=given[0].size, dist=dist, queue=queue,
                 inv=inv, R=R, V=V, repel=repel, rs=rs, centres=centres)
    ctx = np.zeros(len(kernels_commrl_c.CTX), dtype=np.int64)
    for name, v in slots.items():
        ctx[kernels_commrl_c.SLOT[name]] = v if isinstance(v, int) else _ptr(v)
    got = (weakref.ref(owner, lambda _, key=key: _ticks.pop(key, None)), check, ctx, _ptr(ctx),
           (pairs[0], pairs[1], pairs[2]), R, repel, rs, slots, [given[0]])
    _ticks[key] = got
    return got


def _set_pairs(pairs: np.ndarray, lists: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    for row, now in zip(pairs, lists):
        row[:now.size] = now


def commrl_tick_pairs(tick: tuple, li: np.ndarray, src: np.ndarray, nl: np.ndarray) -> None:
    """The tick context's pair lists set to the strategy's (made by its Python refresh while the kernels
    were off), and ``li`` noted as the array the strategy has."""
    _set_pairs(tick[4], (li, src, nl))
    tick[2][kernels_commrl_c.SLOT["k"]] = li.size
    tick[9][0] = li


def commrl_tick_refresh(tick: tuple, ps: int, pa: int, r: float, s2: int) -> int:
    """CommRL._refresh_model on the tick context, then (``pa`` >= 0) Eq. 1 on the pair (``ps``, ``pa``) with
    reward ``r`` and next cell ``s2`` (kernels_commrl_c's ``crt_refresh``: ``2 (k + 1) + todo``, k the number
    of legal pairs, their lists in ``tick[4]``, or -1 when no cell was new; todo: Eq. 1 is the caller's)."""
    return _lib.crt_refresh(tick[3], ps, pa, r, s2)


def commrl_tick_plan(tick: tuple, s: int, t: int, phase: int, given: bool, blocking: bool) -> int:
    """CommRL.decide's distances (of ``phase``), repelling field (``given``: already in ``tick[6]``), rewards
    (``blocking``: a pair may be blocked at ``t``) and sweeps at cell ``s``, tick ``t`` (kernels_commrl_c's
    ``crt_plan``: its result bits)."""
    return _lib.crt_plan(tick[3], s, t, phase, given, blocking)


_replay: dict[int, tuple[np.ndarray, int, int]] = {}  # per map size: mg_replay's R and nxt (4 n each)


def mg_replay(owner: object, Qa: np.ndarray, li: np.ndarray, nl: np.ndarray, taken: np.ndarray,
              occ: np.ndarray | None, blocked: np.ndarray | None, t: int, fresh: float, revisit: float,
              refused: float, ml: float, visited: np.ndarray, own: np.ndarray, known: np.ndarray,
              pen: np.ndarray | None, alpha: float, gamma: float, sweeps: int) -> bool:
    """memory-greedy's replay rewards and its sweeps in one call, in place on ``Qa`` (see MemoryGreedy._learn
    for the numpy lines, the same operations; ``blocked``: the blocked-until ticks, action-major, or None
    when no pair is blocked; ``ml``: ``mate_land``, applied when nonzero). False (nothing changed) when the
    kernels are off, an array is not as expected, or the sweep kernel declines: the caller runs numpy."""
    lib = _lib if _tried else load()
    if lib is None:
        return False
    n = Qa.shape[-1]
    k = li.size
    ptrs = _owned_ptrs(owner, "replay", (Qa, visited, own, known),
                       ((np.float64, (4, n)), (np.bool_, (n,)), (np.bool_, (n,)), (np.bool_, (n,))))
    if ptrs is None or nl.size != k or k > 4 * n:
        return False
    for a, tp, size in ((li, np.int64, k), (nl, np.int64, k), (taken, np.bool_, n), (occ, np.bool_, n),
                        (blocked, np.int64, 4 * n), (pen, np.float64, n)):
        if a is not None and (a.dtype != tp or a.size != size or not a.flags.c_contiguous):
            return False
    V = _scratch.get(n)
    if V is None:
        V = _scratch[n] = np.empty(n + 1)
    got = _replay.get(n)
    if got is None:
        buf = np.empty(8 * n)
        got = _replay[n] = (buf, _ptr(buf), _ptr(buf) + 8 * 4 * n)
    return lib.mg_replay(ptrs[0], n, _ptr(li), _ptr(nl), k, _ptr(taken), 0 if occ is None else _ptr(occ),
                         0 if blocked is None else _ptr(blocked), t, fresh, revisit, refused, int(bool(ml)),
                         ml, ptrs[1], ptrs[2], ptrs[3], 0 if pen is None else _ptr(pen), alpha, gamma,
                         1.0 - alpha, sweeps, _addr(V), got[1], got[2]) == 0


search.attach_kernels(sys.modules[__name__])  # the searches run in this library (search cannot import it)
