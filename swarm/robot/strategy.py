"""The strategy interface every exploration strategy implements.

A strategy sees only what its robot knows: the observation of its own cell each tick and the radio messages it
received (already decoded from msgpack). Each tick the agent loop calls, in order:

1. :meth:`Strategy.receive` once per delivered message (a malformed message may raise ValueError, TypeError,
   KeyError or IndexError: the agent drops and counts it);
2. :meth:`Strategy.decide` with the robot's sensed cell, returning the move and the outgoing messages.

Messages are (destination robot or BROADCAST, msgpack-able object); their encoded size is what netem counts.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from swarm.grid import STAY
from swarm.robot.knowledge import KnownMap

Outgoing = list[tuple[int, Any]]


class Strategy(ABC):
    """Base class: keeps the robot's :class:`KnownMap` and the last known cells of teammates."""

    #: Versioned id, e.g. "dfs-v1": bump the version whenever behaviour changes results.
    id: ClassVar[str] = "base-v0"

    def __init__(self, robot_id: int, n_robots: int, width: int, height: int, rng: np.random.Generator) -> None:
        self.robot_id = robot_id
        self.n_robots = n_robots
        self.map = KnownMap(width, height)
        self.rng = rng
        self.teammates: dict[int, tuple[int, int, int]] = {}  # robot -> (x, y, tick heard)
        self.t = 0

    def receive(self, src: int, msg: Any) -> None:
        """Merge one received message. The default understands ``[x, y]`` and ``[x, y, walls]`` marks."""
        if not isinstance(msg, list) or len(msg) not in (2, 3) or any(type(v) is not int for v in msg):
            raise ValueError("not an [x, y] or [x, y, walls] mark")
        self.merge_cell(src, msg[0], msg[1], msg[2] if len(msg) == 3 else None)

    def merge_cell(self, src: int, x: int, y: int, walls: int | None = None) -> None:
        """A teammate stood in (x, y) (and saw ``walls`` there): mark it explored, learn its walls.

        Walls that contradict what this robot sensed itself are rejected (ValueError), never merged.
        """
        if not self.map.inside(x, y) or (walls is not None and not 0 <= walls <= 15):
            raise ValueError("bad cell or walls")
        if walls is not None:
            if self.map.sensed[y, x]:
                if int(self.map.walls[y, x]) != walls:
                    raise ValueError("walls contradict what this robot knows of the cell")
            else:
                self.map.sense(x, y, walls)
        self.map.mark(x, y)
        self.teammates[src] = (x, y, self.t)

    def observe(self, t: int, x: int, y: int, walls: int) -> None:
        """Sense the current cell (called by the agent before decide)."""
        self.t = t
        self.map.sense(x, y, walls)
        self.map.mark(x, y, own=True)

    @abstractmethod
    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """Choose the move (STAY, NORTH, EAST, SOUTH, WEST) and the messages to send at tick t."""


class Idle(Strategy):
    """Stays put and says nothing: a baseline for benchmarks of the runtime itself."""

    id = "idle-v1"

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        return STAY, []
