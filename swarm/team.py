"""Heterogeneous teams: each robot's start cell, speed, sensing and radio range, read from a file (issue 15).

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

      [[robot]]               # robot 1: every key optional (today's robot)

  or JSON, either ``{"known": true, "robot": [{...}, ...]}`` (what :meth:`Team.to_json` writes; a JSON
  ``null`` means "not given") or a bare list ``[{...}, ...]`` (``known`` false). A ``.toml`` file is TOML, a
  ``.json`` file JSON; any other name is JSON if it parses as JSON, else TOML. Unknown keys, duplicate keys
  and values of the wrong type are errors.
* **Keys** (all optional): ``start = [x, y]`` (default: the start robot i would have in a default team,
  ``swarm.grid.start_cells(W, H, n)[i]``); ``speed = k``, an integer period 1..:data:`MAX_SPEED` (1, every
  tick, is today's robot); ``sensing = "cell"`` (the four walls of its own cell, today's micromouse rule) or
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
  are never rejected (today's rule, which ignores walls: the paper's 2011minos has a walled-in north-west
  corner, and 59 classic mazes have a corner the start corner cannot reach): a walled-in default start takes
  no part in the test, and a default start outside the team region is left where it is.

Errors are :class:`TeamError`: one line naming the file and the key, e.g. ``team.toml: robot[2].start: cell
(3, 4) is walled in (no move leads out of it)``; the command lines print it and exit 2.

Pure except :func:`read_team`, which reads one file; numpy and the grid vocabulary only.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
import tomllib
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm import grid

SENSING = ("cell", "corridor")
#: Corridor sensing's default depth: cells seen beyond the robot's own along each straight line. Three cells
#: is what a micromouse's forward distance sensors resolve reliably (about 50 cm at 18 cm per cell).
DEFAULT_DEPTH = 3
#: Largest corridor depth. It bounds an observation to 1 + 4 * 64 cells whatever the maze, and exceeds the
#: side of every shipped maze (32 at most), so ``depth = 64`` means "until the wall" on all of them.
MAX_DEPTH = 64
#: Largest speed period: a robot that may move once every 10,000 ticks already never moves in a default run.
MAX_SPEED = 10_000
#: Largest team (swarm.config's ``--robots`` bound).
MAX_ROBOTS = 4096
MAX_TEAM_BYTES = 1 << 20
ROBOT_KEYS = ("start", "speed", "sensing", "depth", "range")
TOP_KEYS = ("known", "robot")


class TeamError(ValueError):
    """A team that does not make a run; ``str(e)`` is one line, ``"{source}: {key}: {reason}"``.

    Attributes:
        source: The file (or ``--starts``, or ``team``) the team came from.
        key: The offending key, e.g. ``robot[2].start``; None when the file as a whole is at fault.
        reason: What is wrong, in words.
    """

    def __init__(self, source: str, key: str | None, reason: str) -> None:
        super().__init__(source, key, reason)
        self.source = str(source)
        self.key = key
        self.reason = " ".join(str(reason).split())  # one line, whatever a parser's message held

    def __str__(self) -> str:
        if self.key is None:
            return f"{self.source}: {self.reason}"
        return f"{self.source}: {self.key}: {self.reason}"


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def _is_number(v: Any) -> bool:
    return (_is_int(v) or isinstance(v, float | np.floating)) and not isinstance(v, bool | np.bool_)


@dataclass(frozen=True)
class RobotSpec:
    """One robot's capabilities. The defaults are today's robot.

    Attributes:
        start: Start cell (x, y); None = the default start of its id.
        speed: Period k: the robot may move only on ticks t with ``t % k == 0`` (1 = every tick).
        sensing: ``cell`` or ``corridor``.
        depth: Corridor depth, cells beyond its own along each line; None for ``cell`` (a corridor robot given
            None gets :data:`DEFAULT_DEPTH`).
        range_px: Transmit range in CORE canvas pixels; None = the run's range.

    Raises:
        TeamError: A bad value (source ``robot``, key the field's file key).
    """

    start: tuple[int, int] | None = None
    speed: int = 1
    sensing: str = "cell"
    depth: int | None = None
    range_px: float | None = None

    def __post_init__(self) -> None:
        def bad(key: str, reason: str) -> TeamError:
            return TeamError("robot", key, reason)

        if self.start is not None:
            s = self.start
            if (not isinstance(s, list | tuple | np.ndarray) or len(s) != 2
                    or not all(_is_int(v) and v >= 0 for v in s)):
                raise bad("start", f"must be [x, y], two integers >= 0, got {_show(s)}")
            object.__setattr__(self, "start", (int(s[0]), int(s[1])))
        if not _is_int(self.speed) or self.speed < 1:
            raise bad("speed", f"speed must be an integer >= 1, got {_show(self.speed)}")
        if self.speed > MAX_SPEED:
            raise bad("speed", f"speed must be at most {MAX_SPEED}, got {self.speed}")
        object.__setattr__(self, "speed", int(self.speed))
        if self.sensing not in SENSING:
            choices = ", ".join(map(repr, SENSING))
            raise bad("sensing", f"sensing must be one of {choices}, got {_show(self.sensing)}")
        if self.sensing == "cell" and self.depth is not None:
            raise bad("depth", "depth is only meaningful with sensing = \"corridor\"")
        if self.sensing == "corridor":
            depth = DEFAULT_DEPTH if self.depth is None else self.depth
            if not _is_int(depth) or not 1 <= depth <= MAX_DEPTH:
                raise bad("depth", f"depth must be an integer in 1..{MAX_DEPTH}, got {_show(depth)}")
            object.__setattr__(self, "depth", int(depth))
        if self.range_px is not None:
            r = self.range_px
            if not _is_number(r) or not 0 <= r < math.inf:
                raise bad("range", f"range must be a finite number >= 0 (pixels), got {_show(r)}")
            object.__setattr__(self, "range_px", float(r))

    def to_json(self) -> dict[str, Any]:
        """The file form: every key, None where not given."""
        return {"start": None if self.start is None else list(self.start), "speed": self.speed,
                "sensing": self.sensing, "depth": self.depth, "range": self.range_px}

    @classmethod
    def from_json(cls, d: Any, source: str = "team", index: int = 0) -> RobotSpec:
        """A robot table of a team file (``null`` or a missing key = not given).

        Raises:
            TeamError: Naming ``robot[index]`` and the key.
        """
        where = f"robot[{index}]"
        if not isinstance(d, Mapping):
            raise TeamError(source, where, f"must be a table of keys, got {_show(d)}")
        for key in d:
            if key not in ROBOT_KEYS:
                raise TeamError(source, f"{where}.{key}",
                                f"unknown key {str(key)!r} (known: {', '.join(ROBOT_KEYS)})")
        given = {k: v for k, v in d.items() if v is not None}
        try:
            return cls(start=given.get("start"), speed=given.get("speed", 1),
                       sensing=given.get("sensing", "cell"), depth=given.get("depth"),
                       range_px=given.get("range"))
        except TeamError as e:
            raise TeamError(source, f"{where}.{e.key}", e.reason) from None


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclass(frozen=True)
class Team:
    """Every robot's capabilities, in robot-id order.

    Attributes:
        robots: One spec per robot, robot i at index i.
        known: Whether the robots know each other's capabilities in advance (file key ``known``, default
            false).

    Raises:
        TeamError: No robots, more than :data:`MAX_ROBOTS`, or a non-bool ``known``.
    """

    robots: tuple[RobotSpec, ...]
    known: bool = False

    def __post_init__(self) -> None:
        robots = tuple(self.robots)
        if not all(isinstance(r, RobotSpec) for r in robots):
            raise TeamError("team", "robot", "every robot must be a RobotSpec")
        if not 1 <= len(robots) <= MAX_ROBOTS:
            raise TeamError("team", "robot", f"a team has 1..{MAX_ROBOTS} robots, got {len(robots)}")
        if not isinstance(self.known, bool):
            raise TeamError("team", "known", f"known must be true or false, got {_show(self.known)}")
        object.__setattr__(self, "robots", robots)

    # -- construction --------------------------------------------------------------------------------------
    @classmethod
    def default(cls, n: int) -> Team:
        """Today's team of ``n`` robots: default starts, every robot moving every tick, cell sensing."""
        return cls((RobotSpec(),) * n)

    @classmethod
    def from_starts(cls, starts: Iterable[tuple[int, int]]) -> Team:
        """A team that sets only start cells (``--starts``)."""
        return cls(tuple(RobotSpec(start=tuple(s)) for s in starts))

    # -- what the run needs ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.robots)

    @property
    def starts(self) -> tuple[tuple[int, int] | None, ...]:
        """Each robot's start, None where the file gives none (see :func:`validate_team`)."""
        return tuple(r.start for r in self.robots)

    @property
    def periods(self) -> tuple[int, ...] | None:
        """Each robot's speed period for ``world.core.arbitrate``, or None when every robot moves every tick
        (arbitration then takes today's path)."""
        p = tuple(r.speed for r in self.robots)
        return None if all(k == 1 for k in p) else p

    def ranges(self, default_px: float) -> tuple[float, ...] | None:
        """Each robot's transmit range for ``netem.core.Radio``, ``default_px`` where the file gives none;
        None when no robot sets one (the radio then takes today's path)."""
        if all(r.range_px is None for r in self.robots):
            return None
        return tuple(default_px if r.range_px is None else r.range_px for r in self.robots)

    @property
    def is_default(self) -> bool:
        """No robot sets anything: the run is today's, bit for bit."""
        return all(r == RobotSpec() for r in self.robots)

    def visible_to(self, k: int) -> tuple[RobotSpec | None, ...]:
        """What robot ``k`` knows of the team's capabilities: its own spec always, a teammate's only when the
        team is ``known`` (None otherwise: it may learn them through messages).

        Raises:
            IndexError: ``k`` is not a robot of the team.
        """
        if not 0 <= k < len(self.robots):
            raise IndexError(f"robot {k} is not in a team of {len(self.robots)}")
        return tuple(r if (self.known or i == k) else None for i, r in enumerate(self.robots))

    # -- serialisation --------------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        """The JSON file form, ``{"known": ..., "robot": [...]}``, which :meth:`from_json` and
        :func:`read_team` read."""
        return {"known": self.known, "robot": [r.to_json() for r in self.robots]}

    @classmethod
    def from_json(cls, data: Any, source: str = "team") -> Team:
        """A team from parsed JSON or TOML: ``{"known": ..., "robot": [...]}`` or a bare list of robots.

        Raises:
            TeamError: An unknown key, a missing or empty ``robot`` list, a bad value.
        """
        if isinstance(data, list):
            data = {"robot": data}
        if not isinstance(data, Mapping):
            raise TeamError(source, None, "a team is a table with a 'robot' list, or a list of robots")
        for key in data:
            if key not in TOP_KEYS:
                raise TeamError(source, str(key), f"unknown key {str(key)!r} (known: {', '.join(TOP_KEYS)})")
        robots = data.get("robot")
        if not isinstance(robots, list) or not robots:
            raise TeamError(source, "robot", "no robots: give one [[robot]] table per robot, in id order")
        if len(robots) > MAX_ROBOTS:
            raise TeamError(source, "robot", f"{len(robots)} robots, at most {MAX_ROBOTS}")
        known = data.get("known", False)
        if not isinstance(known, bool):
            raise TeamError(source, "known", f"known must be true or false, got {_show(known)}")
        return cls(tuple(RobotSpec.from_json(r, source, i) for i, r in enumerate(robots)), known=known)


# ---------------------------------------------------------------------------------------- what a robot knows

def spec_to_wire(spec: RobotSpec) -> list[Any]:
    """A spec's capabilities as the robots' setup carries them (swarm.protocol): ``[speed, depth, range]``,
    depth 0 for ``cell`` sensing, range None for "the run's range". The start travels apart (every robot's,
    :class:`TeamView`), so the list is 3 small values whatever the maze."""
    return [spec.speed, spec.depth if spec.sensing == "corridor" else 0, spec.range_px]


def spec_from_wire(item: Any, source: str = "setup") -> RobotSpec:
    """The inverse of :func:`spec_to_wire` (start None).

    Raises:
        TeamError: Not ``[speed, depth, range]`` or a bad value.
    """
    if not isinstance(item, list | tuple) or len(item) != 3 or not _is_int(item[1]):
        raise TeamError(source, "robot", f"not [speed, depth, range]: {_show(item)}")
    speed, depth, range_px = item
    if depth:
        return RobotSpec(speed=speed, sensing="corridor", depth=depth, range_px=range_px)
    return RobotSpec(speed=speed, range_px=range_px)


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
            messages). None when the run has no team file: every robot is today's robot.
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


# ------------------------------------------------------------------------------------------------- reading

def read_team(path: str | Path) -> Team:
    """Read a team file (TOML or JSON, see the module docstring); values checked, starts not yet (that needs
    the maze: :func:`validate_team`).

    Raises:
        TeamError: Unreadable, not a regular file, larger than :data:`MAX_TEAM_BYTES`, not TOML/JSON, or bad.
    """
    return read_team_file(path)[0]


def read_team_file(path: str | Path) -> tuple[Team, str]:
    """:func:`read_team`, plus the hex SHA-256 of the bytes it read (the file's content hash, which
    :func:`team_id` names; one read, so the hash is of exactly the team returned).

    Raises:
        TeamError: As :func:`read_team`.
    """
    source = str(path)
    data = _read_regular_file(source)
    return _parse_team(data, source), hashlib.sha256(data).hexdigest()


def team_id(name: str, sha256: str) -> str:
    """A team's id, ``"{name}-{sha256[:12]}"`` like a maze's (``world.maze.Maze.maze_id``): ``name`` is the
    file's stem (characters other than letters, digits, ``.``, ``_`` and ``-`` become ``_``, so the id is a
    folder name), so an edited file is another team."""
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", name) or "team"
    return f"{stem}-{sha256[:12]}"


def team_digest(team: Team) -> str:
    """Hex SHA-256 of a team's canonical JSON (:meth:`Team.to_json`, keys sorted): the content hash of a team
    built in code rather than read from a file."""
    text = json.dumps(team.to_json(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _parse_team(data: bytes, source: str) -> Team:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise TeamError(source, None, f"not UTF-8 text: byte {e.start} is 0x{data[e.start]:02x}") from None
    suffix = Path(source).suffix.lower()
    if suffix == ".toml":
        parsed = _parse_toml(text, source)
    elif suffix == ".json":
        parsed = _parse_json(text, source)
    else:
        try:
            parsed = _parse_json(text, source)
        except TeamError:
            parsed = _parse_toml(text, source)
    return Team.from_json(parsed, source)


_NOT_REGULAR = "not a regular file (a directory, FIFO or device); a team is a file"


def _read_regular_file(source: str) -> bytes:
    try:
        st = os.stat(source)
    except OSError as e:
        raise TeamError(source, None, f"cannot read team file: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise TeamError(source, None, _NOT_REGULAR)
    if st.st_size > MAX_TEAM_BYTES:
        raise TeamError(source, None, f"larger than {MAX_TEAM_BYTES >> 20} MiB, not a team file")
    # The path may have been swapped for a FIFO since the stat: O_NONBLOCK keeps the open from waiting for a
    # writer, and fstat checks what was actually opened.
    try:
        fd = os.open(source, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as e:
        raise TeamError(source, None, f"cannot read team file: {e.strerror or e}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise TeamError(source, None, _NOT_REGULAR)
        chunks, size = [], 0
        while size <= MAX_TEAM_BYTES:  # bounded: stops one byte past the limit
            chunk = os.read(fd, MAX_TEAM_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as e:
        raise TeamError(source, None, f"cannot read team file: {e.strerror or e}") from None
    finally:
        os.close(fd)
    if size > MAX_TEAM_BYTES:
        raise TeamError(source, None, f"larger than {MAX_TEAM_BYTES >> 20} MiB, not a team file")
    return b"".join(chunks)


def _parse_toml(text: str, source: str) -> Any:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise TeamError(source, None, f"not TOML: {e}") from None


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def _parse_json(text: str, source: str) -> Any:
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates)
    except (ValueError, RecursionError) as e:  # JSONDecodeError is a ValueError; so are huge integers
        raise TeamError(source, None, f"not JSON: {e}") from None


def parse_starts(text: str, source: str = "--starts") -> tuple[tuple[int, int], ...]:
    """Start cells from ``"x,y;x,y;..."`` (spaces allowed), robot i's at position i.

    Raises:
        TeamError: An item that is not two integers >= 0, no items, more than :data:`MAX_ROBOTS`.
    """
    items = text.split(";")
    if not text.strip():
        raise TeamError(source, None, "no start cells: give x,y;x,y;... one per robot")
    if len(items) > MAX_ROBOTS:
        raise TeamError(source, None, f"{len(items)} start cells, at most {MAX_ROBOTS}")
    out = []
    for i, item in enumerate(items):
        parts = item.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            x, y = (int(p.strip()) for p in parts)
            if x < 0 or y < 0:
                raise ValueError
        except ValueError:
            reason = f"{item.strip()!r} is not x,y (two integers >= 0)"
            raise TeamError(source, f"starts[{i}]", reason) from None
        out.append((x, y))
    return tuple(out)


# ------------------------------------------------------------------------------------------------- validation

def components(walls: np.ndarray) -> np.ndarray:
    """Connected components of a maze's open cells: int (H, W) labels, one label per region.

    Labels are 0, 1, ... in row-major order of each region's first cell. Moves follow the wall bits and stay
    on the grid (``world.maze.Maze.is_open``).
    """
    rows = np.asarray(walls).tolist()
    H, W = len(rows), len(rows[0])
    label = [[-1] * W for _ in range(H)]
    moves = list(grid.DIRS.values())
    n = 0
    for y0 in range(H):
        for x0 in range(W):
            if label[y0][x0] >= 0:
                continue
            label[y0][x0] = n
            queue = deque([(x0, y0)])
            while queue:
                x, y = queue.popleft()
                for dx, dy, bit in moves:
                    nx, ny = x + dx, y + dy
                    if not rows[y][x] & bit and 0 <= nx < W and 0 <= ny < H and label[ny][nx] < 0:
                        label[ny][nx] = n
                        queue.append((nx, ny))
            n += 1
    return np.array(label, dtype=np.int64)


def validate_team(team: Team, maze_walls: np.ndarray, n_robots: int | None = None,
                  source: str = "team") -> Team:
    """Check a team against a maze and the run's team size; fill in the default starts.

    Args:
        team: The team (a file's, or :meth:`Team.from_starts`).
        maze_walls: The maze's uint8 (H, W) wall bitmask (``Maze.walls``).
        n_robots: The run's team size, or None to take the team's.
        source: Named in errors (the file, or ``--starts``).

    Returns:
        The team with every start filled in: robot i without one gets ``swarm.grid.start_cells(W, H, n)[i]``.

    Raises:
        TeamError: A wrong count, a start outside the maze, two robots on one cell, a start the file gives
            that is walled in or not connected to another robot's start (module docstring).
    """
    walls = np.asarray(maze_walls)
    H, W = walls.shape
    n = len(team)
    if n_robots is not None and n != n_robots:
        noun = "robot" if n == 1 else "robots"
        raise TeamError(source, "robot", f"{n} {noun} in the file, the run has {n_robots}")
    if n > W * H:
        raise TeamError(source, "robot", f"{n} robots do not fit in a {W}x{H} maze")
    given = [s is not None for s in team.starts]
    for i, s in enumerate(team.starts):
        if s is not None and not (s[0] < W and s[1] < H):
            raise TeamError(source, f"robot[{i}].start", f"cell {s} is outside the {W}x{H} maze")
    defaults = grid.start_cells(W, H, n) if not all(given) else []
    starts = [s if s is not None else defaults[i] for i, s in enumerate(team.starts)]
    first: dict[tuple[int, int], int] = {}
    for i, s in enumerate(starts):
        j = first.setdefault(s, i)
        if j != i:
            blame = i if given[i] else j  # two defaults never collide: start_cells gives distinct cells
            other = i if blame == j else j
            whose = "" if given[i] and given[j] else f"; robot {other}'s start is its default"
            raise TeamError(source, f"robot[{blame}].start", f"two robots on {s} (robots {j} and {i}{whose})")
    if any(given):
        label = components(walls)
        size = np.bincount(label.ravel())
        comp = [int(label[y, x]) for x, y in starts]
        walled = [size[c] == 1 for c in comp]
        for i in range(n):
            if given[i] and walled[i]:
                raise TeamError(source, f"robot[{i}].start",
                                f"cell {starts[i]} is walled in (no move leads out of it)")
        # The team region: the region holding the most starts, a tie going to the lowest robot id's. A
        # walled-in default start (2011minos' corner) is today's rule and no part of the test.
        counts: dict[int, int] = {}
        for i in range(n):
            if not walled[i]:
                counts[comp[i]] = counts.get(comp[i], 0) + 1
        if counts:
            ref = max((i for i in range(n) if not walled[i]), key=lambda i: (counts[comp[i]], -i))
            for i in range(n):
                if given[i] and comp[i] != comp[ref]:
                    raise TeamError(source, f"robot[{i}].start",
                                    f"cell {starts[i]} is unreachable from robot {ref}'s start {starts[ref]}")
    robots = tuple(RobotSpec(start=s, speed=r.speed, sensing=r.sensing, depth=r.depth, range_px=r.range_px)
                   for s, r in zip(starts, team.robots))
    return Team(robots, known=team.known)
