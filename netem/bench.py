"""``python -m netem.bench``: netem's core cost per tick, per loss model, team size and loss rate.

    python -m netem.bench                 # 4, 16, 64 robots; loss 0.0 and 0.1; every loss model; 500 ticks
    python -m netem.bench --ticks 2000 --maze 2015apec

Each tick every robot broadcasts one 32-byte message (the runtime's shape: one batch per robot per tick) and
the clock covers exactly what netem does on the tick's critical path, ``Radio.submit`` + ``Radio.deliveries``.
Robots random-walk over the maze's cells (walls ignored: only positions matter to the radio), so the ``walls``
model keeps meeting new pairs of cells; its cold cache shows in ``max``. The numbers are wall-clock on this
machine, one process, no Zenoh; the median is the steady state, the mean includes the walls model's cold
cache and any interference from other processes.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from netem.core import Radio, RadioProfile
from netem.models import LOSS_MODELS
from swarm.flag_types import Parser, int_range
from swarm.grid import BROADCAST
from world.maze import MazeError, load_maze

TEAMS = (4, 16, 64)
LOSSES = (0.0, 0.1)


def walk(n: int, width: int, height: int, ticks: int, seed: int) -> np.ndarray:
    """(ticks, n, 2) random-walk cells, one step N/E/S/W or stay per tick, clamped to the grid."""
    rng = np.random.default_rng(seed)
    steps = np.array([(0, 0), (0, -1), (1, 0), (0, 1), (-1, 0)])[rng.integers(0, 5, size=(ticks, n))]
    start = np.stack([rng.integers(0, width, n), rng.integers(0, height, n)], axis=1)
    pos = np.empty((ticks, n, 2), dtype=np.int64)
    cur = start
    for t in range(ticks):
        cur = np.clip(cur + steps[t], 0, [width - 1, height - 1])
        pos[t] = cur
    return pos


def run_case(model: str, n: int, loss: float, walls: np.ndarray, ticks: int, seed: int = 1) -> np.ndarray:
    """Per-tick seconds of submit + deliveries for one case."""
    height, width = walls.shape
    pos = walk(n, width, height, ticks, seed)
    radio = Radio(n, RadioProfile(loss=loss, loss_model=model), np.random.default_rng(seed),
                  walls if model == "walls" else None)
    payload = bytes(32)
    cost = np.empty(ticks)
    for t in range(ticks):
        cells = {k: (int(x), int(y)) for k, (x, y) in enumerate(pos[t])}
        batches = {k: [(BROADCAST, payload)] for k in cells}
        live = set(cells)
        t0 = time.perf_counter()
        radio.submit(t, cells, batches)
        radio.deliveries(t + 1, live)
        cost[t] = time.perf_counter() - t0
    return cost


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m netem.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--ticks", type=int_range(1, 10**7), default=500, help="ticks per measured case (default 500)")
    p.add_argument("--maze", default="2012japan-ef", help="maze whose walls the walls model uses")
    args = p.parse_args(argv)
    try:
        walls = load_maze(args.maze).walls
    except MazeError as e:
        print(f"{p.prog}: error: {e}", file=sys.stderr)
        return 2
    h, w = walls.shape
    print(f"netem core cost per tick (Radio.submit + deliveries), every robot broadcasts 32 B each tick, "
          f"{args.ticks} ticks, maze {args.maze} ({w}x{h})")
    print(f"{'model':>9} {'robots':>6} {'pairs':>6} {'loss':>5} "
          f"{'median':>9} {'mean':>9} {'p99':>9} {'max':>9}")
    for model in LOSS_MODELS:
        for n in TEAMS:
            for loss in LOSSES:
                c = run_case(model, n, loss, walls, args.ticks) * 1e6
                print(f"{model:>9} {n:>6} {n * (n - 1):>6} {loss:>5.2f} "
                      f"{np.median(c):>7.0f}us {c.mean():>7.0f}us "
                      f"{np.percentile(c, 99):>7.0f}us {c.max():>7.0f}us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
