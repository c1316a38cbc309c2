"""The run's command-line flags (``swarm.run``, ``world``, ``swarm.sim``, ``netem``'s radio flags) and what they
resolve to: :func:`config_from_args` makes the run configuration (swarm.config.resolve_run) from them, and
world merges the radio settings netem was given by hand with its own (:func:`merge_radio`). The checks
themselves live in swarm.config.RunConfig, so a file, compose, the env and Python callers get the same ones."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from netem.config import FLAG_FIELDS, RadioConfigError, add_radio_flags, read_radio_file
from netem.core import MAX_TICK_S, MIN_TICK_S, PROFILES, RadioProfile
from swarm.config import CLOCKS, MAX_SEED, MAX_TICKS, ConfigError, RunConfig, resolve_radio, resolve_run
from swarm.flag_types import float_range, int_range, non_negative, probability, team_size
from swarm.robot.strategy import StrategyError, parse_param_args
from swarm.team import TeamError, parse_starts


def add_run_flags(p: argparse.ArgumentParser) -> None:
    """The flags that make a run's configuration, shared by ``swarm.run`` and ``world`` (and the sim)."""
    p.add_argument("--maze", required=True,
                   help="a maze file path or a shipped maze name (python -m world.maze_cli --list)")
    p.add_argument("--strategy", default="dfs",
                   help="built-in name (dfs, memory-greedy, commrl, frontier), package.module:Class, "
                        "path/to/file.py:Class or an entry point of mazeswarm.strategies (default dfs)")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="a strategy parameter (repeatable); see docs/strategies.md for each strategy's")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--seed", type=int_range(0, MAX_SEED), default=1, help="run seed (default 1)")
    p.add_argument("--max-ticks", type=int_range(1, MAX_TICKS), default=1000,
                   help="horizon in ticks (default 1000)")
    p.add_argument("--fixed-horizon", action="store_true",
                   help="run all --max-ticks ticks even after 99%% coverage (coverage at 400 ticks, tick rates)")
    p.add_argument("--team", default=None, metavar="FILE",
                   help="a heterogeneous team: TOML or JSON, each robot's start, speed, sensing and radio "
                        "range (docs/teams.md); its robots must be --robots; empty means none (compose)")
    p.add_argument("--starts", default=None, metavar="X,Y;X,Y;...",
                   help="start cells, one per robot in id order (not with --team, whose robots carry theirs)")
    add_radio_source_flags(p)
    p.add_argument("--clock", choices=CLOCKS, default="lockstep",
                   help="lockstep (deterministic, as fast as possible) or realtime (a tick every --tick-ms)")
    p.add_argument("--tick-ms", type=float_range(MIN_TICK_S * 1e3, MAX_TICK_S * 1e3, "ms"), default=500.0,
                   help="tick length in ms, 0.1 to 3600000 (one hour): the real-time clock's period and "
                        "netem's delay unit (default 500)")


def add_radio_source_flags(p: argparse.ArgumentParser) -> None:
    """``--loss``, ``--range``, ``--profile`` and the radio-file and loss-model flags, all defaulting to "not
    given" (None), so that a file's value stands and a process can tell what it was told (world and netem)."""
    p.add_argument("--loss", type=probability, default=None,
                   help="per-receiver packet loss probability, [0, 1] (default 0)")
    p.add_argument("--range", type=non_negative, default=None,
                   help="radio range in CORE canvas pixels (default 1500)")
    p.add_argument("--profile", choices=sorted(PROFILES), default=None,
                   help="shipped radio profile: paper (0.2 us, 54 Mbps) or maze-xml (20000 us) (default paper)")
    add_radio_flags(p)


def radio_given(args: argparse.Namespace) -> dict[str, Any]:
    """The radio settings a process was explicitly given: the file's fields, then the flags over them, plus
    ``profile`` when named. What world merges with netem's (see the module docstring).

    Raises:
        ConfigError: A bad radio file.
    """
    out: dict[str, Any] = {}
    if getattr(args, "radio", None) is not None:
        try:
            out.update(read_radio_file(args.radio))
        except RadioConfigError as e:
            raise ConfigError(str(e)) from None
    for dest, fld in FLAG_FIELDS.items():
        v = getattr(args, dest, None)
        if v is not None:
            out[fld] = v
    if getattr(args, "profile", None) is not None:
        out["profile"] = args.profile
    return out


def radio_from_given(given: Mapping[str, Any], tick_ms: float) -> RadioProfile:
    """The radio that a set of given settings (:func:`radio_given`) resolves to."""
    settings = dict(given)
    profile = settings.pop("profile", None)
    return resolve_radio(profile, None, tick_ms, **settings)


def merge_radio(world: Mapping[str, Any], netem: Mapping[str, Any]) -> dict[str, Any]:
    """World's and netem's given radio settings as one; a setting both were given differently is an error.

    Raises:
        ConfigError: Naming every disagreement.
    """
    clash = [f"{k} {world[k]!r} (world) vs {netem[k]!r} (netem)" for k in sorted(set(world) & set(netem))
             if k != "name" and world[k] != netem[k]]
    if clash:
        raise ConfigError("world and netem were given different radio settings: " + "; ".join(clash))
    return {**netem, **world}


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """:func:`resolve_run` from the flags of :func:`add_run_flags`.

    Raises:
        ConfigError: One line.
    """
    try:
        params = parse_param_args(args.param)
    except StrategyError as e:
        raise ConfigError(str(e)) from None
    given = radio_given(args)
    team = getattr(args, "team", None) or None  # an empty --team (compose without TEAM) is no team
    starts = getattr(args, "starts", None)
    if starts is not None:
        try:
            starts = list(parse_starts(starts))
        except TeamError as e:
            raise ConfigError(str(e)) from None
    return resolve_run(args.maze, args.strategy, params=params, robots=args.robots, seed=args.seed,
                       max_ticks=args.max_ticks, stop_on_coverage=not args.fixed_horizon, clock=args.clock,
                       tick_ms=args.tick_ms, radio=radio_from_given(given, args.tick_ms), team=team,
                       starts=starts)
