"""Where a simulated tick's CPU goes, phase by phase, at a large team size.

    python -m experiments.profile_sim                                  # 256 robots, 64x64, dfs-v1 and beacon
    python -m experiments.profile_sim --strategies nearest-v1 --ticks 20 --robots 128

One episode per strategy (``swarm.sim.simulate`` on ``generate_maze(SIZE, seed=1, loops=0.1)``, 5% loss, no
coverage stop), with this process's CPU time (``time.process_time``: a loaded machine slows the wall clock far
more) taken around each step of the tick: the robots' decide and sense (every agent, and the simulator's loop
over them), netem's ``submit`` and ``deliveries``, the world's arbitration, the metrics row and the
observations. ``beacon`` (:class:`Beacon`) broadcasts its cell every tick, as dfs does, and ignores what it
hears: what is left is the simulator's own work on a full radio. The process's imports (scipy for the agents'
searches) are taken before the episodes, so the set-up column is the episode's own.
"""

from __future__ import annotations

import os
import sys
import time
from collections import defaultdict
from contextlib import contextmanager

from swarm.flag_types import Parser, add_list, int_range
from swarm.grid import BROADCAST, STAY
from swarm.robot.strategy import Strategy

PROG = "python -m experiments.profile_sim"
BEACON = "experiments.profile_sim:Beacon"
#: The steps timed, in the tick's order: (label, module, class, method).
STEPS = (("decide", "swarm.sim", "Robots", "decide"),
         ("submit", "netem.core", "Radio", "submit"),
         ("deliveries", "netem.core", "Radio", "deliveries"),
         ("arbitrate", "swarm.lockstep", "Lockstep", "arbitrate"),
         ("row", "swarm.lockstep", "Lockstep", "row"),
         ("observations", "swarm.lockstep", "Lockstep", "observations"),
         ("sense", "swarm.sim", "Robots", "sense"))
SIM_OWN = ("submit", "deliveries", "arbitrate", "row", "observations")


class Beacon(Strategy):
    """Stays, broadcasts its cell every tick and merges nothing: a full radio at no strategy cost."""

    id = "beacon-v1"

    def receive_packed(self, msgs) -> bool:
        return True  # heard and ignored

    def decide(self, t: int, x: int, y: int):
        return STAY, [(BROADCAST, [x, y])]


@contextmanager
def timed_steps(clock=time.process_time):
    """Accumulate ``clock`` time per step of :data:`STEPS` while the block runs (methods wrapped on their
    classes, put back after)."""
    import importlib

    spent: dict[str, float] = defaultdict(float)
    saved = []
    for label, module, cls_name, method in STEPS:
        cls = getattr(importlib.import_module(module), cls_name)
        inner = cls.__dict__[method]

        def timed(*args, _inner=inner, _label=label, **kwargs):
            c0 = clock()
            try:
                return _inner(*args, **kwargs)
            finally:
                spent[_label] += clock() - c0

        saved.append((cls, method, inner))
        setattr(cls, method, timed)
    try:
        yield spent
    finally:
        for cls, method, inner in saved:
            setattr(cls, method, inner)


def profile(maze, sid: str, robots: int, ticks: int) -> dict:
    """One episode's CPU: total, set-up (what no step took) and each step, in seconds."""
    from swarm.sim import simulate

    with timed_steps() as spent:
        c0 = time.process_time()
        simulate(maze, sid, robots=robots, loss=0.05, max_ticks=ticks, stop_on_coverage=False)
        total = time.process_time() - c0
    return {"total": total, "setup": total - sum(spent.values()), **spent}


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    add_list(p, "--strategies", str, default=["dfs-v1", BEACON], help=f"strategy ids (default dfs-v1 and "
             f"{BEACON})")
    p.add_argument("--robots", type=int_range(1, 1024), default=256, help="team size (256)")
    p.add_argument("--size", type=int_range(4, 128), default=64, help="generated maze side (64)")
    p.add_argument("--ticks", type=int_range(1, 100_000), default=30, help="ticks per episode (30)")
    args = p.parse_args(argv)
    from swarm.robot import search
    from swarm.sim import simulate
    from world.generate import generate_maze

    maze = generate_maze(args.size, seed=1, loops=0.1)
    search.load_csgraph()  # the process's one-time import, out of the episodes
    simulate(maze, "dfs-v1", robots=2, max_ticks=2)  # and the simulator's own imports
    print(f"{PROG}: {args.robots} robots, {maze.name}, 5% loss, {args.ticks} ticks; CPU ms per tick "
          f"(time.process_time), set-up s")
    head = " ".join(f"{label:>8.8}" for label, *_ in STEPS)
    print(f"{'strategy':<34} {'load':>5} {'CPU/s':>6} {'setup':>6} {'robots':>7} {'sim own':>7}  {head}")
    for sid in args.strategies:
        load = os.getloadavg()[0]
        r = profile(maze, sid, args.robots, args.ticks)
        ms = {k: v / args.ticks * 1e3 for k, v in r.items()}
        own = sum(ms[k] for k in SIM_OWN)
        steps = " ".join(f"{ms[label]:>8.2f}" for label, *_ in STEPS)
        print(f"{sid:<34} {load:>5.1f} {args.ticks / r['total']:>6.1f} {r['setup']:>6.2f} "
              f"{ms['decide'] + ms['sense']:>7.2f} {own:>7.2f}  {steps}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
