"""A PettingZoo ``ParallelEnv`` over the runtime's cores and bytes (``from swarm.env import parallel_env``).

One agent per robot (``robot_0`` ... ``robot_{N-1}``). Each step is one lockstep tick, the very function
the simulator plays and world's process plays through Zenoh (:func:`swarm.lockstep.play_tick`; tests check
the three agree): every robot's :class:`~swarm.robot.agent.Agent` decides and encodes its
messages (msgpack bytes), the radio (:class:`netem.core.Radio`, the run's profile: range, loss, delay,
bandwidth) decides who receives what and when, the world (:class:`world.core.World`) arbitrates the moves,
and every robot senses its new cell and merges the messages delivered to it.

* **Observations** come from each robot's own knowledge only (its :class:`~swarm.robot.knowledge.KnownMap`,
  fed by its sensing and the messages it received; never the true maze): the features of
  :class:`swarm.robot.policy.PolicyStrategy` (or of the subclass given as ``strategy``), a dict
  ``{"observation": float32 (5, F), "action_mask": int8 (5,)}``; see swarm.robot.policy for the columns.
  With ``obs="window"`` the observation is swarm.robot.window's instead (a flat float32 vector: those
  features, frontier features per move and a local window of the robot's known map and teammates), the very
  function the marl-v1 strategy applies when it deploys a policy trained on it.
* **Actions** are moves, ``Discrete(5)``: STAY, NORTH, EAST, SOUTH, WEST (swarm.grid). A move into a wall
  (``action_mask`` 0) is a stay; a live agent missing from the actions stays.
* **Messages** are not part of the action: the env runs the strategy's own protocol for every robot
  (``PolicyStrategy.messages``: one ``[x, y, walls]`` broadcast per tick), so a policy trained here, deployed
  as a PolicyStrategy subclass whose ``choose`` applies it, sends the same bytes on the real runtime.
* **Rewards**, per agent and step: ``new_cell_reward`` (default 1) if the robot entered a cell no robot had
  stood in before, minus ``step_cost`` (default 0.01) every step; with ``team_reward=True`` every agent gets
  the team's sum. With the defaults an episode's return summed over agents is the cells the team covered
  beyond its start cells minus ``step_cost`` x robots x ticks: a policy that covers the maze in fewer ticks
  earns more.
* **Episodes** end as runs do: every agent is terminated at 99% coverage of the reachable cells
  (``World.complete``) and truncated at ``max_ticks`` (or at ``max_ticks`` only, ``stop_on_coverage=False``);
  agents never leave earlier. An episode plays at least one step.
* **Run options**: every setting of a run (swarm.config.resolve_run) is the env's too: a team
  (``team=``: speed periods, corridor sensing, transmit ranges, starts), ``starts``, the radio's profile, file
  and settings; the env plays them as swarm.sim and the processes do. A strategy that fails (raises, or
  breaks the contract) raises :class:`swarm.robot.agent.StrategyFailure` from ``reset`` or ``step``.
* **Seeding**: ``reset(seed=s)`` runs the episode of run seed ``s``, with the runtime's swarm.seeding streams
  (netem's loss draws, each robot's own stream): with the same actions it is the episode ``python -m
  swarm.run --seed s`` runs. ``reset()`` without a seed takes the next seed (the first: the configuration's,
  default 1), so a sequence of resets is reproducible too.

``env.config`` is the episode's :class:`~swarm.config.RunConfig` (what ``config.json`` of the same run holds);
with ``record=True`` the env keeps ``rows`` (metrics.csv rows, world.metrics) and ``trajectories``
``(tick, robot, x, y)`` like :class:`swarm.sim.SimResult`. PettingZoo is an optional dependency
(``pip install -e '.[rl]'``), imported when the first env is made.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from netem.core import Radio
from swarm import seeding
from swarm.config import ConfigError, RunConfig, load_config_maze, resolve_run
from swarm.grid import STAY
from swarm.lockstep import Lockstep, begin, play_tick
from swarm.robot import window
from swarm.robot.policy import FEATURES, N_MOVES, PolicyStrategy
from swarm.robot.strategies import load
from swarm.sim import Robots
from world.maze import Maze, render_ascii

#: The strategy whose features, memory and messages the env runs by default.
DEFAULT_STRATEGY = "swarm.robot.policy:PolicyStrategy"
#: What ``obs=`` may name: the strategy's move features, or swarm.robot.window's observation.
OBSERVATIONS = ("features", "window")
_MAX_SEED = 2**63


def agent_name(k: int) -> str:
    return f"robot_{k}"


def parallel_env(maze: str | Maze = "2013japan", strategy: str = DEFAULT_STRATEGY, *,
                 params: Mapping[str, Any] | None = None, robots: int = 4, seed: int = 1,
                 max_ticks: int = 1000, loss: float | None = 0.0, range_px: float | None = None,
                 config: RunConfig | None = None, new_cell_reward: float = 1.0, step_cost: float = 0.01,
                 team_reward: bool = False, record: bool = False, render_mode: str | None = None,
                 team: Any = None, starts: list[tuple[int, int]] | None = None, stop_on_coverage: bool = True,
                 obs: str = "features", **radio: Any):
    """A :class:`MazeSwarmEnv` (see the module docstring).

    Args:
        maze: A shipped maze name, a file path or a Maze.
        strategy: Spec of a :class:`~swarm.robot.policy.PolicyStrategy` subclass (any form
            swarm.robot.strategies.load takes): its features are the observations, its messages the radio.
        params: That strategy's parameters.
        robots: Team size (agents).
        seed: The first episode's run seed (``reset(seed=...)`` overrides it).
        max_ticks: Truncation horizon.
        loss: Per-receiver loss probability (None: the profile's).
        range_px: Radio range in CORE canvas pixels (None: the profile's, 1500).
        config: A resolved run configuration to use instead of the settings above (e.g. a run's
            config.json via swarm.config.read_config); its strategy must be a PolicyStrategy.
        new_cell_reward: Reward for entering a cell no robot had stood in.
        step_cost: Subtracted from every agent's reward every step.
        team_reward: Give every agent the team's summed reward.
        record: Keep ``rows`` and ``trajectories`` of the episode.
        render_mode: None or ``"ansi"`` (``render()`` returns the maze with the robots as text).
        team: A team file or swarm.team.Team (speed periods, corridor sensing, transmit ranges, starts),
            played as swarm.sim and the processes play it.
        starts: Start cells (without a team).
        stop_on_coverage: End at 99% coverage (False: always ``max_ticks`` ticks).
        obs: ``"features"`` (the strategy's 5 x 8 move features) or ``"window"`` (swarm.robot.window).
        **radio: Further radio settings of swarm.config.resolve_run (``profile``, ``radio_file``,
            ``loss_model``, ``delay_us``, ...).

    Raises:
        swarm.config.ConfigError: Settings that do not make a run, or a strategy that is not a PolicyStrategy.
        ImportError: PettingZoo is not installed.
    """
    if config is None:
        config = resolve_run(maze, strategy, params=params, robots=robots, seed=seed, max_ticks=max_ticks,
                             stop_on_coverage=stop_on_coverage, starts=starts, team=team, loss=loss,
                             range_px=range_px, **radio)
    return _env_class()(config, maze if isinstance(maze, Maze) else None, new_cell_reward=new_cell_reward,
                        step_cost=step_cost, team_reward=team_reward, record=record, render_mode=render_mode,
                        obs=obs)


class _Episodes:
    """Everything of the env except PettingZoo's base class, which is imported lazily (:func:`_env_class`)."""

    metadata = {"name": "mazeswarm_v1", "render_modes": ["ansi"], "is_parallelizable": True}

    def __init__(self, config: RunConfig, maze: Maze | None, *, new_cell_reward: float, step_cost: float,
                 team_reward: bool, record: bool, render_mode: str | None, obs: str = "features") -> None:
        from gymnasium import spaces

        cls = load(config.strategy_spec)
        if not issubclass(cls, PolicyStrategy):
            raise ConfigError(f"swarm.env drives PolicyStrategy subclasses (swarm.robot.policy); "
                              f"{config.strategy_spec!r} is {cls.__module__}.{cls.__name__}")
        if config.clock != "lockstep":
            raise ConfigError("swarm.env plays the lockstep clock only")
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        if obs not in OBSERVATIONS:
            raise ValueError(f"obs must be one of {', '.join(OBSERVATIONS)}, got {obs!r}")
        self.obs = obs
        self.config = config
        self.maze = maze if maze is not None else load_config_maze(config)
        self.strategy_class = cls
        self.new_cell_reward, self.step_cost = float(new_cell_reward), float(step_cost)
        self.team_reward = team_reward
        self.record = record
        self.render_mode = render_mode
        self.possible_agents = [agent_name(k) for k in range(config.robots)]
        self.agents: list[str] = []
        shape = (N_MOVES, len(FEATURES)) if obs == "features" else (window.OBS_SIZE,)
        obs_space = spaces.Dict({"observation": spaces.Box(0.0, 1.0, shape, np.float32),
                                 "action_mask": spaces.MultiBinary(N_MOVES)})
        self._obs_spaces = {a: obs_space for a in self.possible_agents}
        self._act_spaces = {a: spaces.Discrete(N_MOVES) for a in self.possible_agents}
        self._next_seed = config.seed
        self.world = None  # world.core.World of the episode (after reset)
        self.lockstep: Lockstep | None = None

    # -- PettingZoo API ----------------------------------------------------------------------------------
    def observation_space(self, agent: str):
        return self._obs_spaces[agent]

    def action_space(self, agent: str):
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start the episode of run seed ``seed`` (None: the next seed); returns (observations, infos)."""
        if seed is not None:
            if (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))
                    or not 0 <= seed < _MAX_SEED):
                raise ValueError(f"seed must be an integer in [0, 2^63), got {seed!r}")
            self._next_seed = int(seed)
        cfg = self.config = replace(self.config, seed=self._next_seed)
        self._next_seed = (self._next_seed + 1) % _MAX_SEED
        maze = self.maze
        H, W = maze.walls.shape
        self.lockstep = Lockstep(cfg, maze, keep=self.record)
        self.world = self.lockstep.world
        self.radio = Radio(cfg.robots, cfg.radio, seeding.stream(cfg.seed, seeding.NETEM),
                           maze.walls if cfg.radio.loss_model == "walls" else None, cfg.ranges)
        self._minds = _Steered(Robots.of(cfg, maze, self.strategy_class).agents)
        self.robots = self._minds.agents
        self.covered = np.zeros((H, W), dtype=bool)
        for x, y in cfg.starts:
            self.covered[y, x] = True
        self.agents = list(self.possible_agents)
        begin(self.lockstep, self._minds)
        return self._observations(), {a: {} for a in self.agents}

    @property
    def rows(self) -> list[dict]:
        """The episode's metrics rows (with ``record``; world.metrics), tick 0 first."""
        return self.lockstep.rows if self.lockstep is not None else []

    @property
    def trajectories(self) -> list[tuple[int, int, int, int]]:
        """The episode's ``(tick, robot, x, y)`` (with ``record``), as swarm.sim.SimResult's."""
        return self.lockstep.trajectories if self.lockstep is not None else []

    def step(self, actions: Mapping[str, Any]):
        """One tick of every live agent: (observations, rewards, terminations, truncations, infos).

        Raises:
            ValueError: An action outside the action space (``Discrete(5)``: an integer 0..4), naming the
                agent.
            swarm.robot.agent.StrategyFailure: The strategy failed (as it fails a run).
        """
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset()")
        world = self.world
        moves = {}
        for k in world.live_cells():
            name = self.possible_agents[k]
            move = actions.get(name, STAY)
            if isinstance(move, (bool, np.bool_)) or not self._act_spaces[name].contains(move):
                raise ValueError(f"{name}: action {move!r} is not in the action space, an integer "
                                 f"0..{N_MOVES - 1} (STAY, NORTH, EAST, SOUTH, WEST)")
            moves[k] = int(move)
        self._minds.moves = moves
        end = play_tick(self.lockstep, self._minds, self.radio)
        live = world.live_cells()
        rewards = {}
        for k, (x, y) in live.items():
            new = not self.covered[y, x]
            self.covered[y, x] = True
            rewards[self.possible_agents[k]] = (self.new_cell_reward if new else 0.0) - self.step_cost
        if self.team_reward:
            total = sum(rewards.values())
            rewards = dict.fromkeys(rewards, total)
        done, cut = end == "coverage", end == "max-ticks"
        names = list(self.agents)
        obs = self._observations()
        terminations = dict.fromkeys(names, done)
        truncations = dict.fromkeys(names, cut)
        if done or cut:
            self.agents = []
        return obs, rewards, terminations, truncations, {a: {} for a in names}

    def render(self) -> str | None:
        """``"ansi"``: the maze (tcp4me text) with each robot's id in its cell and ``.`` on covered cells."""
        if self.render_mode is None or self.world is None:
            return None
        lines = [list(line) for line in render_ascii(self.maze).splitlines()]
        H, W = self.maze.walls.shape
        for y in range(H):
            for x in range(W):
                if self.covered[y, x]:
                    lines[2 * y + 1][2 * x + 1] = "."
        for k, (x, y) in self.world.live_cells().items():
            lines[2 * y + 1][2 * x + 1] = str(k % 10)
        return "\n".join("".join(line) for line in lines) + "\n"

    def close(self) -> None:
        pass

    # -- the robots' side ------------------------------------------------------------------------------
    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        """Every live robot's observation: the features of what it knows (it sensed its cell and merged its
        deliveries in the tick's last step)."""
        if self.obs == "window":
            return {self.possible_agents[k]: window.window_observation(self.robots[k].strategy)
                    for k in self._minds.obs}
        return {self.possible_agents[k]: self.robots[k].strategy.observation() for k in self._minds.obs}


class _Steered(Robots):
    """The env's robots: each decides the move its agent's action gave it (PolicyStrategy.steer), and senses
    after the last tick too (the final observations the env returns)."""

    def __init__(self, agents) -> None:
        super().__init__(agents)
        self.moves: dict[int, int] = {}  # robot -> the move its action asks for this tick

    def sense(self, observations, inbox, final: bool) -> None:
        super().sense(observations, inbox, False)

    def decide(self, t, cells):
        for k in cells:
            self.agents[k].strategy.steer(self.moves.get(k, STAY))
        return super().decide(t, cells)


@functools.cache
def _env_class() -> type:
    try:
        from pettingzoo import ParallelEnv
    except ImportError:
        raise ImportError("swarm.env needs PettingZoo: pip install -e '.[rl]'") from None

    class MazeSwarmEnv(_Episodes, ParallelEnv):
        """The mazeswarm PettingZoo ParallelEnv (swarm.env's module docstring); make one with parallel_env."""

    MazeSwarmEnv.__module__, MazeSwarmEnv.__qualname__ = __name__, "MazeSwarmEnv"
    return MazeSwarmEnv


def __getattr__(name: str) -> Any:
    if name == "MazeSwarmEnv":  # the class, for isinstance checks and pickling; PettingZoo imported here
        return _env_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["DEFAULT_STRATEGY", "MazeSwarmEnv", "agent_name", "parallel_env"]  # noqa: F822 (module __getattr__)
