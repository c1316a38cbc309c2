"""netem's Radio as it was before its tick was rewritten for large teams (a frozen copy of submit, deliveries
and the vectorised hand-over): the reference that tests/test_sim_scale_radio.py compares the current code with,
decision for decision and counter for counter."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

import netem.core as core
from netem.core import COUNTERS, Radio
from swarm.grid import BROADCAST, CANVAS_ORIGIN_PX, CELL_PX
from swarm.protocol import LINK_DELIVERED, LINK_LOST, LINK_OUT_OF_RANGE


class ReferenceRadio(Radio):
    """Radio with the earlier per-tick code (same state, same rng draws)."""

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
        ids = np.arange(n)
        receivers = live[None, :] & ((dst == BROADCAST)[:, None] | (ids[None, :] == dst[:, None]))
        receivers &= ids[None, :] != src[:, None]
        dx, dy = px[:, None] - px[None, :], py[:, None] - py[None, :]
        d2 = (dx * dx + dy * dy)[src]  # pairwise once, then one row per message
        # Per-sender range, an extension of CORE (whose basic range WLAN links a pair iff d <= its one range,
        # the same both ways): with ranges, s -> d is a link iff d <= range of s, so links may be one-way.
        in_range = self.model.in_range(d2) if self._range2 is None else d2 <= self._range2[src][:, None]
        lost = self.model.lost(draws, src, d2, cell_of, receivers & in_range)
        reached = receivers & in_range
        delivered = reached & ~lost
        # [message, counter, receiver], COUNTERS order: sent, delivered, dropped_range, dropped_loss.
        # Delivered stays zero here: a packet counts as delivered when deliveries() hands it over.
        nothing = np.zeros_like(receivers)
        counts = np.stack([receivers, nothing, receivers & ~in_range, reached & lost], axis=1)
        # This tick's state of each directed link, for the recording: delivered beats lost beats out of range.
        codes = (LINK_DELIVERED * delivered + LINK_LOST * (reached & lost)
                 + LINK_OUT_OF_RANGE * (receivers & ~in_range)).astype(np.uint8)
        np.maximum.at(self.last_links, src, codes)
        counts = counts.astype(np.int64)
        nbytes = counts * size[:, None, None]
        # Messages come grouped by sender. One message per sender (the usual tick) adds its rows as they are;
        # otherwise sum each sender's rows first (np.add.at would be several times slower).
        first = np.flatnonzero(np.concatenate(([True], src[1:] != src[:-1])))
        senders = src[first]
        if len(first) == m:
            self._counts[senders] += counts
            self._bytes[senders] += nbytes
        else:
            self._counts[senders] += np.add.reduceat(counts, first, axis=0)
            self._bytes[senders] += np.add.reduceat(nbytes, first, axis=0)
        for c, msgs_c, bytes_c in zip(COUNTERS, counts.sum(axis=(0, 2)), nbytes.sum(axis=(0, 2))):
            tick[f"msgs_{c}"], tick[f"bytes_{c}"] = int(msgs_c), int(bytes_c)
        scheduled = delivered.sum(axis=1)
        tick["msgs_in_flight"], tick["bytes_in_flight"] = int(scheduled.sum()), int((scheduled * size).sum())
        tick["msgs_tx"], tick["bytes_tx"] = m, int(size.sum())
        due = self._due_ticks(t, src, first, size, jitter).tolist()
        rows, cols = np.nonzero(delivered)
        bounds = np.searchsorted(rows, np.arange(m + 1)).tolist()  # message i's receivers: cols[a:b]
        for i, (a, b) in enumerate(zip(bounds, bounds[1:])):
            if b > a:
                self._pending[due[i]].append((cols[a:b], msgs[i][0], msgs[i][2]))
        for key, v in tick.items():
            self.totals[key] += v
        return tick

    def deliveries(self, t: int, live: set[int] | None = None) -> dict[int, list[tuple[int, bytes]]]:
        """Pop the messages due at tick t: receiver -> [(source, payload)], by (sent tick, source, seq).

        Each one handed over counts as delivered now (in :attr:`totals`, the link table and the open
        :attr:`tick_counts`); one whose receiver is not in ``live`` is not handed over and stays in flight.
        """
        items, index = self.due(t, live)
        out: dict[int, list[tuple[int, bytes]]] = defaultdict(list)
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
        pending = self._pending.pop(t, [])
        pairs = sum(len(ks) for ks, _, _ in pending)
        if pairs >= core.VECTOR_DUE_PAIRS:
            index, msgs, nbytes = self._hand_over_vectorised(pending, live)
        else:
            index, msgs, nbytes = self._hand_over_loop(pending, live)
        for counts in (self.totals, self.tick_counts):
            counts["msgs_delivered"] += msgs
            counts["bytes_delivered"] += nbytes
            counts["msgs_in_flight"] -= msgs
            counts["bytes_in_flight"] -= nbytes
        return [(src, payload) for _, src, payload in pending], index

    def _count_delivered(self, pair_src, pair_dst, pair_size) -> None:
        """The link table's delivered counts, all pairs at once (a pair may repeat: bincount adds)."""
        n = self.n
        flat = np.asarray(pair_src, dtype=np.int64) * n + np.asarray(pair_dst, dtype=np.int64)
        self._counts[:, core._DELIVERED, :] += np.bincount(flat, minlength=n * n).reshape(n, n)
        self._bytes[:, core._DELIVERED, :] += np.bincount(flat, weights=pair_size, minlength=n * n).reshape(
            n, n).astype(np.int64)  # float sums of integers below 2**53: exact

    def _hand_over_loop(self, pending, live: set[int] | None) -> tuple[dict[int, list[int]], int, int]:
        """:meth:`due`'s hand-over one pair at a time: cheapest for a few pairs (a small team)."""
        index: dict[int, list[int]] = defaultdict(list)
        pair_src: list[int] = []  # one entry per (message, receiver) handed over
        pair_dst: list[int] = []
        pair_size: list[int] = []
        for i, (ks, src, payload) in enumerate(pending):
            got = ks.tolist() if live is None else [k for k in ks.tolist() if k in live]
            for k in got:
                index[k].append(i)
            pair_src += [src] * len(got)
            pair_dst += got
            pair_size += [len(payload)] * len(got)
        msgs, nbytes = len(pair_dst), sum(pair_size)
        if msgs:
            self._count_delivered(pair_src, pair_dst, pair_size)
        return index, msgs, nbytes

    def _hand_over_vectorised(self, pending, live: set[int] | None) -> tuple[dict[int, list[int]], int, int]:
        """:meth:`_hand_over_loop`'s result, to the bit and with the receivers in the same (first-seen) order,
        from a few array operations over all (message, receiver) pairs: a large team's thousands of pairs a
        tick cost milliseconds one by one."""
        n = self.n
        index: dict[int, list[int]] = defaultdict(list)
        if not pending:
            return index, 0, 0
        rcv = np.concatenate([ks for ks, _, _ in pending]).astype(np.int64, copy=False)
        msg = np.repeat(np.arange(len(pending)), [len(ks) for ks, _, _ in pending])
        if live is not None:
            alive = np.zeros(n, dtype=bool)
            alive[[k for k in live if 0 <= k < n]] = True
            keep = alive[rcv]
            rcv, msg = rcv[keep], msg[keep]
        if len(rcv) == 0:
            return index, 0, 0
        pair_size = np.array([len(payload) for _, _, payload in pending], dtype=np.int64)[msg]
        self._count_delivered(np.array([src for _, src, _ in pending], dtype=np.int64)[msg], rcv, pair_size)
        # Group the pairs by receiver, each group in message order (a stable sort), and list the receivers in
        # the order the loop meets them: by where each first appears.
        order = np.argsort(rcv, kind="stable")
        by_receiver = rcv[order]
        starts = np.flatnonzero(np.concatenate(([True], by_receiver[1:] != by_receiver[:-1])))
        ends = np.append(starts[1:], len(order)).tolist()
        msgs_sorted = msg[order].tolist()
        receivers = by_receiver[starts].tolist()
        for g in np.argsort(order[starts], kind="stable").tolist():
            a = starts[g]
            index[receivers[g]] = msgs_sorted[a:ends[g]]
        return index, len(rcv), int(pair_size.sum())
