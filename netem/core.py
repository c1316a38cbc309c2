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


@dataclass
class LinkStats:
    sent: int = 0
    delivered: int = 0
    dropped_range: int = 0
    dropped_loss: int = 0
    bytes_sent: int = 0
    bytes_delivered: int = 0
    bytes_dropped_range: int = 0
    bytes_dropped_loss: int = 0


class Radio:
    """Delivery decisions for one episode. Deterministic given the profile and the rng."""

    def __init__(self, n_robots: int, profile: RadioProfile, rng: np.random.Generator) -> None:
        self.n = n_robots
        self.profile = profile
        self.rng = rng
        self._busy_until = np.zeros(n_robots)  # seconds: when each sender's FIFO drains
        self._pending: dict[int, list[tuple[int, int, int, int, bytes]]] = defaultdict(list)
        self.links: dict[tuple[int, int], LinkStats] = defaultdict(LinkStats)
        self.totals = {f"msgs_{c}": 0 for c in COUNTERS} | {f"bytes_{c}": 0 for c in COUNTERS}
        self.totals |= {"msgs_tx": 0, "bytes_tx": 0}

    def _due_tick(self, t: int, src: int, size: int) -> int:
        p = self.profile
        now = t * p.tick_s
        start = max(now, self._busy_until[src])
        done = start + size * 8.0 / p.bandwidth_bps
        self._busy_until[src] = done
        jitter = self.rng.uniform(-p.jitter_us, p.jitter_us) * 1e-6 if p.jitter_us else 0.0
        latency = done - now + max(0.0, p.delay_us * 1e-6 + jitter)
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
        tick = dict.fromkeys(self.totals, 0)
        live = sorted(cells)
        px = {k: cell_to_px(*cells[k]) for k in live}
        r2 = self.profile.range_px ** 2
        loss = self.profile.loss
        for src in sorted(batches):
            if src not in cells:
                continue
            for seq, (dst, payload) in enumerate(batches[src]):
                size = len(payload)
                tick["msgs_tx"] += 1
                tick["bytes_tx"] += size
                due = self._due_tick(t, src, size)
                # One draw per potential receiver of the whole team, in id order, whatever the range or who is
                # alive: the loss stream then does not shift when range or liveness change.
                draws = self.rng.random(self.n)
                receivers = [k for k in live if k != src] if dst == BROADCAST else (
                    [dst] if dst in cells and dst != src else [])
                sx, sy = px[src]
                for k in receivers:
                    kx, ky = px[k]
                    if (kx - sx) ** 2 + (ky - sy) ** 2 > r2:
                        outcome = "dropped_range"
                    elif draws[k] < loss:
                        outcome = "dropped_loss"
                    else:
                        outcome = "delivered"
                        self._pending[due].append((t, src, seq, k, payload))
                    link = self.links[(src, k)]
                    link.sent += 1
                    link.bytes_sent += size
                    setattr(link, outcome, getattr(link, outcome) + 1)
                    setattr(link, f"bytes_{outcome}", getattr(link, f"bytes_{outcome}") + size)
                    tick["msgs_sent"] += 1
                    tick["bytes_sent"] += size
                    tick[f"msgs_{outcome}"] += 1
                    tick[f"bytes_{outcome}"] += size
        for key, v in tick.items():
            self.totals[key] += v
        return tick

    def deliveries(self, t: int, live: set[int] | None = None) -> dict[int, list[tuple[int, bytes]]]:
        """Pop the messages due at tick t: receiver -> [(source, payload)] ordered by (sent tick, source, seq)."""
        out: dict[int, list[tuple[int, bytes]]] = defaultdict(list)
        for sent_t, src, seq, k, payload in sorted(self._pending.pop(t, []), key=lambda m: m[:4]):
            if live is None or k in live:
                out[k].append((src, payload))
        return out

    def link_table(self) -> list[dict]:
        """Per-link statistics, one dict per (src, dst) pair that carried anything."""
        return [{"src": s, "dst": d, **asdict(st)} for (s, d), st in sorted(self.links.items())]
