"""The agent loop of one robot, free of I/O: sense, merge received messages, decide, send, move.

``swarm.robot`` wraps it in a Zenoh process; ``swarm.sim`` calls it in-process. Both feed it the same bytes,
so a simulated run and a distributed run agree bit for bit.

Heterogeneous teams (swarm.team): the agent hands the strategy what its robot knows of the team
(``Strategy.join_team``, from the robot's setup), feeds the extra cells a corridor-sensing robot sees into its
map (``Strategy.see``: walls sensed, nothing marked visited), and on a tick its speed period does not let it
move asks the strategy to ``hold`` instead of ``decide``. A robot of today's team takes none of these paths.
"""

from __future__ import annotations

from typing import Any

import msgpack

from swarm import seeding
from swarm.grid import BROADCAST, STAY
from swarm.protocol import MAX_RADIO_PAYLOAD, Observation, RobotSetup, pack
from swarm.robot.strategies import load
from swarm.robot.strategy import Strategy
from swarm.team import TeamView, make_view

# What a strategy's receive() may raise on a malformed (but valid msgpack) message from a teammate.
_BAD_MESSAGE = (ValueError, TypeError, KeyError, IndexError, OverflowError)


class Agent:
    """One robot's mind: its strategy plus the bookkeeping of what it received."""

    def __init__(self, robot_id: int, n_robots: int, width: int, height: int, strategy: str | type[Strategy],
                 seed: int, params: dict[str, Any] | None = None, view: TeamView | None = None) -> None:
        """``strategy`` is a spec (swarm.robot.strategies.load) or a class; ``params`` its parameters;
        ``view`` what the robot knows of its team (None: today's team, default starts)."""
        self.robot_id = robot_id
        cls = load(strategy) if isinstance(strategy, str) else strategy
        self.strategy_id = cls.id
        rng = seeding.stream(seed, seeding.ROBOT, robot_id)
        self.strategy = cls(robot_id, n_robots, width, height, rng, params)
        self.period = 1  # its speed period: it may move on ticks t with t % period == 0
        if view is not None:
            self.strategy.join_team(view)
            self.period = view.me.speed
        self.n_robots = n_robots
        self.received = 0
        self.rejected = 0  # undecodable or malformed radio messages, dropped

    def step(self, obs: Observation, inbox: list[tuple[int, bytes]]) -> tuple[int, list[tuple[int, bytes]]]:
        """One tick: returns (move, [(destination or BROADCAST, payload bytes)])."""
        self.sense(obs, inbox)
        return self.act(obs)

    def sense(self, obs: Observation, inbox: list[tuple[int, bytes]]) -> None:
        """The first half of a tick: sense the cell, merge the received messages (swarm.env looks at the
        robot's knowledge between the halves)."""
        s = self.strategy
        s.observe(obs.t, obs.x, obs.y, obs.walls)
        if obs.sightings:
            s.see(obs.sightings)
        me, n = self.robot_id, self.n_robots
        valid = [(src, payload) for src, payload in inbox if src != me and 0 <= src < n]
        self.rejected += len(inbox) - len(valid)
        if s.receive_packed(valid):  # one vectorised merge, the same as the loop below
            self.received += len(valid)
            return
        for src, payload in valid:
            try:
                s.receive(src, msgpack.unpackb(payload, raw=False))
                self.received += 1
            except _BAD_MESSAGE:
                self.rejected += 1
            except Exception:  # msgpack's own errors for garbage bytes
                self.rejected += 1

    def act(self, obs: Observation) -> tuple[int, list[tuple[int, bytes]]]:
        """The second half of a tick: decide (or hold, on a tick its speed period does not let it move), check
        the move and the messages, encode them."""
        s = self.strategy
        if self.period == 1 or obs.t % self.period == 0:
            move, out = s.decide(obs.t, obs.x, obs.y)
        else:
            move, out = s.hold(obs.t, obs.x, obs.y)  # a move here is refused and counted (blocked_speed)
        if move != STAY and not s.map.can_move(obs.x, obs.y, move):
            raise RuntimeError(f"{self.strategy_id} asked to move through a known wall at t={obs.t}")
        encoded = []
        for dst, msg in out:
            payload = pack(msg)
            if len(payload) > MAX_RADIO_PAYLOAD or not (dst == BROADCAST or 0 <= dst < self.n_robots):
                raise RuntimeError(f"{self.strategy_id} produced an invalid message at t={obs.t}")
            encoded.append((dst, payload))
        return move, encoded


def agent_from_setup(robot_id: int, n_robots: int, width: int, height: int, strategy: str | type[Strategy],
                     setup: RobotSetup) -> Agent:
    """The agent a robot's setup asks for, with what it knows of its team (the robot process and the
    simulator both build their agents here, so they agree).

    Raises:
        swarm.team.TeamError: The setup's team part does not fit the team size (a ValueError).
    """
    view = None
    if setup.me is not None or setup.starts is not None:
        view = make_view(robot_id, n_robots, width, height, setup.me, setup.team, setup.starts)
    return Agent(robot_id, n_robots, width, height, strategy, setup.seed, setup.params, view)
