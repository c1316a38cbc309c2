"""The episodes of a sweep: what one is (a resolved run configuration), its key, the grid, and resume state.

An :class:`Episode` carries its :class:`swarm.config.RunConfig` (made by ``swarm.config.resolve_run``), so
whatever engine runs it runs exactly that configuration. Its key, the name of its folder
``<out>/episodes/<key>/``, names every setting a sweep varies: maze id (with its content hash), strategy label
(versioned id plus non-default parameters), loss, range, seed, robots, max ticks and horizon, and, only for a
run with a team (``--team FILE``), the team's id (so the keys of runs without one are what they always
were). An episode is *finished* when its folder holds a ``summary.json`` without ``error`` (whose
``team_id`` is the episode's: world writes it only with a team), a ``config.json`` whose configuration is the
episode's, an ``episode.json`` naming the engine that ran it, and no ``failed.txt``; a rerun of the same
command skips finished episodes and runs the rest.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from experiments.teams import TeamError, TeamSource
from swarm.config import ConfigError, RunConfig, resolve_run
from world.artifacts import write_json
from world.maze import load_maze

__all__ = ["Episode", "Plan", "episode_dir", "is_finished", "read_json", "shard_of", "write_json"]

#: What must agree between an episode's summary.json and its configuration (world writes them all; team_id
#: only with a team, so a summary without it matches an episode without a team).
SUMMARY_FIELDS = ("maze_id", "strategy", "strategy_id", "loss", "range", "seed", "robots", "max_ticks",
                  "profile", "team_id")
#: Files an engine writes into an episode's folder (a rerun removes stale ones first).
RUN_FILES = ("summary.json", "metrics.csv", "trajectories.csv", "config.json", "recording.rrd")
#: The sweep's own files beside them: its record of a finished attempt, and of a failed one.
EPISODE_JSON, FAILED_TXT = "episode.json", "failed.txt"

_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]")


def folder_name(label: str) -> str:
    """A strategy label as part of a folder name: ``commrl-v1[share_q=false,x=2]`` ->
    ``commrl-v1+share_q=false+x=2``; any other character becomes ``_`` and then a hash of the label is added,
    so two labels never share a folder."""
    text = label.replace("[", "+").replace("]", "").replace(",", "+")
    safe = _UNSAFE.sub("_", text)
    if safe != text:
        safe += "-" + hashlib.sha256(label.encode()).hexdigest()[:8]
    return safe


def horizon_of(stop_on_coverage: bool) -> str:
    """``coverage`` (an episode ends at 99% coverage or at max_ticks) or ``fixed`` (always max_ticks)."""
    return "coverage" if stop_on_coverage else "fixed"


def episode_key(maze_id: str, label: str, loss: float, range_px: float, seed: int, robots: int,
                max_ticks: int, horizon: str, team_id: str | None = None) -> str:
    """The folder name of one episode: every setting a sweep varies, exactly (floats by repr); ``__team-<id>``
    at the end only with a team."""
    mid = _UNSAFE.sub("_", maze_id)
    team = "" if team_id is None else f"__team-{_UNSAFE.sub('_', team_id)}"
    return (f"{mid}__{folder_name(label)}__loss{float(loss)!r}__range{float(range_px)!r}__seed{seed}"
            f"__n{robots}__t{max_ticks}__{horizon}{team}")


@dataclass(frozen=True, eq=False)
class Episode:
    """One run of a sweep's grid: its resolved configuration."""

    config: RunConfig

    @property
    def key(self) -> str:
        c = self.config
        return episode_key(c.maze_id, c.strategy, c.loss, c.range, c.seed, c.robots, c.max_ticks,
                           self.horizon, c.team_id)

    @property
    def horizon(self) -> str:
        return horizon_of(self.config.stop_on_coverage)

    @property
    def params(self) -> dict[str, Any]:
        """The strategy parameters that differ from their defaults (what the label shows)."""
        from swarm.robot.strategies import load
        from swarm.robot.strategy import check_params

        defaults = check_params(load(self.config.strategy_spec), {})
        params = sorted(self.config.strategy_params.items())
        return {k: v for k, v in params if defaults.get(k, object()) != v}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Episode) and self.config == other.config

    def __hash__(self) -> int:
        return hash(self.key)

    def expected(self) -> dict[str, Any]:
        """The fields of a summary.json of this episode (``team_id`` None: the summary has none)."""
        c = self.config
        return {"maze_id": c.maze_id, "strategy": c.strategy, "strategy_id": c.strategy_id, "loss": c.loss,
                "range": c.range, "seed": c.seed, "robots": c.robots, "max_ticks": c.max_ticks,
                "profile": c.profile, "team_id": c.team_id}

    def summary_matches(self, summary: dict | None) -> bool:
        """Whether ``summary`` is a completed run of this episode (no error, the same settings)."""
        if not isinstance(summary, dict) or "error" in summary or summary.get("end") in (None, "error"):
            return False
        return all(summary.get(k) == v for k, v in self.expected().items())

    def config_matches(self, recorded: dict | None) -> bool:
        """Whether a run's ``config.json`` holds exactly this episode's configuration."""
        if not isinstance(recorded, dict):
            return False
        try:
            return RunConfig.from_json(recorded) == self.config
        except ConfigError:
            return False


def episode_dir(out: Path, ep: Episode) -> Path:
    return Path(out) / "episodes" / ep.key


def read_json(path: Path) -> dict | None:
    """A JSON object from a file, or None if it is missing or unreadable."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_finished(out: Path, ep: Episode, engine: str) -> bool:
    """Whether ``ep`` was run to completion by ``engine`` into ``out`` (see the module docstring)."""
    d = episode_dir(out, ep)
    if (d / FAILED_TXT).exists():
        return False
    record = read_json(d / EPISODE_JSON)
    if record is None or record.get("engine", "runtime") != engine:
        return False
    return (ep.summary_matches(read_json(d / "summary.json"))
            and ep.config_matches(read_json(d / "config.json")))


def shard_of(episodes: list[Episode], i: int, n: int) -> list[Episode]:
    """Shard ``i`` of ``n`` (0-based): every n-th episode of the key-sorted list, starting at index i."""
    return [e for k, e in enumerate(sorted(episodes, key=lambda e: e.key)) if k % n == i]


@dataclass(frozen=True)
class Plan:
    """The grid of one sweep (what ``sweep.json`` records; shards of one sweep share it).

    ``strategies`` are specs as robots load them (built-in ids, ``module:Class``, absolute
    ``file.py:Class``, entry point names) with their ``labels``; ``params`` the ``--param KEY=VALUE`` pairs as
    given, each applied to every strategy that declares it; ``robots`` the team sizes. With ``--team FILE``:
    ``team_file`` (absolute), ``team_rule`` (``file`` or ``cycle``, experiments.teams) and ``team_ids``, the
    team id of each team size (aligned with ``robots``), which the file must still give when the plan is
    resolved again.
    """

    sweep: str
    mazes: tuple[str, ...]      # shipped names or absolute paths
    maze_ids: tuple[str, ...]
    strategies: tuple[str, ...]
    labels: tuple[str, ...]
    params: tuple[tuple[str, str], ...]
    losses: tuple[float, ...]
    ranges: tuple[float, ...]
    seeds: tuple[int, ...]
    robots: tuple[int, ...]
    max_ticks: int
    fixed_horizon: bool = False
    record: bool = False
    profile: str = "paper"
    team_file: str | None = None
    team_rule: str = "file"
    team_ids: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.team_file is not None and len(self.team_ids) != len(self.robots):
            raise ValueError(f"{len(self.team_ids)} team ids for {len(self.robots)} team sizes")

    @property
    def horizon(self) -> str:
        return horizon_of(not self.fixed_horizon)

    def team_id_of(self, robots: int) -> str | None:
        """The planned team id of a team of ``robots`` (None without a team file)."""
        return self.team_ids[self.robots.index(robots)] if self.team_file is not None else None

    def keys(self) -> list[str]:
        """Every episode's key, sorted, without loading mazes, strategies or the team file."""
        return sorted({episode_key(mid, lab, loss, rng, seed, n, self.max_ticks, self.horizon,
                                   self.team_id_of(n))
                       for mid in self.maze_ids for lab in self.labels for loss in self.losses
                       for rng in self.ranges for seed in self.seeds for n in self.robots})

    def team_source(self) -> TeamSource | None:
        """The team file, read again and checked against the plan.

        Raises:
            ConfigError: Unreadable, or its content no longer gives the planned teams.
        """
        if self.team_file is None:
            return None
        try:
            src = TeamSource.read(self.team_file, self.team_rule)
        except TeamError as e:
            raise ConfigError(str(e)) from None
        for n, planned in zip(self.robots, self.team_ids):
            if src.planned_id(n) != planned:
                raise ConfigError(f"{self.team_file}: content changed since the sweep was planned (the team "
                                  f"of {n} robots was {planned}, is {src.planned_id(n)})")
        return src

    def episodes(self) -> list[Episode]:
        """Every episode of the grid, resolved and sorted by key (the order sharding and the table use).

        Raises:
            ConfigError: A maze, strategy or team file that no longer resolves as it did (e.g. an edited
                maze file).
        """
        from swarm.robot.strategies import load

        src = self.team_source()
        eps: dict[str, Episode] = {}
        for spec_maze, mid in zip(self.mazes, self.maze_ids):
            maze = load_maze(spec_maze)
            if maze.maze_id != mid:
                raise ConfigError(f"{spec_maze}: content changed since the sweep was planned "
                                  f"(was {mid}, is {maze.maze_id})")
            for spec, label in zip(self.strategies, self.labels):
                declared = load(spec).PARAMS
                own = {k: v for k, v in self.params if k in declared}
                grid = itertools.product(self.robots, self.losses, self.ranges, self.seeds)
                for n, loss, rng, seed in grid:
                    team, team_name = src.for_size(n) if src is not None else (None, "team")
                    cfg = resolve_run(maze, spec, params=own, robots=n, seed=seed, max_ticks=self.max_ticks,
                                      stop_on_coverage=not self.fixed_horizon, profile=self.profile,
                                      loss=loss, range_px=rng, team=team, team_name=team_name)
                    if cfg.strategy != label:
                        raise ConfigError(f"strategy {spec} now resolves to {cfg.strategy}, not {label}")
                    ep = Episode(cfg)
                    eps[ep.key] = ep
        return [eps[k] for k in sorted(eps)]

    def to_json(self) -> dict:
        d = asdict(self)
        d["params"] = [list(p) for p in self.params]
        return d

    @classmethod
    def from_json(cls, d: dict) -> Plan:
        """A plan from ``sweep.json``; a plan of a version before team sizes were an axis has one ``robots``
        number, read as one size."""
        fields = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        if isinstance(fields.get("robots"), int):
            fields["robots"] = [fields["robots"]]
        for k in ("mazes", "maze_ids", "strategies", "labels", "losses", "ranges", "seeds", "robots",
                  "team_ids"):
            if k in fields:
                fields[k] = tuple(fields[k])
        fields["params"] = tuple((str(k), str(v)) for k, v in fields.get("params", ()))
        return cls(**fields)

    def describe(self) -> str:
        def n_of(k: int, what: str) -> str:
            if k == 1:
                return f"{k} {what}"
            return f"{k} {what[:-1]}ies" if what.endswith("y") else f"{k} {what}s"

        parts = [n_of(len(self.mazes), "maze"), n_of(len(self.strategies), "strategy")]
        if self.sweep == "loss":
            parts.append(n_of(len(self.losses), "loss level"))
        elif self.sweep == "range":
            parts.append(n_of(len(self.ranges), "range"))
        if self.sweep == "team" or len(self.robots) > 1:
            parts.append(n_of(len(self.robots), "team size"))
        parts.append(n_of(len(self.seeds), "seed"))
        return f"{len(self.keys())} episodes ({' x '.join(parts)})"
