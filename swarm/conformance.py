"""Strategy conformance check, shipped with the code (like PettingZoo's ``parallel_api_test``).

:func:`check_strategy` runs one strategy twice on one maze with the in-process simulator (the same cores and
bytes as the distributed runtime) and checks the contract every strategy promises (DESIGN section 5):

* **walls**: it never asks to move through a wall its own map knows (the agent loop raises RuntimeError if it
  does, and also if it produces an invalid message);
* **determinism**: two runs with the same configuration give identical metrics rows and trajectories;
* **completion**: it reaches 99% coverage of the cells reachable from the start cells within ``max_ticks``.

:func:`check_mixed_team` runs the same checks with a heterogeneous team (swarm.team, :func:`mixed_team`:
speed periods 1, 2, 1, 3, corridor sensing on every other robot, per-robot radio ranges, one start moved off
its corner), and one more: **speed**, the strategy never asks to move on a tick its speed period does not
allow (``blocked_speed`` stays 0; the agent asks it to ``hold`` on those ticks).

Run it from the command line::

    python -m swarm.conformance --strategy frontier --maze 2011minos --loss 0.1 --seed 1

It prints one line per check and exits 0 if all pass, 1 otherwise (2 on bad arguments).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field

from swarm.config import resolve_run
from swarm.grid import start_cells
from swarm.robot.strategies import resolve
from swarm.sim import SimResult, run_config, simulate
from swarm.team import RobotSpec, Team, TeamError, validate_team
from world.maze import Maze, MazeError, load_maze


@dataclass
class ConformanceReport:
    """The outcome of :func:`check_strategy`. ``ok`` is True iff every check passed."""

    strategy: str
    maze: str
    loss: float
    seed: int
    max_ticks: int
    robots: int = 4
    no_wall_moves: bool = False
    deterministic: bool = False
    reached_99: bool = False
    ticks: int | None = None
    ticks_to_99: int | None = None
    bytes_per_robot_tick: float | None = None
    problems: list[str] = field(default_factory=list)
    team: str | None = None  # the team's id (check_mixed_team), None for today's team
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


def _run(maze: Maze, strategy: str, robots: int, loss: float, seed: int, max_ticks: int
         ) -> tuple[SimResult | None, str | None]:
    try:
        return simulate(maze, strategy, robots=robots, loss=loss, seed=seed, max_ticks=max_ticks), None
    except RuntimeError as e:  # the agent loop's verdict on a move through a known wall or a bad message
        return None, str(e)


def check_strategy(strategy_id: str, maze: Maze | str, loss: float, seed: int, max_ticks: int = 1000,
                   robots: int = 4) -> ConformanceReport:
    """Check one strategy on one maze (see the module docstring for what is checked).

    Args:
        strategy_id: A registered id or alias (``"frontier"`` or ``"frontier-v1"``).
        maze: A :class:`~world.maze.Maze` or a name/path for :func:`~world.maze.load_maze`.
        loss: Radio loss probability per receiver and packet.
        seed: Run seed.
        max_ticks: Tick budget for reaching 99% coverage.
        robots: Team size (4: the paper's four corner starts).

    Returns:
        The report; ``report.ok`` tells whether it passed, ``str(report)`` explains.
    """
    sid = resolve(strategy_id)
    mz = maze if isinstance(maze, Maze) else load_maze(maze)
    rep = ConformanceReport(strategy=sid, maze=mz.name, loss=loss, seed=seed, max_ticks=max_ticks,
                            robots=robots)
    first, err1 = _run(mz, sid, robots, loss, seed, max_ticks)
    second, err2 = _run(mz, sid, robots, loss, seed, max_ticks)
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


def check_mixed_team(strategy_id: str, maze: Maze | str, loss: float, seed: int, max_ticks: int = 1000,
                     robots: int = 4, team: Team | None = None) -> ConformanceReport:
    """:func:`check_strategy` with a heterogeneous team (default :func:`mixed_team`), plus the speed check.

    Returns:
        The report; ``report.team`` names the team, ``report.no_speed_violations`` is the speed check.
    """
    sid = resolve(strategy_id)
    mz = maze if isinstance(maze, Maze) else load_maze(maze)
    team = team if team is not None else mixed_team(mz, robots)
    cfg = resolve_run(mz, sid, robots=robots, seed=seed, max_ticks=max_ticks, loss=loss, team=team)
    rep = ConformanceReport(strategy=sid, maze=mz.name, loss=loss, seed=seed, max_ticks=max_ticks,
                            robots=robots, team=cfg.team_id)
    runs = []
    for _ in range(2):
        try:
            runs += [run_config(cfg, mz), None]
        except RuntimeError as e:  # the agent loop's verdict on a move through a known wall or a bad message
            runs += [None, str(e)]
    rep = _judge(rep, *runs)
    if runs[0] is not None:
        off = sum(r["blocked_speed"] for r in runs[0].rows)
        rep.no_speed_violations = off == 0
        if off:
            rep.problems.append(f"asked to move {off} times on ticks its speed period does not allow")
    return rep


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m swarm.conformance", description=__doc__.splitlines()[0])
    p.add_argument("--strategy", required=True)
    p.add_argument("--maze", required=True)
    p.add_argument("--loss", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--robots", type=int, default=4)
    p.add_argument("--max-ticks", type=int, default=1000)
    a = p.parse_args(argv)
    try:
        resolve(a.strategy)
        maze = load_maze(a.maze)
        if not 0.0 <= a.loss <= 1.0:
            raise ValueError(f"loss must be in [0, 1], got {a.loss}")
    except (KeyError, MazeError, ValueError) as e:
        print(f"error: {e.args[0] if isinstance(e, KeyError) else e}", file=sys.stderr)
        return 2
    rep = check_strategy(a.strategy, maze, a.loss, a.seed, a.max_ticks, a.robots)
    print(rep)
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
