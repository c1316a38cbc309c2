"""swarm.team: team files (TOML and JSON), the JSON round trip, --starts, and validation against a maze."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from swarm import grid
from swarm.team import (
    DEFAULT_DEPTH,
    MAX_DEPTH,
    MAX_ROBOTS,
    MAX_SPEED,
    MAX_TEAM_BYTES,
    RobotSpec,
    Team,
    TeamError,
    components,
    parse_starts,
    read_team,
    validate_team,
)
from tests.conftest import REPO
from world.maze import load_maze, parse_maze

MIXED_TOML = """\
known = true

[[robot]]
start = [2, 13]
speed = 2
sensing = "corridor"
depth = 4
range = 600.0

[[robot]]

[[robot]]
sensing = "corridor"
range = 300

[[robot]]
start = [7, 7]
speed = 3
"""

MIXED = Team((RobotSpec(start=(2, 13), speed=2, sensing="corridor", depth=4, range_px=600.0),
              RobotSpec(),
              RobotSpec(sensing="corridor", depth=DEFAULT_DEPTH, range_px=300.0),
              RobotSpec(start=(7, 7), speed=3)), known=True)

# A 4x3 maze: a 3x3 room on the left around a walled-in (1, 1), and a one-cell-wide column x = 3 on its own:
#   row 0: (0,0) (1,0) (2,0) | (3,0)
#   row 1: (0,1) [1,1] (2,1) | (3,1)
#   row 2: (0,2) (1,2) (2,2) | (3,2)
POCKETS = parse_maze(
    "+-+-+-+-+\n"
    "|     | |\n"
    "+ +-+ + +\n"
    "| | | | |\n"
    "+ +-+ + +\n"
    "|     | |\n"
    "+-+-+-+-+\n"
)


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error(fn, *args, **kw) -> str:
    with pytest.raises(TeamError) as e:
        fn(*args, **kw)
    text = str(e.value)
    assert "\n" not in text
    return text


# -- reading -----------------------------------------------------------------------------------------------

def test_a_toml_team_reads_every_key_and_the_defaults(tmp_path):
    assert read_team(write(tmp_path, "team.toml", MIXED_TOML)) == MIXED


def test_the_json_round_trip_is_exact_and_read_team_reads_what_to_json_writes(tmp_path):
    assert Team.from_json(MIXED.to_json()) == MIXED
    assert Team.from_json(json.loads(json.dumps(MIXED.to_json()))) == MIXED
    assert read_team(write(tmp_path, "team.json", json.dumps(MIXED.to_json()))) == MIXED
    assert MIXED.to_json()["robot"][1] == {"start": None, "speed": 1, "sensing": "cell", "depth": None,
                                           "range": None}


def test_a_json_list_is_a_team_whose_capabilities_are_not_known(tmp_path):
    team = read_team(write(tmp_path, "team.json", '[{"start": [1, 2]}, {"speed": 2}]'))
    assert team == Team((RobotSpec(start=(1, 2)), RobotSpec(speed=2)), known=False)


def test_a_file_named_neither_toml_nor_json_is_json_if_it_parses_else_toml(tmp_path):
    assert read_team(write(tmp_path, "team", '{"robot": [{}, {}]}')) == Team.default(2)
    assert read_team(write(tmp_path, "team.conf", "[[robot]]\n[[robot]]\nspeed = 2\n")) == Team(
        (RobotSpec(), RobotSpec(speed=2)))


R0 = "robot[0]"
INT = "two integers >= 0"
PIXELS = "range must be a finite number >= 0 (pixels)"


@pytest.mark.parametrize("text, expected", [
    ("[[robot]]\nsped = 2\n", f"{R0}.sped: unknown key 'sped' (known: start, speed, sensing, depth, range)"),
    ("[[robot]]\n[[robot]]\nspeed = 0\n", "robot[1].speed: speed must be an integer >= 1, got 0"),
    ("[[robot]]\nspeed = 2.0\n", f"{R0}.speed: speed must be an integer >= 1, got 2.0"),
    ("[[robot]]\nspeed = true\n", f"{R0}.speed: speed must be an integer >= 1, got True"),
    (f"[[robot]]\nspeed = {MAX_SPEED + 1}\n",
     f"{R0}.speed: speed must be at most {MAX_SPEED}, got {MAX_SPEED + 1}"),
    ("[[robot]]\nstart = [1]\n", f"{R0}.start: must be [x, y], {INT}, got [1]"),
    ("[[robot]]\nstart = [1, -2]\n", f"{R0}.start: must be [x, y], {INT}, got [1, -2]"),
    ("[[robot]]\nstart = \"1,2\"\n", f"{R0}.start: must be [x, y], {INT}, got '1,2'"),
    ("[[robot]]\nsensing = \"lidar\"\n",
     f"{R0}.sensing: sensing must be one of 'cell', 'corridor', got 'lidar'"),
    ("[[robot]]\ndepth = 2\n", f"{R0}.depth: depth is only meaningful with sensing = \"corridor\""),
    (f"[[robot]]\nsensing = \"corridor\"\ndepth = {MAX_DEPTH + 1}\n",
     f"{R0}.depth: depth must be an integer in 1..{MAX_DEPTH}, got {MAX_DEPTH + 1}"),
    ("[[robot]]\nsensing = \"corridor\"\ndepth = 0\n",
     f"{R0}.depth: depth must be an integer in 1..{MAX_DEPTH}, got 0"),
    ("[[robot]]\nrange = -1\n", f"{R0}.range: {PIXELS}, got -1"),
    ("[[robot]]\nrange = inf\n", f"{R0}.range: {PIXELS}, got inf"),
    ("[[robot]]\nrange = \"far\"\n", f"{R0}.range: {PIXELS}, got 'far'"),
    ("known = 1\n[[robot]]\n", "known: known must be true or false, got 1"),
    ("team = 1\n[[robot]]\n", "team: unknown key 'team' (known: known, robot)"),
    ("known = true\n", "robot: no robots: give one [[robot]] table per robot, in id order"),
    ("robot = [1, 2]\n", f"{R0}: must be a table of keys, got 1"),
    ("[[robot]\n", "not TOML: "),
])
def test_a_bad_toml_team_is_one_line_naming_the_file_and_the_key(tmp_path, text, expected):
    path = write(tmp_path, "team.toml", text)
    assert error(read_team, path).startswith(f"{path}: {expected}")


@pytest.mark.parametrize("text, expected", [
    ('{"robot": [{"speed": 1, "speed": 2}]}', "not JSON: duplicate key 'speed'"),
    ('{"robot": [{"range": NaN}]}', f"{R0}.range: {PIXELS}, got nan"),
    ('{"robot": [{"speed": ' + "9" * 5000 + "}]}", "not JSON: "),
    ("[" * 100000 + "]" * 100000, "not JSON: "),
    ('"a team"', "a team is a table with a 'robot' list, or a list of robots"),
    ("[]", "robot: no robots"),
    ('{"robot": {"start": [0, 0]}}', "robot: no robots"),
])
def test_a_bad_json_team_is_one_line(tmp_path, text, expected):
    path = write(tmp_path, "team.json", text)
    assert error(read_team, path).startswith(f"{path}: {expected}")


def test_a_team_file_that_is_not_utf8_or_too_large_is_refused(tmp_path):
    path = tmp_path / "team.toml"
    path.write_bytes(b"[[robot]]\n# \xff\n")
    assert error(read_team, path) == f"{path}: not UTF-8 text: byte 12 is 0xff"
    path.write_bytes(b"#" * (MAX_TEAM_BYTES + 1))
    assert error(read_team, path) == (f"{path}: cannot read team file: {MAX_TEAM_BYTES + 1} bytes, larger than the "
                                      "1 MiB such a file may have")
    path.write_bytes(b"[[robot]]\n" + b"#" * (MAX_TEAM_BYTES - 10))
    assert read_team(path) == Team.default(1)  # exactly at the bound: read


def test_a_missing_file_a_directory_and_a_fifo_are_refused_without_opening(tmp_path):
    missing = tmp_path / "nope.toml"
    assert error(read_team, missing) == f"{missing}: cannot read team file: no such file or directory"
    assert "not a regular file" in error(read_team, tmp_path)
    fifo = tmp_path / "team.toml"
    os.mkfifo(fifo)
    # Opening a FIFO for reading blocks until a writer comes: a thread, so a regression fails, not hangs.
    result: list[str] = []
    reader = threading.Thread(target=lambda: result.append(error(read_team, fifo)), daemon=True)
    reader.start()
    reader.join(timeout=10)
    if reader.is_alive():  # unblock the reader before failing
        with open(fifo, "w"):
            pass
        pytest.fail("read_team opened the FIFO and blocked")
    assert result == [f"{fifo}: cannot read team file: a FIFO (named pipe), not a regular file"]
    assert "not a regular file" in error(read_team, "/dev/null")


def test_too_many_robots_is_refused(tmp_path):
    path = write(tmp_path, "team.json", json.dumps([{}] * (MAX_ROBOTS + 1)))
    assert error(read_team, path) == f"{path}: robot: {MAX_ROBOTS + 1} robots, at most {MAX_ROBOTS}"


# -- --starts ----------------------------------------------------------------------------------------------

def test_parse_starts_reads_cells_in_robot_order():
    assert parse_starts("0,15; 15,0 ;3 , 4") == ((0, 15), (15, 0), (3, 4))
    two = Team((RobotSpec(start=(1, 2)), RobotSpec(start=(3, 4))))
    assert Team.from_starts(parse_starts("1,2;3,4")) == two


@pytest.mark.parametrize("text, expected", [
    ("", "--starts: no start cells: give x,y;x,y;... one per robot"),
    ("1,2;", "--starts: starts[1]: '' is not x,y (two integers >= 0)"),
    ("1,2;3", "--starts: starts[1]: '3' is not x,y (two integers >= 0)"),
    ("1,2,3", "--starts: starts[0]: '1,2,3' is not x,y (two integers >= 0)"),
    ("1,-2", "--starts: starts[0]: '1,-2' is not x,y (two integers >= 0)"),
    ("a,b", "--starts: starts[0]: 'a,b' is not x,y (two integers >= 0)"),
])
def test_bad_starts_are_one_line(text, expected):
    assert error(parse_starts, text) == expected


# -- validation against the maze ---------------------------------------------------------------------------

def test_validation_fills_in_each_missing_start_with_that_robots_default():
    team = validate_team(Team((RobotSpec(), RobotSpec(start=(5, 5)), RobotSpec(), RobotSpec(speed=2))),
                         load_maze("2013japan").walls, 4, "team.toml")
    assert team.starts == ((0, 0), (5, 5), (0, 15), (15, 15))
    assert team.robots[3].speed == 2
    # A default team validates to the default starts.
    default = validate_team(Team.default(6), load_maze("2013japan").walls)
    assert default.starts == tuple(grid.start_cells(16, 16, 6))


def test_the_team_size_must_be_the_runs():
    assert error(validate_team, Team.default(3), load_maze("2013japan").walls, 4, "team.toml") == \
        "team.toml: robot: 3 robots in the file, the run has 4"
    assert len(validate_team(Team.default(12), POCKETS.walls).starts) == 12  # one robot per cell: fits
    assert error(validate_team, Team.default(13), POCKETS.walls, None, "t") == \
        "t: robot: 13 robots do not fit in a 4x3 maze"


def test_a_start_outside_the_maze_is_refused():
    team = Team((RobotSpec(), RobotSpec(start=(16, 3))))
    assert error(validate_team, team, load_maze("2013japan").walls, 2, "team.toml") == \
        "team.toml: robot[1].start: cell (16, 3) is outside the 16x16 maze"


def test_two_robots_on_one_cell_are_refused_naming_the_robot_the_file_placed():
    walls = load_maze("2013japan").walls
    both = Team((RobotSpec(start=(3, 3)), RobotSpec(start=(3, 3))))
    assert error(validate_team, both, walls, 2, "team.toml") == \
        "team.toml: robot[1].start: two robots on (3, 3) (robots 0 and 1)"
    # Robot 2 placed on robot 0's default corner.
    onto_default = Team((RobotSpec(), RobotSpec(), RobotSpec(start=(0, 0))))
    assert error(validate_team, onto_default, walls, 3, "team.toml") == \
        "team.toml: robot[2].start: two robots on (0, 0) (robots 0 and 2; robot 0's start is its default)"
    # Robot 0 placed on robot 2's default corner (0, 15).
    default_later = Team((RobotSpec(start=(0, 15)), RobotSpec(), RobotSpec()))
    assert error(validate_team, default_later, walls, 3, "team.toml") == \
        "team.toml: robot[0].start: two robots on (0, 15) (robots 0 and 2; robot 2's start is its default)"


def test_the_pockets_maze_has_the_regions_the_tests_rely_on():
    label = components(POCKETS.walls)
    room = {label[y, x] for y in range(3) for x in range(3) if (x, y) != (1, 1)}
    assert len(room) == 1 and len({label[1, 1], *room, label[0, 3]}) == 3
    assert {label[y, 3] for y in range(3)} == {label[0, 3]}


def test_a_walled_in_start_is_refused():
    team = Team((RobotSpec(start=(0, 0)), RobotSpec(start=(1, 1))))
    assert error(validate_team, team, POCKETS.walls, 2, "team.toml") == \
        "team.toml: robot[1].start: cell (1, 1) is walled in (no move leads out of it)"


def test_a_start_unreachable_from_a_teammate_is_refused_whichever_robot_is_in_the_pocket():
    pocket_second = Team((RobotSpec(start=(0, 0)), RobotSpec(start=(3, 1))))
    assert error(validate_team, pocket_second, POCKETS.walls, 2, "team.toml") == \
        "team.toml: robot[1].start: cell (3, 1) is unreachable from robot 0's start (0, 0)"
    # Three robots in the room outvote one in the column, whatever the ids.
    pocket_first = Team((RobotSpec(start=(3, 1)), RobotSpec(start=(2, 2)), RobotSpec(start=(0, 0)),
                         RobotSpec(start=(0, 1))))
    assert error(validate_team, pocket_first, POCKETS.walls, 4, "team.toml") == \
        "team.toml: robot[0].start: cell (3, 1) is unreachable from robot 1's start (2, 2)"
    assert validate_team(Team((RobotSpec(start=(3, 0)), RobotSpec(start=(3, 2)))), POCKETS.walls).starts == \
        ((3, 0), (3, 2))  # both in the column: one region


def test_default_starts_keep_todays_rule_and_a_walled_in_default_corner_is_ignored():
    minos = load_maze("2011minos").walls  # its north-west corner (0, 0), robot 0's default, is walled in
    assert validate_team(Team.default(4), minos, 4).starts == ((0, 0), (15, 0), (0, 15), (15, 15))
    moved = Team((RobotSpec(), RobotSpec(start=(7, 7)), RobotSpec(), RobotSpec()))
    assert validate_team(moved, minos, 4).starts == ((0, 0), (7, 7), (0, 15), (15, 15))
    # But a file may not put a robot there itself.
    assert error(validate_team, Team((RobotSpec(start=(0, 0)), RobotSpec())), minos, 2, "t") == \
        "t: robot[0].start: cell (0, 0) is walled in (no move leads out of it)"


def test_when_the_default_corners_are_split_a_file_start_joins_the_region_holding_most_starts():
    # POCKETS' corners: (0, 0) and (0, 2) in the room, (3, 0) and (3, 2) in the column; two against two, so
    # the region of robot 0 (the room) is the team region.
    assert validate_team(Team.default(4), POCKETS.walls).starts == ((0, 0), (3, 0), (0, 2), (3, 2))
    room = Team((RobotSpec(), RobotSpec(start=(2, 0)), RobotSpec(), RobotSpec()))
    assert validate_team(room, POCKETS.walls).starts == ((0, 0), (2, 0), (0, 2), (3, 2))
    column = Team((RobotSpec(), RobotSpec(), RobotSpec(), RobotSpec(start=(3, 1))))
    assert error(validate_team, column, POCKETS.walls, 4, "t") == \
        "t: robot[3].start: cell (3, 1) is unreachable from robot 0's start (0, 0)"
    # Robot 0 moved into the column: three starts there now; robot 2's default corner stays in the room.
    moved = Team((RobotSpec(start=(3, 1)), RobotSpec(), RobotSpec(), RobotSpec()))
    assert validate_team(moved, POCKETS.walls).starts == ((3, 1), (3, 0), (0, 2), (3, 2))


def test_starts_in_a_32x32_mazes_pocket_are_refused():
    walls = load_maze("japan2013hef").walls
    label = components(walls)
    size = np.bincount(label.ravel())
    pocket = [(x, y) for y in range(32) for x in range(32) if size[label[y, x]] == 42][0]
    team = Team((RobotSpec(), RobotSpec(), RobotSpec(start=pocket), RobotSpec()))
    assert error(validate_team, team, walls, 4, "team.toml") == \
        f"team.toml: robot[2].start: cell {pocket} is unreachable from robot 0's start (0, 0)"
    # The file moves robot 0 into the pocket and leaves its teammates at their corners: still caught, though
    # robot 0 has the lowest id.
    team = Team((RobotSpec(start=pocket), RobotSpec(), RobotSpec(), RobotSpec()))
    assert error(validate_team, team, walls, 4, "team.toml") == \
        f"team.toml: robot[0].start: cell {pocket} is unreachable from robot 1's start (31, 0)"


def test_validation_keeps_capabilities_and_known():
    team = validate_team(MIXED, load_maze("2013japan").walls, 4, "team.toml")
    assert team.known and [r.speed for r in team.robots] == [2, 1, 1, 3]
    assert team.robots[0] == RobotSpec(start=(2, 13), speed=2, sensing="corridor", depth=4, range_px=600.0)


# -- what the run and the robots get ------------------------------------------------------------------------

def test_periods_and_ranges_are_none_for_a_team_that_sets_neither():
    assert Team.default(4).periods is None and Team.default(4).ranges(1500.0) is None
    assert Team.from_starts([(0, 0), (1, 1)]).periods is None
    assert MIXED.periods == (2, 1, 1, 3)
    assert MIXED.ranges(1500.0) == (600.0, 1500.0, 300.0, 1500.0)
    assert Team.default(4).is_default and not Team.from_starts([(0, 0)]).is_default


def test_a_robot_knows_its_own_capabilities_and_its_teammates_only_when_known():
    secret = Team(MIXED.robots, known=False)
    assert secret.visible_to(2) == (None, None, MIXED.robots[2], None)
    assert MIXED.visible_to(2) == MIXED.robots
    with pytest.raises(IndexError):
        MIXED.visible_to(4)


def test_specs_are_checked_when_built_in_code_too():
    with pytest.raises(TeamError, match="speed must be an integer >= 1"):
        RobotSpec(speed=0)
    with pytest.raises(TeamError, match="a team has 1..4096 robots"):
        Team(())
    assert RobotSpec(sensing="corridor").depth == DEFAULT_DEPTH
    assert RobotSpec(start=np.array([1, 2])).start == (1, 2)


def test_the_module_is_pure():
    code = ("import sys, swarm.team; bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('zenoh', 'rerun', 'world', 'netem') or m.startswith('swarm.') "
            "and not m.startswith('swarm.team') and m not in ('swarm.grid', 'swarm.paths')); print(bad)")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stderr


# -- the benchmark runs and reports (its figures are measured on an idle machine, not here) -----------------

def test_the_team_benchmark_prints_the_three_teams_and_the_ratio(capsys):
    from world.bench_team import main as bench

    assert bench(["--ticks", "50", "--rounds", "2", "--robots", "6"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out[2:5]] == ["uniform", "uniform-generic", "mixed"]
    assert out[2].split()[4:] == ["1.000", "1.000"]
    assert out[-1].startswith("mixed / uniform (medians) = ")


def test_the_benchmarks_mixed_team_is_mixed():
    from world.bench_team import mixed_team

    team = mixed_team(4, 5)
    assert team.periods == (1, 2, 1, 3)
    assert [(r.sensing, r.depth) for r in team.robots] == [("cell", None), ("corridor", 5)] * 2
