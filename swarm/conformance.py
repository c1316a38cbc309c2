"""Strategy conformance check, shipped with the code (like PettingZoo's ``parallel_api_test``).

:func:`check_strategy` runs one strategy twice on one maze with the in-process simulator (the same cores and
bytes as the distributed runtime) and checks the contract every strategy promises (DESIGN section 5):

* **walls**: it never asks to move through a wall its own map knows (the agent loop raises RuntimeError if it
  does, and also if it produces an invalid message);
* **determinism**: two runs with the same configuration give identical metrics rows and trajectories;
* **completion**: it reaches 99% coverage of the cells reachable from the start cells within ``max_ticks``.

Any strategy spec works (a built-in name, ``package.module:Class``, ``path/to/file.py:Class``, an entry
point of ``mazeswarm.strategies``), with its parameters::

    python -m swarm.conformance --strategy frontier --maze 2011minos --loss 0.1 --seed 1
    python -m swarm.conformance --strategy my_strategy.py:Mine --param hand=right --maze 2013japan

It prints one line per check and exits 0 if all pass, 1 otherwise (2 on bad arguments: one line).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from swarm.cli import Parser, int_range, probability
from swarm.config import ConfigError, resolve_run
from swarm.robot.strategy import StrategyError, parse_param_args
from swarm.sim import SimResult, run_config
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

    @property
    def ok(self) -> bool:
        return self.no_wall_moves and self.deterministic and self.reached_99 and not self.problems

    def __str__(self) -> str:
        head = (f"{self.strategy} on {self.maze} loss={self.loss} seed={self.seed} robots={self.robots}: "
                f"{'OK' if self.ok else 'FAILED'}")
        lines = [head,
                 f"  never moves through a known wall: {self.no_wall_moves}",
                 f"  deterministic (two runs identical): {self.deterministic}",
                 f"  99% coverage within {self.max_ticks} ticks: {self.reached_99} "
                 f"(ticks_to_99={self.ticks_to_99}, ticks={self.ticks})",
                 f"  bytes per robot per tick: {self.bytes_per_robot_tick}"]
        lines += [f"  problem: {p}" for p in self.problems]
        return "\n".join(lines)


def _run(cfg, maze: Maze) -> tuple[SimResult | None, str | None]:
    try:
        return run_config(cfg, maze), None
    except RuntimeError as e:  # the agent loop's verdict on a move through a known wall or a bad message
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


def parser() -> Parser:
    """The command line of ``python -m swarm.conformance``."""
    p = Parser(prog="python -m swarm.conformance", description=__doc__.splitlines()[0])
    p.add_argument("--strategy", required=True,
                   help="built-in name (dfs, memory-greedy, commrl, frontier), package.module:Class, "
                        "path/to/file.py:Class or an entry point of mazeswarm.strategies")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="a strategy parameter (repeatable); undeclared names and bad values are errors")
    p.add_argument("--maze", required=True,
                   help="a maze file path or a shipped maze name (python -m world.maze --list)")
    p.add_argument("--loss", type=probability, default=0.0,
                   help="per-receiver packet loss probability, [0, 1] (default 0)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1, help="run seed (default 1)")
    p.add_argument("--robots", type=int_range(1, 4096), default=4, help="team size (default 4)")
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
