"""Strategy conformance check, shipped with the code (like PettingZoo's ``parallel_api_test``).

:func:`check_strategy` runs one strategy twice on one maze with the in-process simulator (the same cores and
bytes as the distributed runtime) and checks the contract every strategy promises (DESIGN section 5):

* **walls**: it never asks to move through a wall its own map knows (the agent loop raises RuntimeError if it
  does, and also if it produces an invalid message);
* **determinism**: two runs with the same configuration give identical metrics rows and trajectories;
* **completion**: it reaches 99% coverage of the cells reachable from the start cells within ``max_ticks``.

Run it from the command line::

    python -m swarm.conformance --strategy frontier --maze 2011minos --loss 0.1 --seed 1

It prints one line per check and exits 0 if all pass, 1 otherwise (2 on bad arguments).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field

from swarm.robot.strategies import resolve
from swarm.sim import SimResult, simulate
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
