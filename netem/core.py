"""netem's pure logic: which radio message reaches whom, when, and what it cost.

It mirrors CORE's WLAN "basic range" model (DESIGN section 4):

* positions are CORE canvas pixels: cell (x, y) sits at (42 + 72 x, 25 + 48 y);
* a link exists iff the Euclidean distance <= range (equality links);
* every receiver drops every packet independently with probability ``loss`` (CORE 4.8 applies netem per
  receiving interface), drawn from netem's own seeded stream;
* latency = queueing behind the sender's earlier packets (one FIFO per sender, serialisation
  bytes * 8 / bandwidth, the backlog carries over ticks) + delay + jitter; in lockstep a packet sent at
  tick t is delivered at tick t + max(1, ceil(latency / tick_s)).

Beyond CORE, ``RadioProfile.loss_model`` selects how range and loss are decided (netem.models: ``range``,
the default and CORE's basic range; ``wireless``, CORE 9's distance ramp; ``gilbert``, bursty Gilbert-Elliott
loss; ``walls``, attenuation by the maze walls a link crosses). Every model consumes exactly one uniform draw
per (message, potential receiver of the team), so changing the model's parameters, the range or whether a
receiver is alive never shifts the stream (docs/radio.md).

Counting: every (message, intended receiver) pair is counted exactly once as delivered, dropped by range,
dropped by loss or in flight, so ``sent == delivered + dropped_range + dropped_loss + in_flight`` holds per
link and in total, at every tick. A pair is ``delivered`` when it is handed to its receiver
(:meth:`Radio.deliveries`), not when it is sent; until then it is ``in_flight``, and one that never arrives
(the episode ended first, or its receiver left the run before it was due) stays in flight. A broadcast's
intended receivers are all other live robots. ``msgs_tx``/``bytes_tx`` count transmissions as the robots put
them on the air (one per broadcast).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from netem.models import LOSS_MODELS, GilbertLoss, LossModel, WallLoss, WirelessLoss
from swarm.grid import BROADCAST, CANVAS_ORIGIN_PX, CELL_PX

# Codes of Radio.last_links[src, dst] (what happened on a directed link in the last submitted tick), which
# netem's flush carries to world for the recording.
from swarm.protocol import LINK_DELIVERED, LINK_LOST, LINK_NONE, LINK_OUT_OF_RANGE  # noqa: F401

# What is counted per (src, dst) link, in this order in Radio's arrays. ``in_flight`` is not stored: it is
# sent - delivered - dropped_range - dropped_loss (see the module docstring).
COUNTERS = ("sent", "delivered", "dropped_range", "dropped_loss")
#: From this many (message, receiver) pairs a tick, :meth:`Radio.due` hands them over with array operations
#: instead of one by one: the same result; with every robot broadcasting, the loop was faster at 16 robots
#: (240 pairs) and 1.5x / 4x slower at 32 / 64 robots (992 / 4,032 pairs).
VECTOR_DUE_PAIRS = 512
#: The per-link and total counts reported (COUNTERS plus the packets not yet delivered).
REPORTED = (*COUNTERS, "in_flight")
_SENT, _DELIVERED, _RANGE, _LOSS = (COUNTERS.index(c)
                                    for c in ("sent", "delivered", "dropped_range", "dropped_loss"))

# Bounds on the radio's times, checked wherever a profile is made (flags, files, config.json, world's setup):
# with delay + jitter <= 2 days and a tick >= 0.1 ms a packet is due at most ~1.7e9 ticks after it was sent,
# and at >= 1 bit/s a sender's backlog after the longest run (1e7 ticks of 1 MiB batches) is ~8.4e13 s, i.e.
# ~8.4e17 ticks: every due tick fits the int64 tick counter (9.2e18).
MAX_DELAY_US = 86_400e6  # one day
MIN_TICK_S, MAX_TICK_S = 1e-4, 3600.0  # 0.1 ms .. one hour
MIN_BANDWIDTH_BPS = 1.0


@dataclass(frozen=True)
class RadioProfile:
    """The emulated radio. Field names follow CORE's WLAN parameters (docs/radio.md maps them one to one).

    Attributes:
        name: A label recorded with the run (a shipped profile's name, or where a file came from).
        range_px: CORE ``range`` (basic range) or ``max-range`` (CORE 9 wireless), canvas pixels.
        loss: CORE ``error`` / 100 (basic range) or ``loss`` / 100 (CORE 9 wireless): per-receiver loss
            probability; for ``gilbert`` the long-run loss rate.
        delay_us: CORE ``delay``, microseconds, at most one day (:data:`MAX_DELAY_US`).
        bandwidth_bps: CORE ``bandwidth``, bits per second, at least 1 (``inf``: no serialisation time,
            CORE's 0).
        jitter_us: CORE ``jitter``: uniform +-jitter on the delay, microseconds, at most one day.
        tick_s: The lockstep tick's length in seconds, to turn latency into ticks: 0.1 ms to one hour.
        loss_model: ``range``, ``wireless``, ``gilbert`` or ``walls`` (netem.models).
        loss_range_px: ``wireless``: CORE 9's ``loss-range``, where the ramp starts; None = 0.75 x range_px.
        loss_factor: ``wireless``: CORE 9's ``loss-factor``, the ramp's loss at max-range (x 100%).
        burst_len: ``gilbert``: mean burst length L, packets (mean sojourn in the bad state).
        wall_loss: ``walls``: per-wall loss q, P(deliver) = (1 - loss) (1 - q) ** walls.
    """

    name: str = "paper"
    range_px: float = 1500.0
    loss: float = 0.0
    delay_us: float = 0.2
    bandwidth_bps: float = 54e6
    jitter_us: float = 0.0
    tick_s: float = 0.5
    loss_model: str = "range"
    loss_range_px: float | None = None
    loss_factor: float = 1.0
    burst_len: float = 4.0
    wall_loss: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"loss must be in [0, 1], got {self.loss}")
        if not 0 <= self.range_px < math.inf:
            raise ValueError(f"range must be a finite number >= 0, got {self.range_px}")
        if not self.bandwidth_bps >= MIN_BANDWIDTH_BPS:
            raise ValueError(f"bandwidth must be at least {MIN_BANDWIDTH_BPS:g} bit/s (inf: no limit), "
                             f"got {self.bandwidth_bps:g}")
        if not MIN_TICK_S <= self.tick_s <= MAX_TICK_S:
            raise ValueError(f"tick must be between {MIN_TICK_S * 1e3:g} ms and {MAX_TICK_S * 1e3:g} ms "
                             f"(one hour), got {self.tick_s * 1e3:g} ms")
        for what, value in (("delay", self.delay_us), ("jitter", self.jitter_us)):
            if not 0 <= value <= MAX_DELAY_US:
                raise ValueError(f"{what} must be between 0 and {MAX_DELAY_US:.0f} us (one day), "
                                 f"got {value:g} us")
        if self.loss_model not in LOSS_MODELS:
            raise ValueError(f"unknown loss model {self.loss_model!r} (choose from {', '.join(LOSS_MODELS)})")
        if self.loss_range_px is not None and not 0 <= self.loss_range_px < math.inf:
            raise ValueError(f"loss range must be a finite number >= 0, got {self.loss_range_px}")
        if not 0 <= self.loss_factor < math.inf:
            raise ValueError(f"loss factor must be a finite number >= 0, got {self.loss_factor}")
        if not 1 <= self.burst_len < math.inf:
            raise ValueError(f"burst length must be a finite number >= 1 (packets), got {self.burst_len}")
        if not 0.0 <= self.wall_loss <= 1.0:
            raise ValueError(f"wall loss must be in [0, 1], got {self.wall_loss}")
        if self.loss_model == "gilbert" and self.loss < 1 and self.loss > self.burst_len * (1 - self.loss):
            # P(good -> bad) = p / (L (1 - p)) must be a probability.
            raise ValueError(f"gilbert: loss {self.loss:g} needs burst length >= p / (1 - p) = "
                             f"{self.loss / (1 - self.loss):.4g}, got {self.burst_len:g}")

    def to_dict(self) -> dict:
        return asdict(self)


PROFILES = {
    # The paper's CORE setup: 0.2 us, 54 Mbps, range/loss from the flags.
    "paper": RadioProfile(name="paper"),
    # The reference scenario file shared/core/maze.xml: delay 20000 us.
    "maze-xml": RadioProfile(name="maze-xml", delay_us=20000.0),
}


def make_model(profile: RadioProfile, n_robots: int, walls: np.ndarray | None = None) -> LossModel:
    """The loss model a profile selects.

    Raises:
        ValueError: The ``walls`` model without walls.
    """
    p = profile
    if p.loss_model == "wireless":
        return WirelessLoss(p.range_px, p.loss, p.loss_range_px, p.loss_factor)
    if p.loss_model == "gilbert":
        return GilbertLoss(n_robots, p.range_px, p.loss, p.burst_len)
    if p.loss_model == "walls":
        if walls is None:
            raise ValueError("the walls loss model needs the maze's walls (netem --maze)")
        return WallLoss(p.range_px, p.loss, p.wall_loss, walls)
    return LossModel(p.range_px, p.loss)


def _sender_range2(ranges: Sequence[float], n_robots: int, profile: RadioProfile) -> np.ndarray:
    """Squared per-sender ranges, checked."""
    r = np.asarray(ranges, dtype=float)
    if r.shape != (n_robots,):
        raise ValueError(f"ranges must give one range per robot ({n_robots}), got shape {r.shape}")
    if not np.all((r >= 0) & np.isfinite(r)):
        raise ValueError("every range must be a finite number >= 0")
    if profile.loss_model == "wireless":
        # CORE 9's ramp hangs on one max-range and loss-range; per-robot ranges would need per-robot ramps.
        raise ValueError("per-robot ranges are defined for the range, gilbert and walls loss models, "
                         "not wireless")
    # The same arithmetic as LossModel's range2 = range_px ** 2, so equal ranges decide equal links.
    return np.array([float(v) ** 2 for v in r])


class Radio:
    """Delivery decisions for one episode. Deterministic given the profile and the rng.

    Per tick the work is vectorised over (message, receiver) pairs: 64 robots broadcasting every tick make
    4,032 pairs a tick, too many for a Python loop on the tick's critical path.
    """

    def __init__(self, n_robots: int, profile: RadioProfile, rng: np.random.Generator,
                 walls: np.ndarray | None = None, ranges: Sequence[float] | None = None) -> None:
        """Args:
            n_robots: Team size; robots are 0..n_robots-1.
            profile: The radio.
            rng: netem's own stream (swarm.seeding.NETEM).
            walls: The maze's uint8 (H, W) wall bitmask; needed by the ``walls`` loss model only.
            ranges: Each robot's transmit range in px (heterogeneous teams, swarm.team), or None: every robot
                has the profile's range, CORE's one symmetric range (the default behaviour and code path).

        Raises:
            ValueError: The ``walls`` model without walls; ``ranges`` of the wrong length, negative or not
                finite, or given with the ``wireless`` model.
        """
        self.n = n_robots
        self.profile = profile
        self.rng = rng
        self.model = make_model(profile, n_robots, walls)
        self._range2 = None if ranges is None else _sender_range2(ranges, n_robots, profile)
        self._width = 0 if walls is None else int(np.shape(walls)[1])
        self._busy_until = np.zeros(n_robots)  # seconds: when each sender's FIFO drains
        # due tick -> [(receivers as a bool row over the team, source, payload, how many receivers)], appended
        # in (sent tick, source, seq) order
        self._pending: dict[int, list[tuple[np.ndarray, int, bytes, int]]] = defaultdict(list)
        # per-link counters [src, counter, dst], counters in COUNTERS order: one array, so that a tick updates
        # all four with one operation, laid out so that a sender's row is contiguous
        self._counts = np.zeros((n_robots, len(COUNTERS), n_robots), dtype=np.int64)
        self._bytes = np.zeros((n_robots, len(COUNTERS), n_robots), dtype=np.int64)
        self.totals = {f"msgs_{c}": 0 for c in REPORTED} | {f"bytes_{c}": 0 for c in REPORTED}
        self.totals |= {"msgs_tx": 0, "bytes_tx": 0}
        self.last_links = np.zeros((n_robots, n_robots), dtype=np.uint8)
        # The counts of the tick being stepped: submit(t) opens them (sent and dropped), deliveries(t + 1)
        # adds what arrives; submit returns this dict, so the caller's row shows both (see submit).
        self.tick_counts: dict[str, int] = dict.fromkeys(self.totals, 0)

    def _due_ticks(self, t: int, src: np.ndarray, first: np.ndarray, size: np.ndarray, jitter_s: np.ndarray
                   ) -> np.ndarray:
        """Due tick of every message: each sender's FIFO serialises its packets in order, backlog carried.

        A sender's packets depend on each other (each starts when the previous one is on the air), different
        senders' do not: handle the j-th packet of every sender at once, one round per packet of the busiest.
        """
        p = self.profile
        m = len(src)
        now = t * p.tick_s
        if len(first) == m:  # one packet per sender (the usual tick): one round, every row
            rounds = [np.arange(m)]
        else:
            rank = np.arange(m) - np.repeat(first, np.diff(np.append(first, m)))
            rounds = [np.flatnonzero(rank == j) for j in range(int(rank.max()) + 1)]
        due = np.empty(m, dtype=np.int64)
        for rows in rounds:
            s = src[rows]
            start = np.maximum(now, self._busy_until[s])
            done = start + size[rows] * 8.0 / p.bandwidth_bps
            self._busy_until[s] = done
            latency = done - now + np.maximum(0.0, p.delay_us * 1e-6 + jitter_s[rows])
            due[rows] = t + np.maximum(1, np.ceil(latency / p.tick_s - 1e-9)).astype(np.int64)
        return due

    def submit(self, t: int, cells: dict[int, tuple[int, int]], batches: dict[int, list[tuple[int, bytes]]]
               ) -> dict[str, int]:
        """Decide every delivery of the batches sent at tick t.

        Args:
            t: the tick the batches were sent at.
            cells: live robots and their cells at tick t (senders and receivers must be live).
            batches: sender -> [(destination or BROADCAST, payload)], in the sender's order.

        Returns:
            This tick's counts (the same keys as :attr:`totals`, :attr:`tick_counts`): what was sent at t
            and dropped, and (added by the next :meth:`deliveries` call, for tick t + 1) what arrived. So in
            the lockstep order of world and the simulator (submit t, then deliveries t + 1) the dict holds,
            once both ran, the tick's sent, dropped and delivered packets; ``msgs_in_flight`` is the change of
            the number in flight (sent and not lost, minus arrived).
        """
        n, p = self.n, self.profile
        msgs = [(src, dst, payload)
                for src in sorted(batches) if src in cells for dst, payload in batches[src]]
        tick = self.tick_counts = dict.fromkeys(self.totals, 0)
        m = len(msgs)
        self.last_links = np.zeros((n, n), dtype=np.uint8)
        if m == 0:
            return tick
        src = np.array([s for s, _, _ in msgs], dtype=np.int64)
        dst = np.array([d for _, d, _ in msgs], dtype=np.int64)
        size = np.array([len(b) for _, _, b in msgs], dtype=np.int64)
        jitter = self.rng.uniform(-p.jitter_us, p.jitter_us, m) * 1e-6 if p.jitter_us else np.zeros(m)
        # One draw per potential receiver of the whole team, whatever the range or who is alive: the loss
        # stream then does not shift when range or liveness change.
        draws = self.rng.random((m, n))
        ks = np.array(list(cells), dtype=np.int64)
        cx, cy = np.array(list(cells.values()), dtype=np.int64).reshape(len(cells), 2).T
        live = np.zeros(n, dtype=bool)
        live[ks] = True
        px, py = np.zeros(n), np.zeros(n)
        # swarm.grid.cell_to_px, vectorised (exact: integers in px)
        px[ks] = CANVAS_ORIGIN_PX[0] + CELL_PX[0] * cx
        py[ks] = CANVAS_ORIGIN_PX[1] + CELL_PX[1] * cy
        cell_of = np.full(n, -1, dtype=np.int64)
        cell_of[ks] = cy * self._width + cx
        # Messages come grouped by sender (src is non-decreasing). The usual tick has one message per sender,
        # and with a whole team talking, senders == 0..n-1: rows of the link tables are then plain views.
        first = np.flatnonzero(np.concatenate(([True], src[1:] != src[:-1])))
        senders = src[first]
        one_each = len(first) == m
        everyone = one_each and m == n  # sorted, distinct and n of them: exactly 0..n-1
        # Intended receivers: every other live robot for a broadcast, the addressee (if live) otherwise.
        receivers = np.empty((m, n), dtype=bool)
        receivers[:] = live
        uni = np.flatnonzero(dst != BROADCAST)
        if len(uni):
            receivers[uni] &= np.arange(n)[None, :] == dst[uni, None]
        receivers[np.arange(m), src] = False
        dx, dy = px[:, None] - px[None, :], py[:, None] - py[None, :]
        d2 = dx * dx + dy * dy  # pairwise once, then one row per message
        if not everyone:
            d2 = d2[src]
        # Per-sender range, an extension of CORE (whose basic range WLAN links a pair iff d <= its one range,
        # the same both ways): with ranges, s -> d is a link iff d <= range of s, so links may be one-way.
        in_range = self.model.in_range(d2) if self._range2 is None else d2 <= self._range2[src][:, None]
        reached = receivers & in_range
        lost = self.model.lost(draws, src, d2, cell_of, reached)
        out_of_range = receivers > in_range  # receivers & ~in_range
        lost &= reached  # the pairs dropped by loss (only reached pairs' outcomes count)
        delivered = reached > lost  # reached & ~lost
        # This tick's state of each directed link, for the recording: delivered beats lost beats out of range
        # (the three sets are disjoint, so the sum is the code).
        codes = delivered.view(np.uint8) * np.uint8(LINK_DELIVERED)
        codes += lost.view(np.uint8) * np.uint8(LINK_LOST)
        codes += out_of_range.view(np.uint8) * np.uint8(LINK_OUT_OF_RANGE)
        # The link tables [src, counter, dst], COUNTERS order: sent, delivered, dropped_range, dropped_loss.
        # Delivered is not touched here: a packet counts as delivered when deliveries() hands it over.
        per_counter = ((_SENT, receivers), (_RANGE, out_of_range), (_LOSS, lost))
        if everyone:
            self.last_links = codes
            for c, mask in per_counter:
                self._counts[:, c] += mask
                self._bytes[:, c] += mask * size[:, None]
        elif one_each:
            self.last_links[senders] = codes
            for c, mask in per_counter:
                self._counts[senders, c] += mask
                self._bytes[senders, c] += mask * size[:, None]
        else:  # sum each sender's rows first (np.add.at would be several times slower)
            self.last_links[senders] = np.maximum.reduceat(codes, first, axis=0)
            for c, mask in per_counter:
                self._counts[senders, c] += np.add.reduceat(mask, first, axis=0, dtype=np.int64)
                self._bytes[senders, c] += np.add.reduceat(mask * size[:, None], first, axis=0)
        scheduled = np.count_nonzero(delivered, axis=1)
        for name, per_message in (("sent", np.count_nonzero(receivers, axis=1)),
                                  ("dropped_range", np.count_nonzero(out_of_range, axis=1)),
                                  ("dropped_loss", np.count_nonzero(lost, axis=1)), ("in_flight", scheduled)):
            tick[f"msgs_{name}"], tick[f"bytes_{name}"] = int(per_message.sum()), int(per_message @ size)
        tick["msgs_tx"], tick["bytes_tx"] = m, int(size.sum())
        due = self._due_ticks(t, src, first, size, jitter).tolist()
        pending = self._pending
        for i, got in enumerate(scheduled.tolist()):
            if got:
                pending[due[i]].append((delivered[i], msgs[i][0], msgs[i][2], got))
        for key, v in tick.items():
            self.totals[key] += v
        return tick

    def deliveries(self, t: int, live: set[int] | None = None) -> dict[int, list[tuple[int, bytes]]]:
        """Pop the messages due at tick t: receiver -> [(source, payload)], by (sent tick, source, seq).

        Each one handed over counts as delivered now (in :attr:`totals`, the link table and the open
        :attr:`tick_counts`); one whose receiver is not in ``live`` is not handed over and stays in flight.
        """
        items, index = self._due(t, live)
        out: dict[int, list[tuple[int, bytes]]] = defaultdict(list)
        if index and isinstance(next(iter(index.values())), np.ndarray):
            # A large team's tens of thousands of (message, receiver) pairs: one masked gather per receiver
            # from an array of the messages themselves (the same tuple objects), not one lookup per pair.
            table = np.fromiter(items, dtype=object, count=len(items))
            for k, got in index.items():
                out[k] = table[got].tolist()
        else:
            for k, got in index.items():
                out[k] = list(map(items.__getitem__, got))
        return out

    def due(self, t: int, live: set[int] | None = None
            ) -> tuple[list[tuple[int, bytes]], dict[int, list[int]]]:
        """Pop the messages due at tick t, as :meth:`deliveries` does (and counted as it counts them), without
        a copy per receiver.

        Returns:
            The messages [(source, payload)] in delivery order, and receiver -> the indices of its messages
            in that order: ``deliveries(t, live)[k] == [items[i] for i in index[k]]`` (a receiver that gets
            nothing has no entry).
        """
        items, index = self._due(t, live)
        for k, got in index.items():
            if isinstance(got, np.ndarray):
                index[k] = np.flatnonzero(got).tolist()
        return items, index

    def _due(self, t: int, live: set[int] | None) -> tuple[list[tuple[int, bytes]], dict]:
        """:meth:`due`, with each receiver's messages as a list of indices (a few pairs) or as a bool row over
        the messages (many)."""
        pending = self._pending.pop(t, [])
        pairs = sum(got for _, _, _, got in pending)
        if pairs >= VECTOR_DUE_PAIRS:
            index, msgs, nbytes = self._hand_over_vectorised(pending, live)
        else:
            index, msgs, nbytes = self._hand_over_loop(pending, live)
        for counts in (self.totals, self.tick_counts):
            counts["msgs_delivered"] += msgs
            counts["bytes_delivered"] += nbytes
            counts["msgs_in_flight"] -= msgs
            counts["bytes_in_flight"] -= nbytes
        return [(src, payload) for _, src, payload, _ in pending], index

    def _count_delivered(self, pair_src, pair_dst, pair_size) -> None:
        """The link table's delivered counts, all pairs at once (a pair may repeat: bincount adds)."""
        n = self.n
        flat = np.asarray(pair_src, dtype=np.int64) * n + np.asarray(pair_dst, dtype=np.int64)
        self._counts[:, _DELIVERED, :] += np.bincount(flat, minlength=n * n).reshape(n, n)
        self._bytes[:, _DELIVERED, :] += np.bincount(flat, weights=pair_size, minlength=n * n).reshape(
            n, n).astype(np.int64)  # float sums of integers below 2**53: exact

    def _hand_over_loop(self, pending, live: set[int] | None) -> tuple[dict[int, list[int]], int, int]:
        """:meth:`due`'s hand-over one pair at a time: cheapest for a few pairs (a small team)."""
        index: dict[int, list[int]] = defaultdict(list)
        pair_src: list[int] = []  # one entry per (message, receiver) handed over
        pair_dst: list[int] = []
        pair_size: list[int] = []
        for i, (mask, src, payload, _) in enumerate(pending):
            ks = np.flatnonzero(mask).tolist()
            got = ks if live is None else [k for k in ks if k in live]
            for k in got:
                index[k].append(i)
            pair_src += [src] * len(got)
            pair_dst += got
            pair_size += [len(payload)] * len(got)
        msgs, nbytes = len(pair_dst), sum(pair_size)
        if msgs:
            self._count_delivered(pair_src, pair_dst, pair_size)
        return index, msgs, nbytes

    def _hand_over_vectorised(self, pending, live: set[int] | None) -> tuple[dict[int, np.ndarray], int, int]:
        """:meth:`_hand_over_loop`'s result (each receiver's messages as a bool row over them), to the bit and
        with the receivers in the same (first-seen) order, from a few array operations over all (message,
        receiver) pairs: a large team's thousands of pairs a tick cost milliseconds one by one."""
        n = self.n
        index: dict[int, np.ndarray] = defaultdict(list)
        if not pending:
            return index, 0, 0
        got = np.stack([mask for mask, _, _, _ in pending])  # [message, receiver]
        if live is not None:
            alive = np.zeros(n, dtype=bool)
            alive[[k for k in live if 0 <= k < n]] = True
            got &= alive
        per_message = np.count_nonzero(got, axis=1)
        msgs = int(per_message.sum())
        if msgs == 0:
            return index, 0, 0
        src = np.array([s for _, s, _, _ in pending], dtype=np.int64)
        size = np.array([len(payload) for _, _, payload, _ in pending], dtype=np.int64)
        if len(np.unique(src)) == len(src):  # one message per sender due (the usual tick): plain rows
            self._counts[src, _DELIVERED] += got
            self._bytes[src, _DELIVERED] += got * size[:, None]
        else:
            np.add.at(self._counts[:, _DELIVERED], src, got.astype(np.int64))
            np.add.at(self._bytes[:, _DELIVERED], src, got * size[:, None])
        # Each receiver's messages in message order, and the receivers in the order the loop meets them: by
        # the first message each gets, then by id (a message's receivers go in id order).
        by_receiver = np.ascontiguousarray(got.T)
        receivers = np.flatnonzero(by_receiver.any(axis=1))
        firsts = by_receiver[receivers].argmax(axis=1)
        for k in receivers[np.lexsort((receivers, firsts))].tolist():
            index[k] = by_receiver[k]
        return index, msgs, int(per_message @ size)

    def link_table(self) -> list[dict]:
        """Per-link statistics, one dict per (src, dst) pair that carried anything: the COUNTERS and
        ``in_flight``, in messages and in bytes (sent = delivered + dropped_range + dropped_loss
        + in_flight)."""
        # Read out with one fancy index per table, not 8 scalar reads per pair: a large team has N (N - 1)
        # pairs (16,256 at 128 robots), and world waits for this table at the end of every episode.
        src, dst = np.nonzero(self._counts[:, _SENT])
        msgs, nbytes = self._counts[src, :, dst], self._bytes[src, :, dst]  # (pairs, counter)
        in_flight = (msgs[:, 0] - msgs[:, 1:].sum(axis=1)).tolist()
        bytes_in_flight = (nbytes[:, 0] - nbytes[:, 1:].sum(axis=1)).tolist()
        byte_names = [f"bytes_{c}" for c in COUNTERS]
        rows = []
        for s, d, m, b, f, fb in zip(src.tolist(), dst.tolist(), msgs.tolist(), nbytes.tolist(), in_flight,
                                     bytes_in_flight):
            row = {"src": s, "dst": d, **dict(zip(COUNTERS, m)), **dict(zip(byte_names, b))}
            row["in_flight"], row["bytes_in_flight"] = f, fb
            rows.append(row)
        return rows
