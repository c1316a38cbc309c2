"""The run configuration: everything that decides a run's results, resolved once, written to ``config.json``.

A :class:`RunConfig` is pure and serialisable (``to_json`` / ``from_json``, unknown keys are an error). It is
made in one place, :func:`resolve_run`, from the settings a user gave (flags, a radio file, strategy
parameters), and then every process runs by it:

* ``python -m swarm.run`` (and the experiments) resolve it before anything starts, write it to the run's
  ``config.json`` and hand that file to world (``--config``);
* world (started by hand, by compose, or by the launcher) is the configuration's authority: it resolves it from
  its own flags or reads ``--config``, merges what netem was told about the radio (netem's ``--loss``,
  ``--radio`` ... flags, asked over Zenoh before the start; a setting both were given with different values is
  an error), writes ``config.json``, and sends each process its part with the episode's first message: netem
  the radio, the seed and the team size, each robot its strategy, parameters and seed (swarm.protocol);
* netem and the robots hold no run settings of their own, so nothing they run by can differ from the record.

A RunConfig checks itself when it is made (``__post_init__``, so also ``from_json`` and
``dataclasses.replace``) with the command line's rules and words: seeds are integers in [0, ``MAX_SEED``]
(what the wire format and numpy both take), ``max_ticks`` and ``robots`` integers in their flags' ranges,
``stop_on_coverage`` a boolean, ``tick_ms`` a number in netem's range (a bool, a float for an integer or a
string for a boolean is refused, never coerced), start cells inside the maze and distinct, and the strategy
spec loadable with parameters it declares, its id and label the configuration's. So a config.json, compose,
swarm.env and Python callers are refused in one line before any process starts, as a flag is.

``strategy`` is the strategy's label, its versioned id plus the parameters that differ from their defaults
(``commrl-v1[share_q=false]``), the name results carry; ``strategy_spec`` is how robot processes load it.

A heterogeneous team (``--team FILE``, swarm.team, docs/teams.md) is part of the configuration: ``team`` is
the validated team (its starts filled in, also in ``starts``), ``team_id`` names its content
(``name-sha256[:12]`` of the file's bytes, like ``maze_id``) and ``team_file`` where it was read. Without
a team file all three are None and ``config.json`` holds none of their keys, so a default run's file is byte
for byte what it was before teams existed; ``--starts`` alone sets only ``starts``.
"""

from __future__ import annotations

import json
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from netem.config import RadioConfigError, resolve_profile
from netem.core import MAX_TICK_S, MIN_TICK_S, RadioProfile
from swarm import grid
from swarm.paths import MAX_CONFIG_BYTES, PathError, read_bounded
from swarm.robot.strategies import StrategyError, builtin_id, load, strategy_label
from swarm.robot.strategies import label as label_of
from swarm.robot.strategy import check_params, setup_params
from swarm.team import (
    Team,
    TeamError,
    read_team_file,
    spec_to_wire,
    team_digest,
    team_id,
    validate_team,
)
from world.maze import Maze, MazeError, load_maze

SCHEMA = 1
CLOCKS = ("lockstep", "realtime")
#: The largest seed both engines take: numpy's SeedSequence takes any integer >= 0, but the wire format
#: (swarm.protocol) carries seeds below 2^63, so a larger one would be refused by netem and every robot and
#: stall the runtime's first tick while the simulator ran it.
MAX_SEED = (1 << 63) - 1
#: The largest team: the one bound of flags, team files and message decoders (swarm.grid).
MAX_ROBOTS = grid.MAX_ROBOTS
#: The longest horizon, in ticks.
MAX_TICKS = 10**7
#: Tick lengths the clock and netem take (netem.core's bounds), in ms.
MIN_TICK_MS, MAX_TICK_MS = MIN_TICK_S * 1e3, MAX_TICK_S * 1e3
#: RadioProfile fields a process can be given (flags or a file); tick_s belongs to the clock (tick_ms).
RADIO_FIELDS = tuple(f.name for f in fields(RadioProfile) if f.name != "tick_s")


class ConfigError(ValueError):
    """Settings that do not make a run; ``str(e)`` is one line (the command line's exit-status-2 message)."""


@dataclass(frozen=True)
class RunConfig:
    """Every setting that changes a run's results (DESIGN sections 3-7), resolved.

    Attributes:
        maze: The maze's name.
        maze_id: Name and content hash, ``name-sha256[:12]``: an edited file is another maze.
        maze_source: Where it is read from: ``package:world/mazes/NAME.txt`` or a file path.
        maze_size: (W, H).
        strategy: Label: versioned id plus non-default parameters (swarm.robot.strategies.label).
        strategy_id: The versioned id, e.g. ``dfs-v1``.
        strategy_spec: How a robot process loads the class (a built-in name, ``module:Class``, ``file.py:Class``).
        strategy_params: Every declared parameter, checked, defaults filled in.
        robots: Team size.
        starts: Start cell (x, y) of each robot.
        radio: The resolved radio (netem.core.RadioProfile), its tick length the clock's.
        seed: The run seed (swarm.seeding streams for netem and every robot).
        max_ticks: The horizon.
        stop_on_coverage: End at 99% coverage (False: the fixed-horizon mode, always ``max_ticks`` ticks).
        clock: ``lockstep`` (deterministic) or ``realtime`` (a tick every ``tick_ms``).
        tick_ms: Tick length: the real-time clock's period and netem's unit of delay.
        team: The heterogeneous team (swarm.team.Team, validated, starts filled in and equal to ``starts``),
            or None: the default team, every robot moving every tick with cell sensing at the run's range.
        team_id: The team's content, ``name-sha256[:12]`` (swarm.team.team_id); None without a team.
        team_file: Where the team was read (as given), None without a team file.
    """

    maze: str
    maze_id: str
    maze_source: str
    maze_size: tuple[int, int]
    strategy: str
    strategy_id: str
    strategy_spec: str
    strategy_params: Mapping[str, Any]
    robots: int
    starts: tuple[tuple[int, int], ...]
    radio: RadioProfile
    seed: int = 1
    max_ticks: int = 1000
    stop_on_coverage: bool = True
    clock: str = "lockstep"
    tick_ms: float = 500.0
    team: Team | None = None
    team_id: str | None = None
    team_file: str | None = None
    schema: int = field(default=SCHEMA)

    def __post_init__(self) -> None:
        # Every check the command line makes is made here as well, so a config.json (world --config, a
        # persistent swarm's orders), compose's flags, swarm.env and Python callers are refused in the same
        # words as the flags, before any process starts. Values are checked by type, not coerced: True is
        # no seed, 1.9 no tick count, "false" no boolean.
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen: normalise)
        for name in ("maze", "maze_id", "maze_source", "strategy", "strategy_id", "strategy_spec"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ConfigError(f"{name} must be a non-empty string, got {value!r}")
        settings = check_settings(seed=self.seed, max_ticks=self.max_ticks, robots=self.robots,
                                  stop_on_coverage=self.stop_on_coverage, clock=self.clock,
                                  tick_ms=self.tick_ms)
        for name, value in settings.items():
            put(name, value)
        W, H = _cell_pair("maze_size", self.maze_size, 1)
        put("maze_size", (W, H))
        if self.robots > W * H:
            raise ConfigError(f"{self.robots} robots do not fit in a {W}x{H} maze")
        if not isinstance(self.starts, (tuple, list)):
            raise ConfigError(f"starts must be a list of [x, y] cells, got {self.starts!r}")
        starts = tuple(_cell_pair(f"start of robot {i}", s, 0) for i, s in enumerate(self.starts))
        put("starts", starts)
        if len(starts) != self.robots:
            raise ConfigError(f"{self.robots} robots but {len(starts)} start cells")
        first: dict[tuple[int, int], int] = {}
        for i, (x, y) in enumerate(starts):
            if not (x < W and y < H):
                raise ConfigError(f"start of robot {i}: cell ({x}, {y}) is outside the {W}x{H} maze")
            j = first.setdefault((x, y), i)
            if j != i:
                raise ConfigError(f"start of robot {i}: two robots on ({x}, {y}) (robots {j} and {i})")
        if not isinstance(self.radio, RadioProfile):
            raise ConfigError(f"radio must be a netem.core.RadioProfile, got {type(self.radio).__name__}")
        if abs(self.radio.tick_s * 1000.0 - self.tick_ms) > 1e-9 * self.tick_ms:
            raise ConfigError(f"the radio's tick ({self.radio.tick_s * 1000.0:g} ms) is not the clock's "
                              f"({self.tick_ms:g} ms)")
        for name in ("team_id", "team_file"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise ConfigError(f"{name} must be a string, got {value!r}")
        if self.team is None:
            if self.team_id is not None or self.team_file is not None:
                raise ConfigError("a team id or team file without a team")
        else:
            if not isinstance(self.team, Team) or self.team_id is None:
                raise ConfigError("a team needs its swarm.team.Team and its team_id")
            if len(self.team) != self.robots or self.team.starts != self.starts:
                raise ConfigError(f"the team's {len(self.team)} robots and starts are not the run's "
                                  f"({self.robots} robots)")
        put("strategy_params", self._checked_strategy())

    def _checked_strategy(self) -> dict[str, Any]:
        """The strategy parameters, checked against the strategy the spec loads (every declared one, typed,
        defaults filled in), which must be the configuration's id and label: a robot process loads exactly
        this, so a spec it cannot load or a parameter it refuses is refused here, not at tick 0."""
        if not isinstance(self.strategy_params, Mapping):
            raise ConfigError(f"strategy_params must be an object, got {self.strategy_params!r}")
        try:
            cls = load(self.strategy_spec)
            checked = check_params(cls, self.strategy_params)
            label = label_of(cls.id, checked, check_params(cls, {}))
        except StrategyError as e:
            raise ConfigError(str(e)) from None
        if cls.id != self.strategy_id:
            raise ConfigError(f"strategy {self.strategy_spec} is {cls.id}, not the configuration's "
                              f"strategy_id {self.strategy_id}")
        if label != self.strategy:
            raise ConfigError(f"strategy label {self.strategy} is not {self.strategy_spec}'s with these "
                              f"parameters ({label})")
        return checked

    # -- what the old flat names said -------------------------------------------------------------------
    @property
    def loss(self) -> float:
        return self.radio.loss

    @property
    def range(self) -> float:
        return self.radio.range_px

    @property
    def profile(self) -> str:
        return self.radio.name

    @property
    def deterministic(self) -> bool:
        """Lockstep runs are reproducible bit for bit; real-time runs are not."""
        return self.clock == "lockstep"

    # -- serialisation ----------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (``loss``, ``range`` and ``profile`` repeat the radio's, for readers of old files)."""
        return {"schema": self.schema, "maze": self.maze, "maze_id": self.maze_id, "maze_source": self.maze_source,
                "maze_size": list(self.maze_size), "strategy": self.strategy, "strategy_id": self.strategy_id,
                "strategy_spec": self.strategy_spec, "strategy_params": dict(self.strategy_params),
                "robots": self.robots, "starts": [list(s) for s in self.starts], "radio": self.radio.to_dict(),
                "loss": self.loss, "range": self.range, "profile": self.profile, "seed": self.seed,
                "max_ticks": self.max_ticks, "stop_on_coverage": self.stop_on_coverage, "clock": self.clock,
                "tick_ms": self.tick_ms, "deterministic": self.deterministic, **self._team_json()}

    def _team_json(self) -> dict[str, Any]:
        # No keys at all without a team: a default run's config.json stays what it was.
        if self.team is None:
            return {}
        return {"team": self.team.to_json(), "team_id": self.team_id, "team_file": self.team_file}

    @classmethod
    def from_json(cls, d: Mapping[str, Any], where: str = "configuration") -> RunConfig:
        """The configuration :meth:`to_json` wrote; keys a run adds beside it (``run_id``, ``versions``,
        ``record``) are ignored, anything else unknown is an error.

        Raises:
            ConfigError: A missing, unknown or malformed field.
        """
        if not isinstance(d, Mapping):
            raise ConfigError(f"{where}: not a JSON object")
        derived = {"loss", "range", "profile", "deterministic"}
        metadata = {"run_id", "versions", "record"}
        optional = {"schema", "team", "team_id", "team_file"}
        own = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - own - derived - metadata)
        if unknown:
            raise ConfigError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}")
        missing = sorted(k for k in own - optional if k not in d)
        if missing:
            raise ConfigError(f"{where}: missing {', '.join(missing)}")
        if d.get("schema", SCHEMA) != SCHEMA:
            raise ConfigError(f"{where}: schema {d.get('schema')!r}, this mazeswarm reads {SCHEMA}")
        try:
            radio = RadioProfile(**dict(d["radio"]))
            team = None if d.get("team") is None else Team.from_json(d["team"], source="team")
            # Shapes only (JSON lists as tuples); every value's type and range is RunConfig's own check.
            return cls(maze=d["maze"], maze_id=d["maze_id"], maze_source=d["maze_source"],
                       maze_size=_pair(d["maze_size"]), strategy=d["strategy"], strategy_id=d["strategy_id"],
                       strategy_spec=d["strategy_spec"], strategy_params=d["strategy_params"],
                       robots=d["robots"], starts=tuple(_pair(s) for s in d["starts"]), radio=radio,
                       seed=d["seed"], max_ticks=d["max_ticks"], stop_on_coverage=d["stop_on_coverage"],
                       clock=d["clock"], tick_ms=d["tick_ms"], team=team, team_id=d.get("team_id"),
                       team_file=d.get("team_file"))
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
        except (TypeError, ValueError, KeyError, IndexError, OverflowError) as e:
            raise ConfigError(f"{where}: {' '.join(str(e).split())}") from None

    # -- the parts the other processes get --------------------------------------------------------------
    def robot_setup(self) -> dict[str, Any]:
        """What every robot needs to build its agent (its own id comes with its observation)."""
        return {"strategy": self.strategy_spec, "strategy_id": self.strategy_id,
                "params": setup_params(load(self.strategy_spec), self.strategy_params), "seed": self.seed}

    def robot_setups(self) -> list[dict[str, Any]]:
        """Each robot's setup (swarm.protocol.RobotSetup fields), robot k's at index k: :meth:`robot_setup`,
        plus with a team its own capabilities (``me``) and, when the team is ``known``, every robot's
        (``team``), and every robot's start when they are not the default ones (``starts``). Capabilities
        travel without their starts (swarm.team.spec_to_wire), which ``starts`` (or the default rule) gives.
        Starts are always known to the robots (swarm.team.TeamView); a default run's setups are the plain ones."""
        common = self.robot_setup()
        extra: dict[str, Any] = {}
        W, H = self.maze_size
        if self.starts != tuple(grid.start_cells(W, H, self.robots)):
            extra["starts"] = self.starts
        if self.team is None:
            return [dict(common, **extra) for _ in range(self.robots)]
        specs = tuple(spec_to_wire(r) for r in self.team.robots)
        if self.team.known:
            extra["team"] = specs
        return [dict(common, **extra, me=specs[k]) for k in range(self.robots)]

    def netem_setup(self, walls: bytes | None = None) -> dict[str, Any]:
        """What netem needs: the radio, the seed, the team, the clock (and the maze's walls for the ``walls``
        loss model, which netem no longer reads from a file)."""
        out: dict[str, Any] = {"radio": self.radio.to_dict(), "seed": self.seed, "robots": self.robots,
                               "clock": self.clock}
        ranges = self.ranges
        if ranges is not None:  # a team with transmit ranges (netem.core.Radio's ranges); else the default path
            out["ranges"] = ranges
        if walls is not None:
            out["walls"] = walls
            out["size"] = tuple(self.maze_size)
        return out

    @property
    def periods(self) -> tuple[int, ...] | None:
        """Each robot's speed period for world.core.World, None when every robot moves every tick."""
        return None if self.team is None else self.team.periods

    @property
    def depths(self) -> tuple[int, ...] | None:
        """Each robot's corridor depth (0: cell sensing), None when every robot senses only its cell."""
        if self.team is None or all(r.sensing == "cell" for r in self.team.robots):
            return None
        return tuple(r.depth if r.sensing == "corridor" else 0 for r in self.team.robots)

    @property
    def ranges(self) -> tuple[float, ...] | None:
        """Each robot's transmit range for netem.core.Radio, None when every robot has the radio's."""
        return None if self.team is None else self.team.ranges(self.radio.range_px)

    def with_radio(self, radio: RadioProfile) -> RunConfig:
        if self.team is not None and radio.loss_model == "wireless" and self.ranges is not None:
            raise ConfigError(_wireless_ranges(self.team, self.team_file or "team"))
        return replace(self, radio=radio)


def _wireless_ranges(team: Team, source: str) -> str:
    first = next(i for i, r in enumerate(team.robots) if r.range_px is not None)
    why = "per-robot ranges are defined for the range, gilbert and walls loss models, not wireless"
    return str(TeamError(source, f"robot[{first}].range", why))


# ------------------------------------------------------------------------------------------------- checks

def _pair(value: Any) -> Any:
    """A JSON [a, b] as a tuple (anything else as it is, for the checks to name)."""
    return tuple(value) if isinstance(value, list) else value


def _integer(name: str, value: Any, lo: int, hi: int) -> int:
    """``value`` if it is an integer in [lo, hi] (a bool or a float is no integer)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= int(value) <= hi:
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def _cell_pair(name: str, value: Any, lo: int) -> tuple[int, int]:
    """``value`` as (a, b) if it is a pair of integers >= ``lo``."""
    if (not isinstance(value, (tuple, list)) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo for v in value)):
        raise ConfigError(f"{name} must be two integers >= {lo}, got {value!r}")
    return int(value[0]), int(value[1])


def check_settings(*, seed: Any, max_ticks: Any, robots: Any, stop_on_coverage: Any, clock: Any,
                   tick_ms: Any) -> dict[str, Any]:
    """The run's scalar settings, checked as the command line checks them (RunConfig's and resolve_run's
    check, one place): integers that are integers (not bools, not floats), a boolean that is a boolean, seeds
    in [0, MAX_SEED] (what both engines take), at least one tick, a tick length netem takes.

    Raises:
        ConfigError: The first setting that does not fit, named, one line.
    """
    out = {"seed": _integer("seed", seed, 0, MAX_SEED),
           "max_ticks": _integer("max_ticks", max_ticks, 1, MAX_TICKS),
           "robots": _integer("robots", robots, 1, MAX_ROBOTS)}
    if not isinstance(stop_on_coverage, bool):
        raise ConfigError(f"stop_on_coverage must be true or false, got {stop_on_coverage!r}")
    out["stop_on_coverage"] = stop_on_coverage
    if not isinstance(clock, str) or clock not in CLOCKS:
        raise ConfigError(f"clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
    out["clock"] = clock
    ok = not isinstance(tick_ms, bool) and isinstance(tick_ms, numbers.Real)
    try:
        ok = ok and MIN_TICK_MS <= float(tick_ms) <= MAX_TICK_MS  # also refuses nan
    except OverflowError:
        ok = False
    if not ok:
        raise ConfigError(f"tick_ms must be a number in [{MIN_TICK_MS:g}, {MAX_TICK_MS:g}] ms, "
                          f"got {tick_ms!r}")
    out["tick_ms"] = float(tick_ms)
    return out


# ------------------------------------------------------------------------------------------------- resolution

def read_config(path: str) -> RunConfig:
    """A run configuration file (config.json).

    Raises:
        ConfigError: Unreadable (missing, not a regular file, larger than 1 MiB), not JSON, or not a
            configuration.
    """
    try:
        text = read_bounded(path, MAX_CONFIG_BYTES)
    except PathError as e:
        raise ConfigError(f"{path}: cannot read configuration: {e.reason}") from None
    try:
        data = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ConfigError(f"{path}: not JSON: {' '.join(str(e).split())}") from None
    return RunConfig.from_json(data, where=path)



def _maze_spec(maze: Maze) -> str:
    """How a process finds the maze again: a shipped name, or the file's absolute path."""
    return maze.source if not maze.source.startswith("package:") else maze.name


def load_config_maze(cfg: RunConfig) -> Maze:
    """The maze a configuration names, checked against its content hash.

    Raises:
        ConfigError: It cannot be read, or its content is not the configuration's.
    """
    spec = cfg.maze if cfg.maze_source.startswith("package:") else cfg.maze_source
    try:
        maze = load_maze(spec)
    except MazeError as e:
        raise ConfigError(str(e)) from None
    if maze.maze_id != cfg.maze_id:
        raise ConfigError(f"{spec}: content differs from the configuration's maze {cfg.maze_id} "
                          f"(this file is {maze.maze_id})")
    return maze


def resolve_radio(profile: str | None, radio_file: str | None, tick_ms: float,
                  **overrides: Any) -> RadioProfile:
    """The radio from a shipped profile, a file and explicit settings (netem.config.resolve_profile).

    Raises:
        ConfigError: As RadioConfigError.
    """
    try:
        return resolve_profile(profile or "paper", radio_file, tick_s=tick_ms / 1000.0, **overrides)
    except RadioConfigError as e:
        raise ConfigError(str(e)) from None


def resolve_run(maze: str | Maze, strategy: str = "dfs", *, params: Mapping[str, Any] | None = None,
                robots: int = 4, seed: int = 1, max_ticks: int = 1000, stop_on_coverage: bool = True,
                clock: str = "lockstep", tick_ms: float = 500.0, starts: list[tuple[int, int]] | None = None,
                radio: RadioProfile | None = None, profile: str | None = None, radio_file: str | None = None,
                team: Team | str | Path | None = None, team_name: str = "team",
                **radio_overrides: Any) -> RunConfig:
    """The one place a run's configuration is made.

    Args:
        maze: A shipped maze name, a file path, or a Maze.
        strategy: A strategy spec (swarm.robot.strategies.load).
        params: Strategy parameters (strings from ``--param`` or JSON values).
        robots: Team size.
        seed: Run seed.
        max_ticks: Horizon.
        stop_on_coverage: End at 99% coverage (False: fixed horizon).
        clock: ``lockstep`` or ``realtime``.
        tick_ms: Tick length.
        starts: Start cells, one per robot, checked against the maze (swarm.team.validate_team); default:
            swarm.grid.start_cells (corners, then farthest points). Not with ``team``.
        radio: A resolved RadioProfile to use as is (its tick set to ``tick_ms``); else the radio comes from
            ``profile``, ``radio_file`` and ``radio_overrides`` (RadioProfile fields; None = not given).
        team: A team file (path) or a swarm.team.Team, checked against the maze and ``robots``; its starts
            become the run's. None: the default team. Pass a Team as a file gives it, not one validate_team
            returned: there every start counts as given, and a walled-in default corner is then refused.
        team_name: The name in the ``team_id`` of a Team passed in code (``team_name-sha256[:12]`` of its
            canonical JSON); a file's team is named by the file's stem.

    Raises:
        ConfigError: Anything that does not make a run (one line).
    """
    # The settings first (RunConfig checks them again): a bad one is named before a maze or strategy loads.
    settings = check_settings(seed=seed, max_ticks=max_ticks, robots=robots,
                              stop_on_coverage=stop_on_coverage, clock=clock, tick_ms=tick_ms)
    seed, max_ticks, robots, tick_ms = (settings[k] for k in ("seed", "max_ticks", "robots", "tick_ms"))
    try:
        mz = maze if isinstance(maze, Maze) else load_maze(maze)
    except MazeError as e:
        raise ConfigError(str(e)) from None
    if params is not None and not isinstance(params, Mapping):
        raise ConfigError(f"strategy parameters must be a mapping of names to values, got {params!r}")
    try:
        cls = load(strategy)
        checked = check_params(cls, params or {})
    except StrategyError as e:
        raise ConfigError(str(e)) from None
    if not robots <= mz.width * mz.height:
        raise ConfigError(f"{robots} robots do not fit in a {mz.width}x{mz.height} maze")
    the_team, tid, tfile = _resolve_team(team, starts, mz, robots, team_name)
    if the_team is not None:
        starts = the_team.starts
    elif starts is None:
        starts = grid.start_cells(mz.width, mz.height, robots)
    if radio is not None:
        rp = replace(radio, tick_s=tick_ms / 1000.0)
    else:
        rp = resolve_radio(profile, radio_file, tick_ms, **radio_overrides)
    if the_team is not None and rp.loss_model == "wireless" and the_team.ranges(rp.range_px) is not None:
        raise ConfigError(_wireless_ranges(the_team, tfile or "team"))
    # Built-ins travel as their versioned id (robots load exactly that version), also when named by their
    # module (swarm.robot.strategies.dfs:DFS is the class dfs names: one run, one config.json); plug-ins as
    # given.
    spec = cls.id if builtin_id(cls) else strategy
    return RunConfig(maze=mz.name, maze_id=mz.maze_id, maze_source=mz.source, maze_size=(mz.width, mz.height),
                     strategy=strategy_label(cls, checked), strategy_id=cls.id,
                     strategy_spec=_portable_spec(spec), strategy_params=checked, robots=robots,
                     starts=tuple((int(x), int(y)) for x, y in starts), radio=rp, seed=seed, max_ticks=max_ticks,
                     stop_on_coverage=stop_on_coverage, clock=clock, tick_ms=float(tick_ms), team=the_team,
                     team_id=tid, team_file=tfile)


def _resolve_team(team: Team | str | Path | None, starts, maze: Maze, robots: int, team_name: str = "team"
                  ) -> tuple[Team | None, str | None, str | None]:
    """(validated team or None, its id, its file) from ``resolve_run``'s ``team`` and ``starts``; validated
    ``starts`` replace the caller's list in place of a team when only they are given.

    Raises:
        ConfigError: One line naming the file (or ``--starts``) and the key (swarm.team.TeamError).
    """
    try:
        if team is None:
            if starts is not None:
                starts = [tuple(s) for s in starts]
                if len(starts) != robots:
                    why = f"{len(starts)} start cells, the run has {robots} robots"
                    raise TeamError("--starts", None, why)
                validate_team(Team.from_starts(starts), maze.walls, robots, "--starts")
            return None, None, None
        if starts is not None:
            raise ConfigError("give a team file or start cells, not both (a team file's robots carry their "
                              "starts)")
        if isinstance(team, Team):
            name, source, digest, file = team_name, "team", team_digest(team), None
        else:
            source = file = str(team)
            loaded, digest = read_team_file(file)
            name, team = Path(file).stem, loaded
        return validate_team(team, maze.walls, robots, source), team_id(name, digest), file
    except TeamError as e:
        raise ConfigError(str(e)) from None


def _portable_spec(spec: str) -> str:
    """A file spec made absolute, so robot processes started elsewhere load the same file."""
    where, sep, attr = spec.rpartition(":")
    if sep and (where.endswith(".py") or "/" in where):
        return f"{Path(where).resolve()}:{attr}"
    return spec
