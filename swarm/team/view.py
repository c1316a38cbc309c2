"""What each robot knows of its team when an episode starts: :class:`TeamView`, built by
:func:`make_view` from the robot's setup in the robot process and the simulator alike. Pure."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from swarm import grid
from swarm.team.model import RobotSpec, TeamError


@dataclass(frozen=True)
class TeamView:
    """What robot ``robot`` knows of its team when an episode starts (``Team.visible_to`` plus the starts).

    Built by :func:`make_view` from the robot's setup (swarm.protocol.RobotSetup), in the robot process and in
    the simulator alike; a strategy gets it through ``Strategy.join_team``.

    Attributes:
        robot: The robot's id.
        me: Its own capabilities, start included: always known.
        team: Every robot's capabilities as far as this robot knows them, ``team[robot] == me``: a teammate's
            spec when the team is ``known`` (starts included), None otherwise (it may learn it from
            messages). None when the run has no team file: every robot is the default robot.
        starts: Every robot's start cell, always known. The paper's problem statement: "initial positions,
            motion constraints, communication channels, and maze dimensions are known"; without a team
            file or ``--starts`` they are the default ones (``swarm.grid.start_cells``), which every robot
            computes.
    """

    robot: int
    me: RobotSpec
    team: tuple[RobotSpec | None, ...] | None
    starts: tuple[tuple[int, int], ...]

    def speed_of(self, k: int) -> int | None:
        """Robot k's speed period if this robot knows it (its own always; 1 for everyone without a team)."""
        if self.team is None:
            return 1
        spec = self.team[k]
        return None if spec is None else spec.speed


def make_view(robot: int, n_robots: int, width: int, height: int, me: RobotSpec | None,
              team: Iterable[RobotSpec] | None, starts: Iterable[tuple[int, int]] | None) -> TeamView:
    """The :class:`TeamView` of robot ``robot`` from what its setup carries: its own spec (None without a
    team file), every robot's spec (only when the team is known) and every start (None: the default ones).

    Raises:
        TeamError: The parts do not fit together (wrong lengths, ``team[robot]`` not ``me``).
    """
    cells = tuple(tuple(s) for s in starts) if starts is not None else tuple(grid.start_cells(width, height,
                                                                                              n_robots))
    if len(cells) != n_robots or not 0 <= robot < n_robots:
        raise TeamError("setup", "starts", f"{len(cells)} start cells for robot {robot} of {n_robots}")

    def placed(spec: RobotSpec, k: int) -> RobotSpec:
        return RobotSpec(start=cells[k], speed=spec.speed, sensing=spec.sensing, depth=spec.depth,
                         range_px=spec.range_px)

    if me is None:
        if team is not None:
            raise TeamError("setup", "team", "teammates' capabilities without the robot's own")
        return TeamView(robot, RobotSpec(start=cells[robot]), None, cells)
    mine = placed(me, robot)
    if team is None:
        known: tuple[RobotSpec | None, ...] = tuple(mine if k == robot else None for k in range(n_robots))
    else:
        known = tuple(placed(s, k) for k, s in enumerate(team))
        if len(known) != n_robots or known[robot] != mine:
            raise TeamError("setup", "team", "the team's capabilities do not include the robot's own")
    return TeamView(robot, mine, known, cells)
