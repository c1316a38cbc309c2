"""A team's data model: :class:`RobotSpec` (one robot's capabilities) and :class:`Team` (all of them,
in robot-id order), frozen and checked on construction, and :class:`TeamError`. Pure."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm.grid import MAX_ROBOTS

SENSING = ("cell", "corridor")
#: Corridor sensing's default depth: cells seen beyond the robot's own along each straight line. Three cells
#: is what a micromouse's forward distance sensors resolve reliably (about 50 cm at 18 cm per cell).
DEFAULT_DEPTH = 3
#: Largest corridor depth. It bounds an observation to 1 + 4 * 64 cells whatever the maze, and exceeds the
#: side of every shipped maze (32 at most), so ``depth = 64`` means "until the wall" on all of them.
MAX_DEPTH = 64
#: Largest speed period: a robot that may move once every 10,000 ticks already never moves in a default run.
MAX_SPEED = 10_000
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
    """One robot's capabilities. The defaults are the default robot.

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
        """The default team of ``n`` robots: default starts, every robot moving every tick, cell sensing."""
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
        (arbitration then takes the default path)."""
        p = tuple(r.speed for r in self.robots)
        return None if all(k == 1 for k in p) else p

    def ranges(self, default_px: float) -> tuple[float, ...] | None:
        """Each robot's transmit range for ``netem.core.Radio``, ``default_px`` where the file gives none;
        None when no robot sets one (the radio then takes the default path)."""
        if all(r.range_px is None for r in self.robots):
            return None
        return tuple(default_px if r.range_px is None else r.range_px for r in self.robots)

    @property
    def is_default(self) -> bool:
        """No robot sets anything: the run is the default run, bit for bit."""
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
