"""Heterogeneous teams: each robot's start cell, speed, sensing and radio range, read from a file.

A :class:`Team` is pure and frozen: a tuple of :class:`RobotSpec` in robot-id order plus ``known``, whether
the robots know their teammates' capabilities in advance (the paper's problem statement: "initial positions,
motion constraints, communication channels, and maze dimensions are known"). Without ``known`` a robot knows
only its own capabilities (:meth:`Team.visible_to`). docs/teams.md is the user's guide; this module fixes:

* **File format.** TOML::

      known = true            # optional, default false

      [[robot]]               # robot 0
      start = [0, 15]
      speed = 2               # a period: moves only on ticks t with t % 2 == 0
      sensing = "corridor"
      depth = 4
      range = 600.0           # transmit range, CORE canvas pixels

      [[robot]]               # robot 1: every key optional (the default robot)

  or JSON, either ``{"known": true, "robot": [{...}, ...]}`` (what :meth:`Team.to_json` writes; a JSON
  ``null`` means "not given") or a bare list ``[{...}, ...]`` (``known`` false). A ``.toml`` file is TOML, a
  ``.json`` file JSON; any other name is JSON if it parses as JSON, else TOML. Unknown keys, duplicate keys
  and values of the wrong type are errors.
* **Keys** (all optional): ``start = [x, y]`` (default: the start robot i would have in a default team,
  ``swarm.grid.start_cells(W, H, n)[i]``); ``speed = k``, an integer period 1..:data:`MAX_SPEED` (1, every
  tick, is the default robot); ``sensing = "cell"`` (the four walls of its own cell, the micromouse rule) or
  ``"corridor"`` (also the cells along its four straight lines of sight, ``world.core.corridor_view``);
  ``depth``, corridor only, 1..:data:`MAX_DEPTH` cells beyond its own along each line (default
  :data:`DEFAULT_DEPTH`); ``range``, the transmit range in px, finite and >= 0 (default: the run's range).
* **Bounds.** A team file is at most :data:`MAX_TEAM_BYTES` (1 MiB, room for the largest team of
  :data:`MAX_ROBOTS` robots with every key set) and must be a regular file: FIFOs, devices and directories are
  refused before they are opened, so a misnamed path can neither block the run nor trigger a device.
* **Starts that make a run** (:func:`validate_team`): a start the file gives must be inside the maze, on a
  cell of its own, not walled in (no move leads out of it), and in the *team region*: the connected region of
  the maze that holds the most starts (a tie goes to the region of the lowest robot id among them), so that
  the team explores one region together. A robot in a pocket its teammates can never reach runs a separate
  exploration whose cells still enter the coverage denominator R; the team's coverage and overlap then mix
  two unrelated explorations, robots can never meet, and such a start is almost always a typo. Default starts
  are never rejected (the default rule, which ignores walls: the paper's 2011minos has a walled-in north-west
  corner, and 59 classic mazes have a corner the start corner cannot reach): a walled-in default start takes
  no part in the test, and a default start outside the team region is left where it is.

Errors are :class:`TeamError`: one line naming the file and the key, e.g. ``team.toml: robot[2].start: cell
(3, 4) is walled in (no move leads out of it)``; the command lines print it and exit 2.

Pure except :func:`read_team`, which reads one file; numpy and the grid vocabulary only.

The package is split by job: :mod:`swarm.team.model` (the frozen data model and its bounds),
:mod:`swarm.team.files` (reading a team file, its id and digest, ``--starts``), :mod:`swarm.team.wire` (a
spec as the robots' setup carries it), :mod:`swarm.team.view` (what each robot knows of its team) and
:mod:`swarm.team.checks` (a team against a maze). Everything is importable from ``swarm.team``.
"""

from swarm.team.checks import components, validate_team
from swarm.team.files import MAX_TEAM_BYTES, parse_starts, read_team, read_team_file, team_digest, team_id
from swarm.team.model import (
    DEFAULT_DEPTH,
    MAX_DEPTH,
    MAX_ROBOTS,
    MAX_SPEED,
    ROBOT_KEYS,
    SENSING,
    TOP_KEYS,
    RobotSpec,
    Team,
    TeamError,
)
from swarm.team.view import TeamView, make_view
from swarm.team.wire import spec_from_wire, spec_to_wire

__all__ = [
    "DEFAULT_DEPTH", "MAX_DEPTH", "MAX_ROBOTS", "MAX_SPEED", "MAX_TEAM_BYTES", "ROBOT_KEYS", "SENSING", "TOP_KEYS",
    "RobotSpec", "Team", "TeamError", "TeamView", "components", "make_view", "parse_starts", "read_team",
    "read_team_file", "spec_from_wire", "spec_to_wire", "team_digest", "team_id", "validate_team",
]
