"""The agent loop of one robot, free of I/O: sense, merge received messages, decide, send, move.

``swarm.robot`` wraps it in a Zenoh process; ``swarm.sim`` calls it in-process. Both feed it the same bytes,
so a simulated run and a distributed run agree bit for bit.
"""

from __future__ import annotations

from typing import Any

import msgpack

from swarm import seeding
from swarm.grid import BROADCAST, STAY
from swarm.protocol import MAX_RADIO_PAYLOAD, Observation, pack
from swarm.robot.strategies import load
from swarm.robot.strategy import Strategy

# What a strategy's receive() may raise on a malformed (but valid msgpack) message from a teammate.
_BAD_MESSAGE = (ValueError, TypeError, KeyError, IndexError, OverflowError)


class Agent:
    """One robot's mind: its strategy plus the bookkeeping of what it received."""

    def __init__(self, robot_id: int, n_robots: int, width: int, height: int, strategy: str | type[Strategy],
                 seed: int, params: dict[str, Any] | None = None) -> None:
        """``strategy`` is a spec (swarm.robot.strategies.load) or a class; ``params`` its parameters."""
        self.robot_id = robot_id
        cls = load(strategy) if isinstance(strategy, str) else strategy
        self.strategy_id = cls.id
        rng = seeding.stream(seed, seeding.ROBOT, robot_id)
        self.strategy = cls(robot_id, n_robots, width, height, rng, params)
        self.n_robots = n_robots
        self.received = 0
        self.rejected = 0  # undecodable or malformed radio messages, dropped

    def step(self, obs: Observation, inbox: list[tuple[int, bytes]]) -> tuple[int, list[tuple[int, bytes]]]:
        """One tick: returns (move, [(destination or BROADCAST, payload bytes)])."""
        s = self.strategy
        s.observe(obs.t, obs.x, obs.y, obs.walls)
        for src, payload in inbox:
            if src == self.robot_id or not 0 <= src < self.n_robots:
                self.rejected += 1
                continue
            try:
                s.receive(src, msgpack.unpackb(payload, raw=False))
                self.received += 1
            except _BAD_MESSAGE:
                self.rejected += 1
            except Exception:  # msgpack's own errors for garbage bytes
                self.rejected += 1
        move, out = s.decide(obs.t, obs.x, obs.y)
        if move != STAY and not s.map.can_move(obs.x, obs.y, move):
            raise RuntimeError(f"{self.strategy_id} asked to move through a known wall at t={obs.t}")
        encoded = []
        for dst, msg in out:
            payload = pack(msg)
            if len(payload) > MAX_RADIO_PAYLOAD or not (dst == BROADCAST or 0 <= dst < self.n_robots):
                raise RuntimeError(f"{self.strategy_id} produced an invalid message at t={obs.t}")
            encoded.append((dst, payload))
        return move, encoded
