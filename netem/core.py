"""netem's pure logic: which radio message reaches whom, when, and what it cost.

It mirrors CORE's WLAN "basic range" model (DESIGN section 4):

* positions are CORE canvas pixels: cell (x, y) sits at (42 + 72 x, 25 + 48 y);
* a link exists iff the Euclidean distance <= range (equality links);
* every receiver drops every packet independently with probability ``loss`` (CORE 4.8 applies netem per
  receiving interface), drawn from netem's own seeded stream;
* latency = queueing behind the sender's earlier packets (one FIFO per sender, serialisation
  bytes * 8 / bandwidth, the backlog carries over ticks) + delay + jitter; in lockstep a packet sent at
  tick t is delivered at tick t + max(1, ceil(latency / tick_s)).

Counting: every (message, intended receiver) pair is counted exactly once as delivered, dropped by range or
dropped by loss, so ``sent == delivered + dropped_range + dropped_loss`` holds per link and in total. A
broadcast's intended receivers are all other live robots. ``msgs_tx``/``bytes_tx`` count transmissions as the
robots put them on the air (one per broadcast).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass

import numpy as np

BROADCAST = -1
COUNTERS = ("sent", "delivered", "dropped_range", "dropped_loss")


def cell_to_px(x: int, y: int) -> tuple[float, float]:
    """CORE canvas position of a maze cell, as the reference code's CORE controller places nodes."""
    return 42.0 + 72.0 * x, 25.0 + 48.0 * y


@dataclass(frozen=True)
class RadioProfile:
    """The emulated radio. Field names follow CORE's WLAN parameters (see README, "The emulated radio")."""

    name: str = "paper"
    range_px: float = 1500.0
    loss: float = 0.0
    delay_us: float = 0.2
    bandwidth_bps: float = 54e6
    jitter_us: float = 0.0
    tick_s: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"loss must be in [0, 1], got {self.loss}")
        if self.range_px < 0:
            raise ValueError(f"range must be >= 0, got {self.range_px}")
        if self.bandwidth_bps <= 0 or self.tick_s <= 0 or self.delay_us < 0 or self.jitter_us < 0:
            raise ValueError("bandwidth and tick must be > 0, delay and jitter >= 0")

    def to_dict(self) -> dict:
        return asdict(self)


PROFILES = {
    # The paper's CORE setup: 0.2 us, 54 Mbps, range/loss from the flags.
    "paper": RadioProfile(name="paper"),
    # The reference scenario file shared/core/maze.xml: delay 20000 us.
    "maze-xml": RadioProfile(name="maze-xml", delay_us=20000.0),
}


class Radio:
    """Delivery decisions for one episode. Deterministic given the profile and the rng.

    Per tick the work is vectorised over (message, receiver) pairs: 64 robots broadcasting every tick make
    4,032 pairs a tick, too many for a Python loop on the tick's critical path.
    """

    def __init__(self, n_robots: int, profile: RadioProfile, rng: np.random.Generator) -> None:
        self.n = n_robots
        self.profile = profile
        self.rng = rng
        self._busy_until = [0.0] * n_robots  # seconds: when each sender's FIFO drains
        # due tick -> [(receivers, source, payload)], appended in (sent tick, source, seq) order
        self._pending: dict[int, list[tuple[np.ndarray, int, bytes]]] = defaultdict(list)
        # per-link counters, [src, dst]
        self._links = {c: np.zeros((n_robots, n_robots), dtype=np.int64) for c in COUNTERS}
        self._link_bytes = {c: np.zeros((n_robots, n_robots), dtype=np.int64) for c in COUNTERS}
        self.totals = {f"msgs_{c}": 0 for c in COUNTERS} | {f"bytes_{c}": 0 for c in COUNTERS}
        self.totals |= {"msgs_tx": 0, "bytes_tx": 0}

    def _due_tick(self, t: int, src: int, size: int, jitter_s: float) -> int:
        p = self.profile
        now = t * p.tick_s
        start = max(now, self._busy_until[src])
        done = start + size * 8.0 / p.bandwidth_bps
        self._busy_until[src] = done
        latency = done - now + max(0.0, p.delay_us * 1e-6 + jitter_s)
        return t + max(1, math.ceil(latency / p.tick_s - 1e-9))

    def submit(self, t: int, cells: dict[int, tuple[int, int]], batches: dict[int, list[tuple[int, bytes]]]
               ) -> dict[str, int]:
        """Decide every delivery of the batches sent at tick t.

        Args:
            t: the tick the batches were sent at.
            cells: live robots and their cells at tick t (senders and receivers must be live).
            batches: sender -> [(destination or BROADCAST, payload)], in the sender's order.

        Returns:
            This tick's totals (the same keys as :attr:`totals`).
        """
        n, p = self.n, self.profile
        msgs = [(src, dst, payload) for src in sorted(batches) if src in cells for dst, payload in batches[src]]
        tick = dict.fromkeys(self.totals, 0)
        m = len(msgs)
        if m == 0:
            return tick
        src = np.fromiter((s for s, _, _ in msgs), dtype=np.int64, count=m)
        dst = np.fromiter((d for _, d, _ in msgs), dtype=np.int64, count=m)
        size = np.fromiter((len(b) for _, _, b in msgs), dtype=np.int64, count=m)
        jitter = self.rng.uniform(-p.jitter_us, p.jitter_us, m) * 1e-6 if p.jitter_us else np.zeros(m)
        # One draw per potential receiver of the whole team, whatever the range or who is alive: the loss
        # stream then does not shift when range or liveness change.
        draws = self.rng.random((m, n))
        live = np.zeros(n, dtype=bool)
        xy = np.zeros((n, 2))
        for k, (x, y) in cells.items():
            live[k] = True
            xy[k] = cell_to_px(x, y)
        ids = np.arange(n)
        receivers = np.where((dst == BROADCAST)[:, None], live[None, :], ids[None, :] == dst[:, None])
        receivers &= live[None, :] & (ids[None, :] != src[:, None])
        d2 = ((xy[src][:, None, :] - xy[None, :, :]) ** 2).sum(axis=2)
        in_range = d2 <= p.range_px ** 2
        lost = draws < p.loss
        outcome = {"sent": receivers, "dropped_range": receivers & ~in_range,
                   "dropped_loss": receivers & in_range & lost}
        outcome["delivered"] = receivers & in_range & ~lost
        for c, mask in outcome.items():
            counts = mask.astype(np.int64)
            np.add.at(self._links[c], src, counts)
            np.add.at(self._link_bytes[c], src, counts * size[:, None])
            tick[f"msgs_{c}"] = int(counts.sum())
            tick[f"bytes_{c}"] = int((counts.sum(axis=1) * size).sum())
        tick["msgs_tx"], tick["bytes_tx"] = m, int(size.sum())
        delivered = outcome["delivered"]
        for i, (s, _, payload) in enumerate(msgs):
            due = self._due_tick(t, s, int(size[i]), float(jitter[i]))
            ks = np.flatnonzero(delivered[i])
            if len(ks):
                self._pending[due].append((ks, s, payload))
        for key, v in tick.items():
            self.totals[key] += v
        return tick

    def deliveries(self, t: int, live: set[int] | None = None) -> dict[int, list[tuple[int, bytes]]]:
        """Pop the messages due at tick t: receiver -> [(source, payload)] ordered by (sent tick, source, seq)."""
        out: dict[int, list[tuple[int, bytes]]] = defaultdict(list)
        for ks, src, payload in self._pending.pop(t, []):
            item = (src, payload)
            for k in ks.tolist():
                if live is None or k in live:
                    out[k].append(item)
        return out

    def link_table(self) -> list[dict]:
        """Per-link statistics, one dict per (src, dst) pair that carried anything."""
        rows = []
        for s, d in zip(*np.nonzero(self._links["sent"])):
            row = {"src": int(s), "dst": int(d)}
            row |= {c: int(self._links[c][s, d]) for c in COUNTERS}
            row |= {f"bytes_{c}": int(self._link_bytes[c][s, d]) for c in COUNTERS}
            rows.append(row)
        return rows
