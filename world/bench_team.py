"""Benchmark: the world's per-tick cost of arbitration + sensing, a uniform team against a mixed team.

    python -m world.bench_team                          # 4 robots on 2013japan, 20000 ticks, 5 rounds
    python -m world.bench_team --robots 16 --maze japan2019hef --depth 8

The target: a mixed team must not slow the tick rate of a uniform team by more than 5%. This
measures the pure cores the world runs every tick, ``World.step`` (arbitration, visits, metrics bookkeeping)
and every live robot's sensing, with no Zenoh and no recording, for three teams on the same maze, starts and
intents:

* ``uniform``: the default team (``Team.default``): ``periods`` None (arbitration's old path), cell sensing
  (``World.observation``, what the world sends today);
* ``uniform-generic``: the same team with every period 1, so the speed test runs for every move; it decides
  exactly what ``uniform`` decides (checked) and shows what the generic arbitration path costs;
* ``mixed``: periods cycling 1, 2, 1, 3 over the robots, and corridor sensing of depth ``--depth`` on every
  other robot (``World.sense``, which computes a cell's view once and reuses it, the maze being fixed); the
  others cell sensing as today.

Intents are drawn beforehand from a seeded stream (80% moves), so the timed loop holds only the world's work.
The rounds alternate the teams (uniform, generic, mixed, uniform, ...) so that a change in machine load hits
them alike; the figure is the median over rounds of the mean time per tick, ``ratio`` a team's median over
``uniform``'s, and ``min ratio`` the same for the fastest round (less sensitive to other load). The pure
cores are a small part of a real tick (the Zenoh round trips dominate, see ``experiments.bench_tick``), so
this ratio bounds the slowdown of the world's share of a tick, not of the whole tick; the robots' side
(bigger observations to merge) is not measured here.

Timings on a shared, loaded machine are not figures to publish: measure on an idle one.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable

import numpy as np

from swarm.flag_types import Parser, fail_usage, int_range, team_size
from swarm.grid import start_cells
from swarm.team import MAX_DEPTH, RobotSpec, Team
from world.core import World
from world.maze import Maze, MazeError, load_maze

PROG = "python -m world.bench_team"
TARGET = 1.05  # a mixed tick may cost at most 5% more than a uniform one
PERIODS = (1, 2, 1, 3)


def mixed_team(n: int, depth: int) -> Team:
    """The benchmark's mixed team: periods 1, 2, 1, 3, ... and corridor sensing on every other robot."""
    return Team(tuple(RobotSpec(speed=PERIODS[k % len(PERIODS)],
                                sensing="corridor" if k % 2 else "cell",
                                depth=depth if k % 2 else None) for k in range(n)))


def _intents(n: int, ticks: int, seed: int) -> list[dict[int, int]]:
    rng = np.random.default_rng(seed)
    moves = np.where(rng.random((ticks, n)) < 0.8, rng.integers(1, 5, (ticks, n)), 0)
    return [dict(enumerate(row)) for row in moves.tolist()]


def _run(maze: Maze, starts: list[tuple[int, int]], intents: list[dict[int, int]],
         team: Team | None, generic: bool) -> tuple[float, list[tuple[int, int]]]:
    """Seconds for len(intents) ticks of sensing + stepping, and the final cells (the uniform teams must
    agree)."""
    n = len(starts)
    periods = (1,) * n if generic else (None if team is None else team.periods)
    world = World(maze, starts, periods=periods)
    depths = [0] * n if team is None else [r.depth or 0 for r in team.robots]
    senses: list[Callable[[], object]] = [
        (lambda k=k, d=d: world.sense(k, d)) if d else (lambda k=k: world.observation(k))
        for k, d in enumerate(depths)]
    sink = 0
    t0 = time.perf_counter()
    for intents_t in intents:
        for sense in senses:  # nobody fails here, so every robot senses every tick
            sink += len(sense())
        world.step(intents_t)
    elapsed = time.perf_counter() - t0
    assert sink > 0  # the sensing results are used, so the loop cannot be optimised into nothing
    return elapsed, [tuple(int(v) for v in p) for p in world.positions]


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG,
               description="Per-tick cost of the world's arbitration and sensing: uniform vs mixed team.")
    p.add_argument("--maze", default="2013japan", help="a shipped maze name or a file (default 2013japan)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--ticks", type=int_range(1, 10**7), default=20000, help="ticks per round (default 20000)")
    p.add_argument("--rounds", type=int_range(1, 1000), default=5, help="rounds per team (default 5)")
    p.add_argument("--depth", type=int_range(1, MAX_DEPTH), default=3,
                   help="corridor depth of the mixed team's corridor robots (default 3)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1, help="seed of the intents (default 1)")
    args = p.parse_args(argv)
    try:
        maze = load_maze(args.maze)
    except MazeError as e:
        fail_usage(PROG, str(e))
    if args.robots > maze.width * maze.height:
        fail_usage(PROG, f"{args.robots} robots do not fit in a {maze.width}x{maze.height} maze")
    starts = start_cells(maze.width, maze.height, args.robots)
    intents = _intents(args.robots, args.ticks, args.seed)
    teams = {"uniform": (None, False), "uniform-generic": (None, True),
             "mixed": (mixed_team(args.robots, args.depth), False)}
    times: dict[str, list[float]] = {name: [] for name in teams}
    finals: dict[str, list] = {}
    _run(maze, starts, intents[: min(len(intents), 500)], None, False)  # warm-up
    for _ in range(args.rounds):
        for name, (team, generic) in teams.items():
            elapsed, final = _run(maze, starts, intents, team, generic)
            times[name].append(elapsed / args.ticks)
            finals[name] = final
    if finals["uniform"] != finals["uniform-generic"]:
        print(f"{PROG}: error: the generic path decided differently from the uniform one", file=sys.stderr)
        return 1
    base, base_min = statistics.median(times["uniform"]), min(times["uniform"])
    print(f"maze {maze.name} {maze.width}x{maze.height}, {args.robots} robots, {args.ticks} ticks x "
          f"{args.rounds} rounds; mixed: periods {','.join(map(str, PERIODS))}..., corridor depth "
          f"{args.depth} on every other robot")
    print(f"{'team':<16} {'median us/tick':>14} {'min':>9} {'max':>9} {'ratio':>7} {'min ratio':>9}")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:<16} {med * 1e6:14.2f} {min(ts) * 1e6:9.2f} {max(ts) * 1e6:9.2f} {med / base:7.3f} "
              f"{min(ts) / base_min:9.3f}")
    ratio = statistics.median(times["mixed"]) / base
    verdict = "within" if ratio <= TARGET else "over"
    print(f"mixed / uniform (medians) = {ratio:.3f}: {verdict} the {TARGET:.2f} target "
          f"(measure on an idle machine before quoting)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
