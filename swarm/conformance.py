"""Strategy conformance check, shipped with the code (like PettingZoo's ``parallel_api_test``).

:func:`check_strategy` runs one strategy twice on one maze with the in-process simulator (the same cores and
bytes as the distributed runtime) and checks the contract every strategy promises (DESIGN section 5):

* **walls**: it never asks to move through a wall its own map knows;
* **no failures**: its code raises nothing (``receive`` included: only a malformed message may be rejected),
  returns only moves 0..4 and messages msgpack encodes (the agent loop raises
  :class:`~swarm.robot.agent.StrategyFailure` otherwise, which fails a run on every engine);
* **determinism**: two runs with the same configuration give identical metrics rows and trajectories;
* **completion**: it reaches 99% coverage of the cells reachable from the start cells within ``max_ticks``.

Any strategy spec works (a built-in name, ``package.module:Class``, ``path/to/file.py:Class``, an entry
point of ``mazeswarm.strategies``), with its parameters::

    python -m swarm.conformance --strategy frontier --maze 2011minos --loss 0.1 --seed 1
    python -m swarm.conformance --strategy my_strategy.py:Mine --param hand=right --maze 2013japan

It prints one line per check and exits 0 if all pass, 1 otherwise (2 on bad arguments: one line).

:func:`check_mixed_team` runs the same checks with a heterogeneous team (swarm.team, :func:`mixed_team`:
speed periods 1, 2, 1, 3, corridor sensing on every other robot, per-robot radio ranges, one start moved off
its corner), and one more: **speed**, the strategy never asks to move on a tick its speed period does not
allow (``blocked_speed`` stays 0; the agent asks it to ``hold`` on those ticks).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from swarm.config import ConfigError, resolve_run
from swarm.flag_types import Parser, int_range, probability, team_size
from swarm.grid import start_cells
from swarm.robot.agent import StrategyFailure
from swarm.robot.strategy import StrategyError, parse_param_args
from swarm.sim import SimResult, run_config
from swarm.team import RobotSpec, Team, TeamError, validate_team
from world.maze import Maze, MazeError, load_maze


@dataclass
class ConformanceReport:
    """The outcome of :func:`check_strategy`. ``ok`` is True iff every check passed.

    ``strategy`` is the strategy's label (its versioned id plus the parameters that differ from their
    defaults, e.g. ``wallfollower-v1[hand=right]``), the name results carry.
    """

    strategy: str
    maze: str
    loss: float
    seed: int
    max_ticks: int
    robots: int = 4
    params: dict[str, Any] = field(default_factory=dict)
    no_wall_moves: bool = False
    deterministic: bool = False
    reached_99: bool = False
    ticks: int | None = None
    ticks_to_99: int | None = None
    bytes_per_robot_tick: float | None = None
    problems: list[str] = field(default_factory=list)
    team: str | None = None  # the team's id (check_mixed_team), None for the default team
    no_speed_violations: bool = True  # never asked to move on a tick its speed period does not allow

    @property
    def ok(self) -> bool:
        return (self.no_wall_moves and self.deterministic and self.reached_99 and self.no_speed_violations
                and not self.problems)

    def __str__(self) -> str:
        head = (f"{self.strategy} on {self.maze} loss={self.loss} seed={self.seed} robots={self.robots}: "
                f"{'OK' if self.ok else 'FAILED'}")
        lines = [head,
                 f"  never moves through a known wall: {self.no_wall_moves}",
                 f"  deterministic (two runs identical): {self.deterministic}",
                 f"  99% coverage within {self.max_ticks} ticks: {self.reached_99} "
                 f"(ticks_to_99={self.ticks_to_99}, ticks={self.ticks})",
                 f"  bytes per robot per tick: {self.bytes_per_robot_tick}"]
        if self.team is not None:
            lines.insert(1, f"  team {self.team}")
            lines.append(f"  never moves off its speed period's ticks: {self.no_speed_violations}")
        lines += [f"  problem: {p}" for p in self.problems]
        return "\n".join(lines)


def _run(cfg, maze: Maze) -> tuple[SimResult | None, str | None]:
    try:
        return run_config(cfg, maze), None
    except StrategyFailure as e:  # the agent loop's verdict: the strategy raised or broke the contract
        return None, str(e)


def check_strategy(strategy: str, maze: Maze | str, loss: float, seed: int, max_ticks: int = 1000,
                   robots: int = 4, params: Mapping[str, Any] | None = None) -> ConformanceReport:
    """Check one strategy on one maze (see the module docstring for what is checked).

    Args:
        strategy: Any strategy spec (swarm.robot.strategies.load): ``"frontier"``, ``"frontier-v1"``,
            ``"pkg.mod:Class"``, ``"path/file.py:Class"`` or an entry-point name.
        maze: A :class:`~world.maze.Maze` or a name/path for :func:`~world.maze.load_maze`.
        loss: Radio loss probability per receiver and packet.
        seed: Run seed.
        max_ticks: Tick budget for reaching 99% coverage.
        robots: Team size (4: the paper's four corner starts).
        params: The strategy's parameters (``--param`` strings or typed values); the rest take their defaults.

    Returns:
        The report; ``report.ok`` tells whether it passed, ``str(report)`` explains.

    Raises:
        swarm.config.ConfigError: An unknown strategy, bad parameters or a maze that does not fit the team.
        world.maze.MazeError: A maze that cannot be read.
    """
    mz = maze if isinstance(maze, Maze) else load_maze(maze)
    cfg = resolve_run(mz, strategy, params=params, robots=robots, seed=seed, max_ticks=max_ticks, loss=loss)
    rep = ConformanceReport(strategy=cfg.strategy, maze=mz.name, loss=loss, seed=seed, max_ticks=max_ticks,
                            robots=robots, params=dict(cfg.strategy_params))
    first, err1 = _run(cfg, mz)
    second, err2 = _run(cfg, mz)
    return _judge(rep, first, err1, second, err2)


def _judge(rep: ConformanceReport, first: SimResult | None, err1: str | None, second: SimResult | None,
           err2: str | None) -> ConformanceReport:
    """Fill in the report's checks from two runs of one configuration (and their errors)."""
    errors = [e for e in (err1, err2) if e]
    rep.no_wall_moves = not any("known wall" in e for e in errors)
    rep.problems.extend(errors)
    if first is None or second is None:
        return rep
    rep.deterministic = first.rows == second.rows and first.trajectories == second.trajectories
    if not rep.deterministic:
        rep.problems.append("two runs with the same seed differ")
    s = first.summary
    rep.ticks, rep.ticks_to_99 = s["ticks"], s["ticks_to_99"]
    rep.reached_99 = s["ticks_to_99"] is not None
    if not rep.reached_99:
        rep.problems.append(f"coverage {s['coverage']:.3f} after {s['ticks']} ticks")
    robot_ticks = sum(r["alive"] for r in first.rows[:-1])  # robots that sent at ticks 0..T-1
    rep.bytes_per_robot_tick = s["comm"]["bytes_tx"] / robot_ticks if robot_ticks else 0.0
    return rep


# ------------------------------------------------------------------------------------- heterogeneous teams

#: Speed periods of the conformance team, cycled over the robots.
MIXED_PERIODS = (1, 2, 1, 3)


def mixed_team(maze: Maze, robots: int = 4) -> Team:
    """The conformance check's heterogeneous team for ``maze``: speed periods cycling 1, 2, 1, 3; corridor
    sensing of depth 3 on every odd robot; transmit ranges cycling the run's, 600 px, the run's, 300 px;
    teammates' capabilities known; robot ``robots - 1`` started off its default cell, on the open cell nearest
    to the point a quarter of the way from the maze's centre to its default start that makes a valid team
    (swarm.team.validate_team), so the starts are not the default ones.

    Raises:
        swarm.team.TeamError: No cell makes a valid team (a maze with fewer open cells than robots).
    """
    specs = []
    for k in range(robots):
        corridor = k % 2 == 1
        specs.append(RobotSpec(speed=MIXED_PERIODS[k % len(MIXED_PERIODS)],
                               sensing="corridor" if corridor else "cell", depth=3 if corridor else None,
                               range_px=(None, 600.0, None, 300.0)[k % 4]))
    W, H = maze.width, maze.height
    starts = start_cells(W, H, robots)
    last = robots - 1
    sx, sy = starts[last]
    aim = ((3 * (W - 1) / 2 + sx) / 4, (3 * (H - 1) / 2 + sy) / 4)
    taken = set(starts[:last])
    cells = sorted(((x, y) for y in range(H) for x in range(W) if (x, y) not in taken),
                   key=lambda c: ((c[0] - aim[0]) ** 2 + (c[1] - aim[1]) ** 2, c[1], c[0]))
    for cell in cells:
        moved = [*specs[:last], RobotSpec(start=cell, speed=specs[last].speed, sensing=specs[last].sensing,
                                          depth=specs[last].depth, range_px=specs[last].range_px)]
        team = Team(tuple(moved), known=True)
        try:
            validate_team(team, maze.walls, robots, "conformance team")
        except TeamError:
            continue
        return team  # unvalidated: its other starts stay defaults (a walled-in default corner is allowed)
    raise TeamError("conformance team", f"robot[{last}].start", f"no cell of {maze.name} makes a valid team")


def check_mixed_team(strategy: str, maze: Maze | str, loss: float, seed: int, max_ticks: int = 1000,
                     robots: int = 4, params: Mapping[str, Any] | None = None,
                     team: Team | None = None) -> ConformanceReport:
    """:func:`check_strategy` with a heterogeneous team (default :func:`mixed_team`), plus the speed check.

    Returns:
        The report; ``report.team`` names the team, ``report.no_speed_violations`` is the speed check.

    Raises:
        swarm.config.ConfigError: As check_strategy, or a team that does not fit the maze.
        world.maze.MazeError: A maze that cannot be read.
    """
    mz = maze if isinstance(maze, Maze) else load_maze(maze)
    team = team if team is not None else mixed_team(mz, robots)
    cfg = resolve_run(mz, strategy, params=params, robots=robots, seed=seed, max_ticks=max_ticks, loss=loss,
                      team=team)
    rep = ConformanceReport(strategy=cfg.strategy, maze=mz.name, loss=loss, seed=seed, max_ticks=max_ticks,
                            robots=robots, params=dict(cfg.strategy_params), team=cfg.team_id)
    first, err1 = _run(cfg, mz)
    second, err2 = _run(cfg, mz)
    rep = _judge(rep, first, err1, second, err2)
    if first is not None:
        off = sum(r["blocked_speed"] for r in first.rows)
        rep.no_speed_violations = off == 0
        if off:
            rep.problems.append(f"asked to move {off} times on ticks its speed period does not allow")
    return rep


def parser() -> Parser:
    """The command line of ``python -m swarm.conformance``."""
    p = Parser(prog="python -m swarm.conformance", description=__doc__.splitlines()[0])
    p.add_argument("--strategy", required=True,
                   help="built-in name (dfs, memory-greedy, commrl, frontier), package.module:Class, "
                        "path/to/file.py:Class or an entry point of mazeswarm.strategies")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="a strategy parameter (repeatable); undeclared names and bad values are errors")
    p.add_argument("--maze", required=True,
                   help="a maze file path or a shipped maze name (python -m world.maze_cli --list)")
    p.add_argument("--loss", type=probability, default=0.0,
                   help="per-receiver packet loss probability, [0, 1] (default 0)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1, help="run seed (default 1)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000,
                   help="tick budget for reaching 99%% coverage (default 1000)")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    a = p.parse_args(argv)
    try:
        params = parse_param_args(a.param)
        rep = check_strategy(a.strategy, a.maze, a.loss, a.seed, a.max_ticks, a.robots, params=params)
    except (StrategyError, ConfigError, MazeError) as e:
        p.error(" ".join(str(e).split()))
    print(rep)
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
