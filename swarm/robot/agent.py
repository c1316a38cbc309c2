"""The agent loop of one robot, free of I/O: sense, merge received messages, decide, send, move.

``swarm.robot`` wraps it in a Zenoh process; ``swarm.sim`` calls it in-process. Both feed it the same bytes,
so a simulated run and a distributed run agree bit for bit.

Heterogeneous teams (swarm.team): the agent hands the strategy what its robot knows of the team
(``Strategy.join_team``, from the robot's setup), feeds the extra cells a corridor-sensing robot sees into its
map (``Strategy.see``: walls sensed, nothing marked visited), and on a tick its speed period does not let it
move asks the strategy to ``hold`` instead of ``decide``. A robot of the default team takes none of these paths.
"""

from __future__ import annotations

import functools
import numbers
import threading
from typing import Any

import msgpack

from swarm import seeding
from swarm.grid import BROADCAST, STAY, WEST
from swarm.protocol import MAX_RADIO_PAYLOAD, Observation, RobotSetup, pack
from swarm.robot import kernels, search
from swarm.robot.batch_merge import Inbox
from swarm.robot.comm import unwrap_payloads
from swarm.robot.strategies import load
from swarm.robot.strategy import Strategy, StrategyError
from swarm.team import TeamView, make_view

N_MOVES = WEST + 1  # STAY, NORTH, EAST, SOUTH, WEST (swarm.grid)

# What a strategy's receive() may raise on a malformed (but valid msgpack) message from a teammate: its own
# decoding of the message's content (swarm.robot.strategy). Anything else it raises is a bug in the strategy.
_BAD_MESSAGE = (ValueError, TypeError, KeyError, IndexError, OverflowError)
# A strategy's code must not end the robot's process or the simulator by raising SystemExit: that is a failure
# of the strategy like any other. (KeyboardInterrupt stays the user's.)
_STRATEGY_ERRORS = (Exception, SystemExit)


class StrategyFailure(RuntimeError):
    """A robot's strategy failed: it raised, or broke the contract (a move that is not one, through a known
    wall, a message that cannot be encoded or sent). ``str(e)`` is one line naming the strategy, the robot,
    the tick and the error; every engine fails the run with it."""

    def __init__(self, strategy: str, robot: int, t: int | None, what: str) -> None:
        at = "" if t is None else f" at tick {t}:"
        super().__init__(" ".join(f"strategy {strategy} of robot {robot} failed{at} {what}".split()))
        self.strategy, self.robot, self.t = strategy, robot, t


#: One robot's half-tick at a time in a process. The compiled kernels keep process-wide scratch buffers (per map
#: size) and run without the GIL, and several kernel calls and the Python reading their buffers make one
#: half-tick: two threads stepping agents at once (a Dask worker with several threads running simulator
#: episodes, a user's threads) would overwrite each other's searches and sweeps, and their episodes would
#: silently differ from the same episodes played alone (tests/test_thread_safety.py). Taking turns per
#: half-tick is what the simulator already does with its robots; the GIL left no parallelism to lose.
_ONE_AT_A_TIME = threading.RLock()  # (re-entrant: a plug-in may step an agent of its own inside its tick)


def _in_turn(method):
    @functools.wraps(method)
    def in_turn(*args, **kwargs):
        with _ONE_AT_A_TIME:
            return method(*args, **kwargs)
    return in_turn


def _error(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}" if str(e) else type(e).__name__


class Agent:
    """One robot's mind: its strategy plus the bookkeeping of what it received."""

    def __init__(self, robot_id: int, n_robots: int, width: int, height: int, strategy: str | type[Strategy],
                 seed: int, params: dict[str, Any] | None = None, view: TeamView | None = None) -> None:
        """``strategy`` is a spec (swarm.robot.strategies.load) or a class; ``params`` its parameters;
        ``view`` what the robot knows of its team (None: the default team, default starts)."""
        self.robot_id = robot_id
        cls = load(strategy) if isinstance(strategy, str) else strategy
        self.strategy_id = cls.id
        rng = seeding.stream(seed, seeding.ROBOT, robot_id)
        # The compiled kernels (the searches', the merge's and the learners'), loaded here at set-up, once per
        # process (swarm.robot.batch_merge's merge runs in them from the first tick). Without them maps this
        # large reach csgraph's searches: scipy is imported here, at setup, not inside a later tick in which a
        # whole team crosses the threshold at once (~0.3 s of CPU a robot); with them no search needs it.
        if kernels.load() is None and width * height >= search.PYTHON_BELOW:
            search.load_csgraph()
        try:
            self.strategy = cls(robot_id, n_robots, width, height, rng, params)
            self.period = 1  # its speed period: it may move on ticks t with t % period == 0
            if view is not None:
                self.strategy.join_team(view)
                self.period = view.me.speed
        except StrategyError:  # parameters it does not accept: a configuration error, said as such
            raise
        except _STRATEGY_ERRORS as e:
            raise StrategyFailure(self.strategy_id, robot_id, None, f"while starting: {_error(e)}") from e
        self.n_robots = n_robots
        self.received = 0
        self.rejected = 0  # undecodable or malformed radio messages, dropped

    def step(self, obs: Observation, inbox: list[tuple[int, bytes]] | Inbox
             ) -> tuple[int, list[tuple[int, bytes]]]:
        """One tick: returns (move, [(destination or BROADCAST, payload bytes)]). ``inbox``: the tick's
        delivered ``(src, payload)`` messages, or an Inbox holding them packed (swarm.robot.wire)."""
        self.sense(obs, inbox)
        return self.act(obs)

    @_in_turn
    def sense(self, obs: Observation, inbox: list[tuple[int, bytes]] | Inbox) -> None:
        """The first half of a tick: sense the cell, merge the received messages (swarm.env looks at the
        robot's knowledge between the halves).

        A message that is not msgpack, or that the strategy's ``receive`` rejects as malformed (ValueError,
        TypeError, KeyError, IndexError, OverflowError: swarm.robot.strategy), is dropped and counted in
        ``rejected``; anything else ``receive`` raises is a failure of the strategy. A message with repeated
        marks (swarm.robot.comm) is taken apart first: its base goes the same way, and the repeated marks of
        every accepted message are merged after all of the tick's messages, in order, on either path (a
        malformed repeat part drops the message, counted).

        Raises:
            StrategyFailure: The strategy's code failed.
        """
        s = self.strategy
        try:
            s.observe(obs.t, obs.x, obs.y, obs.walls)
            if obs.sightings:
                s.see(obs.sightings)
        except _STRATEGY_ERRORS as e:
            raise self._failure(obs.t, f"while sensing: {_error(e)}") from e
        me, n = self.robot_id, self.n_robots
        repeats: dict[int, list[tuple[int, int, int]]] = {}
        if (type(inbox) is Inbox and inbox.teammates_only(me, n)
                and not (inbox.wrapped and "comm" in s.params)):
            # Still packed (swarm.robot.wire), and its scan found what the checks below would: every source a
            # teammate, no wrapped payload. The built-ins' merge reads the payloads where they lie.
            try:
                merged = s.receive_inbox(inbox)
            except _STRATEGY_ERRORS as e:
                raise StrategyFailure(self.strategy_id, self.robot_id, obs.t,
                                      f"in receive_packed: {_error(e)}") from e
            if merged:
                self.received += inbox.k
                return
            valid = inbox.messages()  # (the list those checks would leave)
        else:
            if type(inbox) is Inbox:
                inbox = inbox.messages()
            srcs = [src for src, _ in inbox]
            if set(map(type, srcs)) <= {int} and (not srcs or (me not in srcs and min(srcs) >= 0
                                                                and max(srcs) < n)):
                # every source a teammate (the usual tick)
                valid = inbox if type(inbox) is list else list(inbox)
            else:
                valid = [(src, payload) for src, payload in inbox if src != me and 0 <= src < n]
            self.rejected += len(inbox) - len(valid)
            if "comm" in s.params:  # only a strategy that declares the family (swarm.robot.comm) reads its
                # wrapper: a plug-in's own messages of the same shape stay its own
                valid, repeats, bad = unwrap_payloads(valid, s.map.width)
                self.rejected += bad
        try:
            merged = s.receive_packed(valid)  # one vectorised merge, the same as the loop below
        except _STRATEGY_ERRORS as e:
            raise StrategyFailure(self.strategy_id, self.robot_id, obs.t, f"in receive_packed: {_error(e)}") from e
        if merged:
            self.received += len(valid)
            if repeats:
                self._merge_repeats(obs.t, [marks for _, marks in sorted(repeats.items())])
            return
        accepted = []
        for i, (src, payload) in enumerate(valid):
            try:
                msg = msgpack.unpackb(payload, raw=False)
            except Exception:  # msgpack's own errors for garbage bytes (several classes, not all ValueError)
                self.rejected += 1
                continue
            try:
                s.receive(src, msg)
                self.received += 1
                if i in repeats:
                    accepted.append(repeats[i])
            except _BAD_MESSAGE:
                self.rejected += 1
            except _STRATEGY_ERRORS as e:
                raise StrategyFailure(self.strategy_id, self.robot_id, obs.t,
                                      f"in receive: {_error(e)}") from e
        if accepted:
            self._merge_repeats(obs.t, accepted)

    def _merge_repeats(self, t: int, batches: list[list[tuple[int, int, int]]]) -> None:
        try:
            for marks in batches:
                self.strategy.merge_repeats(marks)
        except _STRATEGY_ERRORS as e:
            raise StrategyFailure(self.strategy_id, self.robot_id, t, f"in merge_repeats: {_error(e)}") from e

    @_in_turn
    def act(self, obs: Observation) -> tuple[int, list[tuple[int, bytes]]]:
        """The second half of a tick: decide (or hold, on a tick its speed period does not let it move), check
        the move and the messages, encode them.

        Raises:
            StrategyFailure: The strategy raised, or returned something that is not a move and messages.
        """
        s = self.strategy
        try:
            if self.period == 1 or obs.t % self.period == 0:
                move, out = s.decide(obs.t, obs.x, obs.y)
            else:
                move, out = s.hold(obs.t, obs.x, obs.y)  # a move here is refused and counted (blocked_speed)
            if getattr(s, "comm_gate", None) is not None:  # the communication family (swarm.robot.comm): talk less
                out = s.talk(obs.t, obs.x, obs.y, out)
        except _STRATEGY_ERRORS as e:
            raise self._failure(obs.t, f"in decide: {_error(e)}") from e
        if type(move) is not int:
            if not isinstance(move, numbers.Integral) or isinstance(move, bool):
                raise self._failure(obs.t, f"decide returned move {move!r}, not one of {STAY}..{N_MOVES - 1}")
            move = int(move)
        if not 0 <= move < N_MOVES:
            raise self._failure(obs.t, f"decide returned move {move!r}, not one of {STAY}..{N_MOVES - 1}")
        if move != STAY and not s.map.can_move(obs.x, obs.y, move):
            raise self._failure(obs.t, "asked to move through a known wall")
        encoded = []
        try:
            for dst, msg in out:
                try:
                    payload = pack(msg)
                except Exception as e:
                    raise self._failure(obs.t, f"sent a message msgpack cannot encode ({_error(e)})") from e
                to_robot = type(dst) is int and (dst == BROADCAST or 0 <= dst < self.n_robots)
                if len(payload) > MAX_RADIO_PAYLOAD or not to_robot:
                    raise self._failure(obs.t, "produced an invalid message (too large, or to no robot)")
                encoded.append((dst, payload))
        except (TypeError, ValueError) as e:  # messages that are not (destination, message) pairs
            raise self._failure(obs.t, f"decide returned messages that are not (destination, message) "
                                       f"pairs: {_error(e)}") from e
        return move, encoded

    def _failure(self, t: int, what: str) -> StrategyFailure:
        return StrategyFailure(self.strategy_id, self.robot_id, t, what)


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
