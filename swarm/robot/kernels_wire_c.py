"""The C source of the wire kernels (a robot's observation read, its deliveries left packed and merged from
where they lie) and their ctypes signatures, appended to :mod:`swarm.robot.kernels`' one library.

The kernels only ever vouch for what the pure decoders accept, with the same values: each reads one exact
layout (the one world and netem write) and declines (returns -1 or 1) anything else, which the caller then
hands to the msgpack path of :mod:`swarm.protocol`, which accepts it or raises as it always did. So a
malformed message is refused with the same error whichever path reads it (``tests/test_wire_inbox.py``
compares both on garbage). Names start with ``wire_``.
"""

from __future__ import annotations

import ctypes

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again).
SOURCE = r"""
/* ---- the wire: a robot's observation and its deliveries (swarm.robot.wire) ---- */
#include <stdlib.h>
#include <string.h>

/* A msgpack unsigned int at p (positive fixint, uint 8/16/32): its value in *v and its size; 0 for anything
   else (negative or 64-bit ints, other types: the caller declines). */
static int wire_uint(const uint8_t *p, const uint8_t *end, int64_t *v)
{
    if (p >= end) return 0;
    uint8_t b = p[0];
    int64_t left = end - p;
    if (b < 0x80) { *v = b; return 1; }
    switch (b) {
    case 0xCC: if (left < 2) return 0; *v = p[1]; return 2;
    case 0xCD: if (left < 3) return 0; *v = ((int64_t)p[1] << 8) | p[2]; return 3;
    case 0xCE: if (left < 5) return 0;
        *v = ((int64_t)p[1] << 24) | ((int64_t)p[2] << 16) | ((int64_t)p[3] << 8) | p[4]; return 5;
    default: return 0;
    }
}

/* A msgpack int that fits int64 without doubt (fixints, uint 8/16/32, int 8/16/32): as mm_int. */
#define wire_int mm_int

/* A msgpack bin header at p (bin 8/16/32): the payload's size in *n and the header's size; 0 if it is not
   one or the payload runs past end. */
static int wire_bin(const uint8_t *p, const uint8_t *end, int64_t *n)
{
    if (p >= end) return 0;
    int64_t left = end - p, h;
    switch (p[0]) {
    case 0xC4: if (left < 2) return 0; *n = p[1]; h = 2; break;
    case 0xC5: if (left < 3) return 0; *n = ((int64_t)p[1] << 8) | p[2]; h = 3; break;
    case 0xC6: if (left < 5) return 0;
        *n = ((int64_t)p[1] << 24) | ((int64_t)p[2] << 16) | ((int64_t)p[3] << 8) | p[4]; h = 5; break;
    default: return 0;
    }
    return *n <= left - h ? (int)h : 0;
}

/* A msgpack array header at p (fixarray, array 16/32): its length in *n and its size, or 0. */
static int wire_array(const uint8_t *p, const uint8_t *end, int64_t *n)
{
    if (p >= end) return 0;
    int64_t left = end - p;
    uint8_t b = p[0];
    if ((b & 0xF0) == 0x90) { *n = b & 0x0F; return 1; }
    if (b == 0xDC) { if (left < 3) return 0; *n = ((int64_t)p[1] << 8) | p[2]; return 3; }
    if (b == 0xDD) { if (left < 5) return 0;
        *n = ((int64_t)p[1] << 24) | ((int64_t)p[2] << 16) | ((int64_t)p[3] << 8) | p[4]; return 5; }
    return 0;
}

/* A deliveries blob (swarm.protocol.encode_deliveries: an array of [src, payload] entries, each a fixarray
   of two, an int that fits int64 without doubt and a bin) read whole, to its last byte. With srcs/offs/lens
   not NULL each entry's source, its payload's offset in blob and its size are written there. info: the
   lowest and highest source, how many are `me`, how many payloads could be the wrapped form of
   swarm.robot.comm (comm.maybe_wrapped). Returns the number of entries, or -1 for anything else (the
   msgpack decoder decides). */
int wire_scan(const uint8_t *blob, int size, int me, int64_t *info, int64_t *srcs, int64_t *offs,
              int64_t *lens)
{
    const uint8_t *p = blob, *end = blob + size;
    int64_t k, lo = 0, hi = -1, mine = 0, wrapped = 0;
    int h = wire_array(p, end, &k);
    if (!h) return -1;
    p += h;
    for (int64_t i = 0; i < k; i++) {
        int64_t src, n;
        if (p >= end || p[0] != 0x92) return -1;
        p++;
        h = wire_int(p, end, &src);
        if (!h) return -1;
        p += h;
        h = wire_bin(p, end, &n);
        if (!h) return -1;
        p += h;
        if (i == 0 || src < lo) lo = src;
        if (i == 0 || src > hi) hi = src;
        mine += src == me;
        wrapped += n > 2 && p[0] == 0x92 && p[1] >= 0x80 && p[1] < 0xE0;
        if (srcs) { srcs[i] = src; offs[i] = p - blob; lens[i] = n; }
        p += n;
    }
    if (p != end) return -1;
    info[0] = lo;
    info[1] = hi;
    info[2] = mine;
    info[3] = wrapped;
    return k;
}

/* The keys of an observation without a setup or sightings, in the order swarm.protocol.encode_obs_fields
   writes them: v e t r x y w W H n (ints), then d (the deliveries, a bin). */
static const char WIRE_OBS_KEYS[] = "vetrxywWHnd";

/* An observation of a tick after 0 without sightings (swarm.protocol.decode_obs) read in its exact layout:
   a fixmap of 11, its keys fixstrs of one letter in WIRE_OBS_KEYS' order, unsigned ints, then the
   deliveries bin, to the message's last byte. out: v e t r x y w W H n, the deliveries' offset and size in
   data, then what wire_scan writes in info (lo, hi, mine, wrapped), then the number of deliveries; read
   from out[17], out[18]: the bounds on robot ids and episodes (swarm.protocol's MAX_TEAM, MAX_EPISODES).
   Checks
   what decode_obs checks (v, the ranges, t != 0: a tick-0 observation carries a setup); the deliveries are
   read by wire_scan with me = r. Returns 0, or -1 for anything else (the msgpack decoder decides). */
int wire_obs(const uint8_t *data, int size, int64_t *out)
{
    const uint8_t *p = data, *end = data + size;
    int64_t max_team = out[17], max_episodes = out[18];
    if (size < 1 || p[0] != 0x8B) return -1;
    p++;
    for (int i = 0; i < 10; i++) {
        if (end - p < 2 || p[0] != 0xA1 || p[1] != (uint8_t)WIRE_OBS_KEYS[i]) return -1;
        p += 2;
        int h = wire_uint(p, end, &out[i]);
        if (!h) return -1;
        p += h;
    }
    if (end - p < 2 || p[0] != 0xA1 || p[1] != 'd') return -1;
    p += 2;
    int64_t n;
    int h = wire_bin(p, end, &n);
    if (!h || p + h + n != end) return -1;
    int64_t v = out[0], e = out[1], t = out[2], r = out[3], x = out[4], y = out[5], w = out[6];
    int64_t W = out[7], H = out[8], nr = out[9];
    if (v != 1 || e >= max_episodes || t <= 0 || t >= ((int64_t)1 << 31) || r >= max_team || W < 1
        || W >= 4096 || H < 1 || H >= 4096 || x >= W || y >= H || w >= 16 || nr < 1 || nr > max_team)
        return -1;
    out[10] = p + h - data;
    out[11] = n;
    int64_t k = wire_scan(p + h, (int)n, (int)r, out + 12, NULL, NULL, NULL);
    if (k < 0) return -1;
    out[16] = k;
    return 0;
}

/* merge_msgs (kernels.py) of the payloads of a deliveries blob wire_scan read (k entries), read where they
   lie: gathered and checked as merge_messages (swarm.robot.batch_merge) hands them over (a payload over 255
   bytes is none of its messages: 1, nothing changed), and each entry's source written to the context's
   outputs, row 2 (kind 0) or 6 (kind 1) of out (ctx[8], 7 x cap). Returns 1 (nothing changed), 0 (read the
   outputs), or for marks whose entries all have one layout, a one-byte source (0..127) and merge_msgs' plain
   payload (x and y one byte each right after its header), 2 + 4 * (8 * stride + head): entry i starts at
   head + i * stride, its source 1 byte in, x 5 and y 6 (the caller reads them from the blob's bytes). */
int wire_merge(const uint8_t *blob, int size, int k, int kind, const int64_t *ctx)
{
    if (k > ctx[11] || k < 0) return 1;
    if (k == 0) return 0;
    int64_t *src = (int64_t *)ctx[8] + (kind == 0 ? 2 : 6) * k, *offs = (int64_t *)ctx[9],
            *lens = (int64_t *)ctx[10], info[4];
    /* cell and wl (ctx[9], ctx[10]) serve as offsets and sizes until merge_msgs takes them over */
    /* The lists hold ctx[11] entries: the blob's own count must be k before wire_scan fills them (an Inbox
       whose k was not this blob's would otherwise overrun them). */
    int64_t hk;
    if (!wire_array(blob, blob + size, &hk) || hk != k) return 1;
    if (wire_scan(blob, size, -1, info, src, offs, lens) != k) return 1;
    int64_t total = 0, stride = 4 + lens[0], head = offs[0] - 4;
    int uniform = kind == 0;  /* every entry 0x92, a fixint source, bin 8, one payload size */
    for (int64_t i = 0; i < k; i++) {
        if (lens[i] > 255) return 1;
        total += lens[i];
        if (uniform && (src[i] < 0 || src[i] > 127 || lens[i] != lens[0] || offs[i] != head + i * stride + 4
                        || blob[offs[i] - 3] >= 0x80 || blob[offs[i] - 2] != 0xC4))
            uniform = 0;
    }
    uint8_t *joined = malloc(total + k + 1);
    if (!joined) return 1;
    uint8_t *l8 = joined + total, *q = joined;
    for (int64_t i = 0; i < k; i++) {
        memcpy(q, blob + offs[i], lens[i]);
        q += lens[i];
        l8[i] = (uint8_t)lens[i];
    }
    int got = merge_msgs(joined, l8, k, kind, ctx);
    free(joined);
    if (got == 1) return 1;
    if (got == 2 && uniform && head >= 0 && head < 8 && stride < (1 << 20))
        return 2 + 4 * (int)(8 * stride + head);
    return 0;
}

/* Strategy.observe's map part (swarm.robot.strategy): whether (x, y) was visited before, then
   KnownMap.sense (its walls, the neighbours' facing walls, the count of sensed cells whose walls changed)
   and KnownMap.mark(own=True), on the map of ctx (batch_merge._map_ctx: walls, sensed, visited, width,
   height) and its `own` array. Returns visited-before + 2 * (how much KnownMap.resensed grows), or -1
   (nothing changed) for a cell off the map or walls outside 0..15 (the Python steps decide). */
int wire_observe(int x, int y, int walls, const int64_t *ctx, uint8_t *own)
{
    uint8_t *known = (uint8_t *)ctx[0], *sensed = (uint8_t *)ctx[1], *visited = (uint8_t *)ctx[2];
    int64_t width = ctx[3], height = ctx[4];
    if (x < 0 || x >= width || y < 0 || y >= height || walls < 0 || walls > 15) return -1;
    static const int dx[4] = {0, 1, 0, -1}, dy[4] = {-1, 0, 1, 0};  /* N E S W, as swarm.grid.DIRS */
    static const int bit[4] = {1, 2, 4, 8}, back[4] = {4, 8, 1, 2};
    int64_t c = y * width + x;
    int before = visited[c] != 0, resensed = 0;
    if (sensed[c] && known[c] != walls) resensed++;
    known[c] = (uint8_t)walls;
    sensed[c] = 1;
    for (int a = 0; a < 4; a++) {
        if (!(walls & bit[a])) continue;
        int64_t nx = x + dx[a], ny = y + dy[a];
        if (nx < 0 || nx >= width || ny < 0 || ny >= height) continue;
        int64_t p = ny * width + nx;
        if (!(known[p] & back[a])) {
            if (sensed[p]) resensed++;
            known[p] = (uint8_t)(known[p] | back[a]);
        }
    }
    visited[c] = 1;
    own[c] = 1;
    return before + 2 * resensed;
}
"""


def declare(lib) -> None:
    """The ctypes signatures of this module's kernels on the loaded library, and ``lib.wire``: the same
    kernels called through ``ctypes.PyDLL`` without argument types, as swarm.robot.wire calls them (every
    tick, in every robot, on caches others' processes just evicted: a call that converts no argument and
    keeps the GIL costs a third less than one through ``argtypes``; each is a few microseconds of C). Their
    int parameters are C ints (what ctypes passes a Python int as), pointers are bytes, None or
    ``c_void_p``."""
    p, i32 = ctypes.c_void_p, ctypes.c_int
    lib.wire_scan.argtypes = [ctypes.c_char_p, i32, i32, p, p, p, p]
    lib.wire_scan.restype = i32
    lib.wire_obs.argtypes = [ctypes.c_char_p, i32, p]
    lib.wire_obs.restype = i32
    lib.wire_merge.argtypes = [ctypes.c_char_p, i32, i32, i32, p]
    lib.wire_merge.restype = i32
    lib.wire_observe.argtypes = [i32, i32, i32, p, p]
    lib.wire_observe.restype = i32
    py = ctypes.PyDLL(lib._name)
    lib.wire = (py.wire_obs, py.wire_scan, py.wire_merge, py.wire_observe)  # (restype: C int, the default)
