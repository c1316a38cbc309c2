"""Benchmark: lockstep ticks per second of the real runtime, a uniform team against a mixed team.

    python -m experiments.bench_team_tick                       # 4 robots, dfs, 2013japan, 600 ticks x 5
    python -m experiments.bench_team_tick --robots 16 --ticks 1000 --rounds 3 --strategy frontier

The target: a mixed team must not slow the tick rate of a uniform team by more than 5%. Both teams play the
same maze, strategy, seed and radio through one persistent swarm (``swarm.launch.Swarm``: world, netem and the
robot processes over Zenoh, started once), for ``--ticks`` ticks each (fixed horizon, so both run equally
long), in alternating rounds (uniform, mixed, uniform, ...) so that a change in machine load hits both alike.
A round's rate is world's ticks per second from tick 0 to the end (no process start-up). The mixed team is
``world.bench_team``'s (speed periods 1, 2, 1, 3, ..., corridor sensing of ``--depth`` on every other robot)
with a transmit range of 600 px on every fourth robot, so all three capabilities cost what they cost: the
generic arbitration path and sightings in world, bigger observations and map updates in the robots, the
per-sender range test in netem. It prints each round, the medians, and ``slowdown`` = uniform median rate /
mixed median rate (target <= 1.05).

Timings on a shared, loaded machine are not figures to publish: the load average is printed; measure on an
idle one before quoting.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
from pathlib import Path

from swarm.config import ConfigError, resolve_run
from swarm.flag_types import Parser, add_record, int_range, probability, team_size
from swarm.team import RobotSpec, Team
from world.bench_team import mixed_team

PROG = "python -m experiments.bench_team_tick"
TARGET = 1.05


def bench_team(n: int, depth: int) -> Team:
    """The mixed team: world.bench_team's, plus a 600 px transmit range on every fourth robot."""
    base = mixed_team(n, depth)
    return Team(tuple(RobotSpec(speed=r.speed, sensing=r.sensing, depth=r.depth,
                                range_px=600.0 if k % 4 == 3 else None) for k, r in enumerate(base.robots)))


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--ticks", type=int_range(1, 10**6), default=600, help="ticks per round (default 600)")
    p.add_argument("--rounds", type=int_range(1, 100), default=5, help="rounds per team (default 5)")
    p.add_argument("--maze", default="2013japan", help="maze (default 2013japan)")
    p.add_argument("--strategy", default="dfs", help="strategy (default dfs)")
    p.add_argument("--loss", type=probability, default=0.05, help="loss probability (default 0.05)")
    p.add_argument("--depth", type=int_range(1, 64), default=3, help="corridor depth (default 3)")
    add_record(p, False)
    args = p.parse_args(argv)
    try:
        common = dict(robots=args.robots, seed=1, loss=args.loss, max_ticks=args.ticks,
                      stop_on_coverage=False)
        uniform = resolve_run(args.maze, args.strategy, **common)
        mixed = resolve_run(args.maze, args.strategy, team=bench_team(args.robots, args.depth), **common)
    except ConfigError as e:
        p.error(str(e))
    from swarm.launch import RunFailed, Swarm

    load0 = os.getloadavg()
    rates: dict[str, list[float]] = {"uniform": [], "mixed": []}
    print(f"{args.strategy} on {args.maze}, {args.robots} robots, {args.ticks} ticks x {args.rounds} rounds, "
          f"recording {'on' if args.record else 'off'}; mixed: periods 1,2,1,3..., corridor depth "
          f"{args.depth} on every other robot, 600 px range on every fourth")
    with tempfile.TemporaryDirectory(prefix="mazeswarm-bench-team-") as tmp, \
            Swarm(args.robots, Path(tmp) / "logs") as swarm:
        try:
            for r in range(args.rounds):
                for name, cfg in (("uniform", uniform), ("mixed", mixed)):
                    s = swarm.run(cfg, Path(tmp) / f"{name}{r}", record=args.record)
                    rates[name].append(s["ticks_per_s"])
                    print(f"round {r} {name:<8} {s['ticks_per_s']:>10,.1f} ticks/s ({s['ticks']} ticks)",
                          flush=True)
        except RunFailed as e:
            print(f"{PROG}: run failed: {e}", file=sys.stderr)
            return 1
    med = {k: statistics.median(v) for k, v in rates.items()}
    slowdown = med["uniform"] / med["mixed"]
    print(f"median ticks/s: uniform {med['uniform']:,.1f}, mixed {med['mixed']:,.1f}; slowdown "
          f"{slowdown:.3f} ({'within' if slowdown <= TARGET else 'over'} the {TARGET:.2f} target)")
    print(f"load average before {tuple(round(x, 2) for x in load0)}, after "
          f"{tuple(round(x, 2) for x in os.getloadavg())} on {os.cpu_count()} cpus (measure on an idle "
          f"machine before quoting)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
