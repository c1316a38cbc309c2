"""Teams in the run configuration and on the wire: RunConfig.team, --team/--starts, each process's part of it,
and that a run without a team is the default one byte for byte (config.json keys, observations, setups, metrics.csv
columns)."""

from __future__ import annotations

import json
from pathlib import Path

import msgpack
import pytest

from swarm import protocol as P
from swarm.config import ConfigError, RunConfig, resolve_run
from swarm.run_flags import add_run_flags, config_from_args
from swarm.flag_types import Parser
from swarm.team import (
    RobotSpec,
    Team,
    TeamView,
    make_view,
    read_team_file,
    spec_from_wire,
    spec_to_wire,
    team_id,
)
from tests.conftest import REPO
from world.metrics import METRIC_COLUMNS, SPEED_METRIC_COLUMNS, metric_columns

MIXED = REPO / "examples" / "teams" / "mixed.toml"

#: config.json's keys before teams existed (main at 9f89e87): a run without a team must write exactly these.
TODAYS_KEYS = ["schema", "maze", "maze_id", "maze_source", "maze_size", "strategy", "strategy_id",
               "strategy_spec", "strategy_params", "robots", "starts", "radio", "loss", "range", "profile",
               "seed", "max_ticks", "stop_on_coverage", "clock", "tick_ms", "deterministic"]

TEAM_TOML = """\
[[robot]]
start = [0, 0]
speed = 2
sensing = "corridor"
depth = 5
range = 400

[[robot]]

[[robot]]
sensing = "corridor"

[[robot]]
start = [10, 10]
speed = 3
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def args(*argv: str):
    p = Parser(prog="test")
    add_run_flags(p)
    return p.parse_args(["--maze", "2013japan", *argv])


# ------------------------------------------------------------------------------------------- configuration

def test_a_run_without_a_team_writes_todays_keys_and_no_team():
    cfg = resolve_run("2013japan", "frontier", loss=0.05, seed=3)
    assert list(cfg.to_json()) == TODAYS_KEYS
    assert (cfg.team, cfg.team_id, cfg.team_file, cfg.periods, cfg.depths, cfg.ranges) == (None,) * 6
    assert cfg.robot_setups() == [cfg.robot_setup()] * 4  # the one setup every robot got before
    assert "ranges" not in cfg.netem_setup()
    assert metric_columns(cfg.periods) == METRIC_COLUMNS


def test_a_team_file_is_recorded_with_its_name_and_content_hash_and_survives_json(tmp_path):
    path = write(tmp_path, "scouts.toml", TEAM_TOML)
    cfg = resolve_run("2013japan", "commrl", team=str(path), loss=0.05, range_px=900.0)
    team, digest = read_team_file(path)
    assert cfg.team_file == str(path) and cfg.team_id == team_id("scouts", digest)
    assert cfg.team_id == "scouts-" + digest[:12] and len(digest) == 64
    # Validation filled in the default starts; the run's starts are the team's.
    assert cfg.starts == ((0, 0), (15, 0), (0, 15), (10, 10)) == cfg.team.starts
    assert cfg.periods == (2, 1, 1, 3) and cfg.depths == (5, 0, 3, 0)
    assert cfg.ranges == (400.0, 900.0, 900.0, 900.0)
    text = json.dumps(cfg.to_json())
    again = RunConfig.from_json(json.loads(text))
    assert again == cfg and again.team == cfg.team
    assert list(cfg.to_json())[-3:] == ["team", "team_id", "team_file"]
    assert metric_columns(cfg.periods) == SPEED_METRIC_COLUMNS


def test_an_edited_team_file_is_another_team(tmp_path):
    a = resolve_run("2013japan", team=str(write(tmp_path, "t.toml", TEAM_TOML)))
    deeper = TEAM_TOML.replace("depth = 5", "depth = 6")
    b = resolve_run("2013japan", team=str(write(tmp_path, "t.toml", deeper)))
    c = resolve_run("2013japan", team=str(write(tmp_path, "t.toml", TEAM_TOML + "\n# a comment\n")))
    assert len({a.team_id, b.team_id, c.team_id}) == 3  # the content hash is of the file's bytes


def test_a_team_built_in_code_is_named_by_its_canonical_json():
    team = Team((RobotSpec(speed=2), RobotSpec(), RobotSpec(), RobotSpec()))
    a, b = resolve_run("2013japan", team=team), resolve_run("2013japan", team=team)
    assert a.team_id == b.team_id and a.team_id.startswith("team-") and a.team_file is None


def test_a_configuration_whose_team_disagrees_with_its_starts_is_refused():
    good = resolve_run("2013japan", team=str(MIXED)).to_json()
    bad = dict(good, starts=[[0, 0], [15, 0], [0, 15], [15, 15]])
    with pytest.raises(ConfigError, match="starts are not the run's"):
        RunConfig.from_json(bad)
    with pytest.raises(ConfigError, match="team"):
        RunConfig.from_json(dict(good, team={"robot": [{"sped": 1}] * 4}))
    with pytest.raises(ConfigError, match="team id or team file without a team"):
        RunConfig.from_json(dict(resolve_run("2013japan").to_json(), team_id="x-1"))


@pytest.mark.parametrize("text,expected", [
    ("[[robot]]\n[[robot]]\n[[robot]]\n", "t.toml: robot: 3 robots in the file, the run has 4"),
    ("[[robot]]\nstart = [16, 3]\n" + "[[robot]]\n" * 3, "t.toml: robot[0].start: cell (16, 3) is outside"),
    ("[[robot]]\nsped = 2\n" + "[[robot]]\n" * 3, "t.toml: robot[0].sped: unknown key 'sped'"),
    ("[[robot]]\n[[robot]]\nstart = [0, 0]\n" + "[[robot]]\n" * 2,
     "t.toml: robot[1].start: two robots on (0, 0)"),
    ("[[robot]]\nspeed = 0\n" + "[[robot]]\n" * 3, "t.toml: robot[0].speed: speed must be an integer >= 1"),
])
def test_a_bad_team_is_one_config_error_naming_the_file_and_the_key(tmp_path, text, expected):
    path = write(tmp_path, "t.toml", text)
    with pytest.raises(ConfigError) as e:
        resolve_run("2013japan", team=str(path))
    assert str(e.value).startswith(str(path).replace("t.toml", "") + expected) and "\n" not in str(e.value)


def test_per_robot_ranges_with_the_wireless_ramp_are_refused_naming_the_key(tmp_path):
    path = write(tmp_path, "t.toml", TEAM_TOML)
    with pytest.raises(ConfigError, match=r"t.toml: robot\[0\].range: per-robot ranges .* not wireless"):
        resolve_run("2013japan", team=str(path), loss_model="wireless")
    cfg = resolve_run("2013japan", team=str(path))
    with pytest.raises(ConfigError, match=r"robot\[0\].range"):  # netem's radio merged in later (world)
        cfg.with_radio(cfg.radio.__class__(loss_model="wireless"))


def test_starts_alone_set_only_the_starts_and_are_checked():
    cfg = resolve_run("2013japan", starts=[(1, 0), (15, 0), (0, 15), (10, 10)])
    assert cfg.team is None and cfg.starts == ((1, 0), (15, 0), (0, 15), (10, 10))
    assert list(cfg.to_json()) == TODAYS_KEYS
    assert all(s["starts"] == cfg.starts and "me" not in s for s in cfg.robot_setups())
    with pytest.raises(ConfigError, match=r"--starts: robot\[1\].start: two robots on \(1, 0\)"):
        resolve_run("2013japan", starts=[(1, 0), (1, 0), (0, 15), (10, 10)])
    with pytest.raises(ConfigError, match="--starts: 3 start cells, the run has 4 robots"):
        resolve_run("2013japan", starts=[(1, 0), (15, 0), (0, 15)])
    with pytest.raises(ConfigError, match="not both"):
        resolve_run("2013japan", starts=[(1, 0), (15, 0), (0, 15), (10, 10)], team=str(MIXED))


def test_the_run_flags_take_a_team_file_and_starts(tmp_path):
    cfg = config_from_args(args("--team", str(MIXED), "--loss", "0.1"))
    assert cfg.team_file == str(MIXED) and cfg.team.known and cfg.loss == 0.1
    assert config_from_args(args("--team=")).team is None  # compose passes --team=${TEAM:-}
    cfg = config_from_args(args("--starts", "1,0; 15,0;0,15 ;10,10"))
    assert cfg.starts == ((1, 0), (15, 0), (0, 15), (10, 10)) and cfg.team is None
    with pytest.raises(ConfigError, match=r"--starts: starts\[1\]: '15' is not x,y"):
        config_from_args(args("--starts", "1,0;15;0,15;10,10"))
    path = write(tmp_path, "eight.toml", "[[robot]]\n" * 8)
    assert config_from_args(args("--team", str(path), "--robots", "8")).robots == 8


# ------------------------------------------------------------------------------------ each process's part

def test_each_robot_gets_its_own_capabilities_and_its_teammates_only_when_known(tmp_path):
    unknown = resolve_run("2013japan", team=str(write(tmp_path, "t.toml", TEAM_TOML)))
    known = resolve_run("2013japan", team=str(write(tmp_path, "k.toml", "known = true\n" + TEAM_TOML)))
    for cfg in (unknown, known):
        setups = [P.RobotSetup(**s) for s in cfg.robot_setups()]
        for k, s in enumerate(setups):
            view = make_view(k, 4, 16, 16, s.me, s.team, s.starts)
            assert view.me == cfg.team.robots[k] and view.starts == cfg.starts
            assert view.team == (cfg.team.robots if cfg.team.known else cfg.team.visible_to(k))
    # Starts are always known; the default ones travel as nothing (every robot computes them).
    assert [s.get("starts") for s in unknown.robot_setups()] == [unknown.starts] * 4
    default_starts = resolve_run("2013japan", team=Team((RobotSpec(speed=2),) + (RobotSpec(),) * 3))
    assert all("starts" not in s for s in default_starts.robot_setups())


def test_netem_gets_each_senders_range_only_when_the_team_sets_ranges(tmp_path):
    cfg = resolve_run("2013japan", team=str(write(tmp_path, "t.toml", TEAM_TOML)), range_px=700.0)
    setup = P.NetemSetup(**cfg.netem_setup())
    assert setup.ranges == (400.0, 700.0, 700.0, 700.0)
    pos = P.decode_pos(P.encode_pos(0, {0: (0, 0)}, setup))
    assert pos.setup == setup
    speeds_only = resolve_run("2013japan", team=Team((RobotSpec(speed=2),) + (RobotSpec(),) * 3))
    assert "ranges" not in speeds_only.netem_setup()


# ---------------------------------------------------------------------------------------------- the wire

def _todays_obs(o: P.Observation, deliveries: bytes = P.EMPTY_DELIVERIES) -> bytes:
    """encode_obs as it was before teams (main at 9f89e87), written out."""
    body = {"v": P.VERSION, "e": o.episode, "t": o.t, "r": o.robot, "x": o.x, "y": o.y, "w": o.walls,
            "W": o.width, "H": o.height, "n": o.n_robots, "d": deliveries}
    if o.setup is not None:
        s = o.setup
        body["c"] = {"s": s.strategy, "id": s.strategy_id, "p": dict(s.params), "seed": s.seed}
    return msgpack.packb(body, use_bin_type=True)


def test_a_cell_sensing_robots_messages_are_todays_byte_for_byte():
    cfg = resolve_run("2013japan", "commrl")
    setup = P.RobotSetup(**cfg.robot_setups()[2])
    first = P.Observation(t=0, robot=2, x=0, y=15, walls=13, width=16, height=16, n_robots=4, setup=setup)
    later = P.Observation(t=7, robot=2, x=1, y=15, walls=5, width=16, height=16, n_robots=4, episode=3)
    for o in (first, later):
        assert P.encode_obs(o, b"\x91\x92\x01\xc4\x01x") == _todays_obs(o, b"\x91\x92\x01\xc4\x01x")
    assert P.decode_obs(P.encode_obs(later))[0] == later


def test_sightings_and_capabilities_survive_the_wire(tmp_path):
    cfg = resolve_run("2013japan", team=str(write(tmp_path, "k.toml", "known = true\n" + TEAM_TOML)))
    setup = P.RobotSetup(**cfg.robot_setups()[3])
    seen = ((10, 9, 3), (10, 8, 9), (11, 10, 12))
    o = P.Observation(t=0, robot=3, x=10, y=10, walls=6, width=16, height=16, n_robots=4, setup=setup,
                      sightings=seen)
    back, inbox = P.decode_obs(P.encode_obs(o))
    unplaced = tuple(RobotSpec(speed=r.speed, sensing=r.sensing, depth=r.depth, range_px=r.range_px)
                     for r in cfg.team.robots)
    assert back == o and inbox == [] and back.setup.team == unplaced


@pytest.mark.parametrize("patch,why", [
    ({"s": [1, 2]}, "bad sightings"),
    ({"s": [16, 0, 0]}, "bad sightings"),
    ({"s": [0, 0, 16]}, "bad sightings"),
    ({"s": [0, 0, 1] * (P.MAX_SIGHTINGS + 1)}, "bad sightings"),
    ({"s": []}, "bad sightings"),
])
def test_bad_sightings_are_protocol_errors(patch, why):
    o = P.Observation(t=3, robot=0, x=0, y=0, walls=9, width=16, height=16, n_robots=4)
    body = {**msgpack.unpackb(P.encode_obs(o)), **patch}
    with pytest.raises(P.ProtocolError, match=why):
        P.decode_obs(msgpack.packb(body, use_bin_type=True))


@pytest.mark.parametrize("patch,why", [
    ({"me": [0, 0, None]}, "bad capabilities"),
    ({"me": [1, 65, None]}, "bad capabilities"),
    ({"me": [1, 0, -1.0]}, "bad capabilities"),
    ({"me": "fast"}, "bad capabilities"),
    ({"tm": [[1, 0, None]]}, "bad team"),  # a team without the robot's own spec
    ({"me": [1, 0, None], "tm": []}, "bad team"),
    ({"st": [[0, 0], [1]]}, "bad starts"),
    ({"st": [[0, -1]]}, "bad starts"),
])
def test_bad_capabilities_in_a_setup_are_protocol_errors(patch, why):
    setup = P.RobotSetup(**resolve_run("2013japan").robot_setup())
    o = P.Observation(t=0, robot=0, x=0, y=0, walls=9, width=16, height=16, n_robots=4, setup=setup)
    body = msgpack.unpackb(P.encode_obs(o))
    body["c"].update(patch)
    with pytest.raises(P.ProtocolError, match=why):
        P.decode_obs(msgpack.packb(body, use_bin_type=True))


@pytest.mark.parametrize("ranges", [[1.0, 2.0], [1.0, 2.0, 3.0, float("nan")], [1, 2, 3, 4], [-1.0] * 4])
def test_bad_ranges_in_netems_setup_are_protocol_errors(ranges):
    setup = P.NetemSetup(**resolve_run("2013japan").netem_setup())
    body = msgpack.unpackb(P.encode_pos(0, {0: (0, 0)}, setup))
    body["c"]["rg"] = ranges
    with pytest.raises(P.ProtocolError, match="bad ranges"):
        P.decode_pos(msgpack.packb(body, use_bin_type=True))


def test_the_wire_form_of_a_spec_is_three_values_and_round_trips():
    for spec in (RobotSpec(), RobotSpec(speed=7, sensing="corridor", depth=64, range_px=0.0),
                 RobotSpec(sensing="corridor", range_px=123.5)):
        wire = spec_to_wire(spec)
        assert len(wire) == 3 and spec_from_wire(wire) == spec
    assert spec_to_wire(RobotSpec(start=(3, 4), speed=2)) == [2, 0, None]  # starts travel apart


def test_a_view_without_a_team_is_todays_robot_at_its_start():
    view = make_view(2, 4, 16, 16, None, None, None)
    assert view == TeamView(2, RobotSpec(start=(0, 15)), None, ((0, 0), (15, 0), (0, 15), (15, 15)))
    assert view.speed_of(0) == 1
    known = make_view(0, 2, 16, 16, RobotSpec(speed=3), [RobotSpec(speed=3), RobotSpec(speed=2)], None)
    assert (known.speed_of(0), known.speed_of(1)) == (3, 2)
    alone = make_view(0, 2, 16, 16, RobotSpec(speed=3), None, None)
    assert (alone.speed_of(0), alone.speed_of(1)) == (3, None)


# ------------------------------------------------------------------------------------------------- compose

def _compose_world_args(env: dict[str, str]) -> list[str]:
    """world's command line in compose.yaml as compose would give it: ${VAR:-default} interpolated from
    ``env``, the folded command split into words."""
    import re
    import shlex

    text = (REPO / "compose.yaml").read_text()
    command = text.split("  world:", 1)[1].split("command: >", 1)[1].split("    ports:", 1)[0]
    command = re.sub(r"\$\{(\w+):-([^}]*)\}", lambda m: env.get(m.group(1)) or m.group(2), command)
    words = shlex.split(command)
    assert words[:3] == ["python", "-m", "world"]
    return words[3:]


def test_compose_takes_the_team_from_the_TEAM_variable_and_none_without_it():
    text = (REPO / "compose.yaml").read_text()
    assert "${TEAM_DIR:-./examples/teams}:/teams:ro" in text
    p = Parser(prog="world")
    add_run_flags(p)
    without, _ = p.parse_known_args(_compose_world_args({}))
    assert config_from_args(without).team is None
    # /teams is TEAM_DIR (./examples/teams) mounted: read the same file from here.
    given, _ = p.parse_known_args(_compose_world_args({"TEAM": str(MIXED)}))
    cfg = config_from_args(given)
    assert cfg.team_file == str(MIXED) and cfg.maze == "2012japan-ef" and len(cfg.team) == 4


def test_the_example_team_is_valid_on_every_shipped_16x16_and_32x32_maze():
    from world.maze import MAZES_32X32, PAPER_MAZES

    for maze in (*PAPER_MAZES, *MAZES_32X32):
        cfg = resolve_run(maze, team=str(MIXED))
        assert cfg.team.known and cfg.periods == (2, 1, 1, 3) and cfg.starts[3] == (10, 10), maze
