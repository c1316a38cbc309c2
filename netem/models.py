"""Loss models: which (message, potential receiver) pairs are in range, and which of those lose the packet.

Every model sees the same input, one uniform draw per (message, potential receiver of the whole team), drawn
by :class:`netem.core.Radio` before any model runs, and turns it into a decision with no further randomness.
This keeps three promises: a run is a pure function of its seed; the in-process simulator equals the
distributed runtime (both call the same code with the same draws); and the loss stream does not shift when the
range, the liveness of receivers or the loss model's parameters change (the same draws are merely compared with
other thresholds).

The models (``--loss-model``):

``range``
    CORE's ``basic_range`` WLAN: a link iff distance <= range; every in-range receiver loses every packet
    independently with probability ``loss`` (CORE's ``error`` / 100).
``wireless``
    CORE 9's ``wireless`` node (``core/nodes/wireless.py``, ``calc_link``): a link iff distance < max-range
    (strict, as CORE 9 unlinks at ``distance >= max_range``); the loss probability of a link is
    ``max(loss, min(1, loss_factor * max(0, d - loss_range) / (max_range - loss_range)))``: the initial loss up
    to ``loss_range``, then a linear ramp reaching ``loss_factor`` x 100% at max-range. Max-range is
    ``range_px``; ``loss_range_px`` defaults to 0.75 x range (CORE 9's defaults, 300 of 400 px).
``gilbert``
    Gilbert-Elliott bursty loss per directed link: a two-state Markov chain, good (delivers) and bad (loses),
    that steps once per packet the sender puts on the air. Mean bad sojourn ``burst_len`` = L packets
    (P(bad -> good) = 1/L), stationary loss rate ``loss`` = p (P(good -> bad) = p / (L (1 - p))). Range gating as
    ``range``.
``walls``
    ``range`` plus attenuation by the maze: each wall the straight line between the two robots' cell centres
    crosses passes the packet with probability 1 - ``wall_loss``, so P(deliver) = (1 - p) (1 - q) ** walls.
    Walls are counted exactly (integer grid traversal, :func:`walls_crossed`), cached per pair of cells.

Everything here is pure: no I/O, no clock, no randomness of its own.
"""

from __future__ import annotations

import numpy as np

from swarm.grid import E as _E
from swarm.grid import N as _N
from swarm.grid import S as _S
from swarm.grid import W as _W

LOSS_MODELS = ("range", "wireless", "gilbert", "walls")
# CORE 9 wireless node defaults: max-range 400 px, loss-range 300 px.
WIRELESS_LOSS_RANGE_RATIO = 0.75


class LossModel:
    """The ``range`` model and the interface every model implements.

    Args:
        range_px: Radio range in CORE canvas pixels.
        loss: Per-packet, per-receiver loss probability inside the range.
    """

    name = "range"

    def __init__(self, range_px: float, loss: float) -> None:
        self.range2 = range_px ** 2
        self.loss = loss

    def in_range(self, d2: np.ndarray) -> np.ndarray:
        """Which pairs have a link at all, given squared distances in px^2 (any shape)."""
        return d2 <= self.range2

    def lost(self, draws: np.ndarray, src: np.ndarray, d2: np.ndarray, cell_of: np.ndarray,
             need: np.ndarray) -> np.ndarray:
        """Which (message, receiver) pairs lose the packet.

        Args:
            draws: (m, n) uniform [0, 1) draws, one per message and potential receiver of the team.
            src: (m,) sender of each message, non-decreasing (messages come sorted by sender, in each
                sender's order).
            d2: (m, n) squared sender-receiver distances in px^2.
            cell_of: (n,) flat cell index y * W + x of each robot, -1 for a robot not live this tick.
            need: (m, n) the pairs whose outcome will be used (intended receiver and in range); a model may
                skip work elsewhere but must not let that change any used outcome.

        Returns:
            (m, n) bool, True where the packet is lost (only the ``need`` entries matter).
        """
        return draws < self.loss


class WirelessLoss(LossModel):
    """CORE 9's ``wireless`` distance ramp (see the module docstring).

    Args:
        range_px: CORE 9's max-range.
        loss: CORE 9's ``loss`` (initial loss) as a probability.
        loss_range_px: Where the ramp starts; None takes 0.75 x range_px.
        loss_factor: CORE 9's ``loss-factor``: the ramp's value at max-range, as a multiple of 100%.
    """

    name = "wireless"

    def __init__(self, range_px: float, loss: float, loss_range_px: float | None, loss_factor: float) -> None:
        super().__init__(range_px, loss)
        self.max_range = range_px
        self.loss_range = WIRELESS_LOSS_RANGE_RATIO * range_px if loss_range_px is None else loss_range_px
        self.loss_factor = loss_factor

    def in_range(self, d2: np.ndarray) -> np.ndarray:
        """Strictly inside max-range: CORE 9 unlinks at distance >= max-range."""
        return d2 < self.range2

    def loss_probability(self, d: np.ndarray) -> np.ndarray:
        """Loss probability of a link of length ``d`` px (inside max-range)."""
        span = self.max_range - self.loss_range
        excess = np.maximum(d - self.loss_range, 0.0)
        if span > 0:
            ramp = excess / span
        else:  # CORE 9 divides by zero here; we take the limit, a step at loss-range
            ramp = (excess > 0).astype(float)
        return np.maximum(self.loss, np.minimum(1.0, self.loss_factor * ramp))

    def lost(self, draws: np.ndarray, src: np.ndarray, d2: np.ndarray, cell_of: np.ndarray,
             need: np.ndarray) -> np.ndarray:
        return draws < self.loss_probability(np.sqrt(d2))


class GilbertLoss(LossModel):
    """Gilbert-Elliott two-state bursty loss per directed link (see the module docstring).

    The chain of link (s, k) steps on every packet s transmits, whoever it is addressed to and whether or not k
    is live or in range: the channel evolves with the sender's use of the air, and the state sequence does not
    depend on range or liveness. The chain starts in its stationary distribution (the first packet is lost with
    probability p), so the loss rate is p from the first packet on.

    Args:
        n_robots: Team size (the chains form an n x n array).
        range_px: Radio range.
        loss: Stationary loss rate p.
        burst_len: Mean bad-state sojourn L in packets (>= 1, and >= p / (1 - p) so that P(good -> bad) <= 1).
    """

    name = "gilbert"

    def __init__(self, n_robots: int, range_px: float, loss: float, burst_len: float) -> None:
        super().__init__(range_px, loss)
        if loss >= 1.0:
            self.stay_bad, self.to_bad = 1.0, 1.0  # always bad: every packet lost
        else:
            self.stay_bad = 1.0 - 1.0 / burst_len
            self.to_bad = loss / ((1.0 - loss) * burst_len)
        # P(the next packet on link [s, k] is lost): the chain's state, folded into the one number we need.
        self.p_next = np.full((n_robots, n_robots), float(loss))

    def lost(self, draws: np.ndarray, src: np.ndarray, d2: np.ndarray, cell_of: np.ndarray,
             need: np.ndarray) -> np.ndarray:
        m = len(src)
        out = np.empty(draws.shape, dtype=bool)
        # A sender's packets must step its chains in order; different senders' chains are independent, so
        # handle the j-th packet of every sender at once (one round per packet of the busiest sender).
        first = np.flatnonzero(np.r_[True, src[1:] != src[:-1]])
        rank = np.arange(m) - np.repeat(first, np.diff(np.r_[first, m]))
        for j in range(int(rank.max()) + 1):
            rows = np.flatnonzero(rank == j)
            s = src[rows]
            lost = draws[rows] < self.p_next[s]
            out[rows] = lost
            self.p_next[s] = np.where(lost, self.stay_bad, self.to_bad)
        return out


def walls_crossed(walls: np.ndarray | list[list[int]], a: tuple[int, int], b: tuple[int, int]) -> int:
    """Number of maze walls the straight segment between the centres of cells a and b crosses.

    An exact grid traversal (Amanatides and Woo 1987) in integers: along the segment from centre (xa + 1/2,
    ya + 1/2) to (xb + 1/2, yb + 1/2), the i-th vertical grid line is crossed at parameter (2i - 1) / (2 nx) and
    the j-th horizontal one at (2j - 1) / (2 ny), nx = |xb - xa|, ny = |yb - ya|; comparing them by
    cross-multiplication visits the cells in order with no rounding. CORE's pixel positions (72 x 48 px cells)
    are an axis-aligned scaling of cell coordinates, which maps the segment onto the same cells and lines.

    A segment through a post (a grid corner, e.g. an exact diagonal) squeezes past it on the side with fewer
    walls: the minimum over going round through either neighbouring cell. This keeps the count symmetric,
    walls_crossed(a, b) == walls_crossed(b, a).

    Args:
        walls: uint8 (H, W) bitmask, N=1 E=2 S=4 W=8, every wall recorded on both sides (world.maze), or the
            same as nested lists (``walls.tolist()``, which a caller counting many pairs should pass: indexing
            Python lists is several times faster than indexing numpy scalars).
        a: Cell (x, y) of one end.
        b: Cell (x, y) of the other end.

    Returns:
        The number of walls crossed (0 for a == b).
    """
    rows = walls.tolist() if isinstance(walls, np.ndarray) else walls
    (x, y), (xb, yb) = a, b
    nx, ny = abs(xb - x), abs(yb - y)
    sx, sy = (1 if xb > x else -1), (1 if yb > y else -1)
    xbit, ybit = (_E if sx > 0 else _W), (_S if sy > 0 else _N)
    i = j = 1
    count = 0
    while i <= nx or j <= ny:
        if j > ny:
            order = -1
        elif i > nx:
            order = 1
        else:
            order = (2 * i - 1) * ny - (2 * j - 1) * nx  # < 0: the vertical line comes first
        if order < 0:
            count += bool(rows[y][x] & xbit)
            x += sx
            i += 1
        elif order > 0:
            count += bool(rows[y][x] & ybit)
            y += sy
            j += 1
        else:
            via_x = bool(rows[y][x] & xbit) + bool(rows[y][x + sx] & ybit)
            via_y = bool(rows[y][x] & ybit) + bool(rows[y + sy][x] & xbit)
            count += min(via_x, via_y)
            x, y = x + sx, y + sy
            i, j = i + 1, j + 1
    return count


class WallLoss(LossModel):
    """``range`` loss plus a per-wall attenuation: P(deliver) = (1 - p) (1 - q) ** walls.

    Args:
        range_px: Radio range.
        loss: Base loss p.
        wall_loss: Per-wall loss q.
        walls: The maze's uint8 (H, W) wall bitmask.
    """

    name = "walls"

    def __init__(self, range_px: float, loss: float, wall_loss: float, walls: np.ndarray) -> None:
        super().__init__(range_px, loss)
        self.walls = np.asarray(walls, dtype=np.uint8)
        self.height, self.width = self.walls.shape
        self._rows = self.walls.tolist()
        self.wall_loss = wall_loss
        cells = self.height * self.width
        # Lazily filled walls-crossed table per (cell_a, cell_b), -1 = not computed yet: robots revisit the
        # same pairs of cells all the time, and a 16 x 16 maze needs at most 64 Ki entries (128 KiB).
        self.cache = np.full((cells, cells), -1, dtype=np.int16)

    def count(self, ca: int, cb: int) -> int:
        """Walls crossed between flat cells ``ca`` and ``cb`` (cached, both directions)."""
        w = int(self.cache[ca, cb])
        if w < 0:
            W = self.width
            w = walls_crossed(self._rows, (ca % W, ca // W), (cb % W, cb // W))
            self.cache[ca, cb] = self.cache[cb, ca] = w
        return w

    def lost(self, draws: np.ndarray, src: np.ndarray, d2: np.ndarray, cell_of: np.ndarray,
             need: np.ndarray) -> np.ndarray:
        ca = cell_of[src]
        w = self.cache[ca[:, None], cell_of[None, :]].astype(np.int64)
        w[~need] = 0
        for i, k in zip(*np.nonzero(w < 0)):  # pairs never seen before: traverse once, then cached
            w[i, k] = self.count(int(ca[i]), int(cell_of[k]))
        # p + (1 - p) (1 - (1 - q)^w) == 1 - (1 - p)(1 - q)^w, written so that w = 0 gives exactly p: the walls
        # model then takes the same decisions as the range model wherever no wall is in the way.
        p = self.loss
        prob = p + (1.0 - p) * (1.0 - (1.0 - self.wall_loss) ** w)
        return draws < prob
