"""world.export_ns2: a run's trajectories as an ns-2 mobility script; parsed back the way CORE's ns-2 scripted
mobility reads it, the script gives every robot's cell at every tick exactly."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarm.config import resolve_run
from swarm.grid import CANVAS_ORIGIN_PX, CELL_PX
from swarm.sim import run_config
from tests.conftest import REPO, run_swarm
from world.export_ns2 import DEFAULT_NAME, PROG, ExportError, RunMotion, export_run, main, ns2_lines

# -- reading a script back, as CORE does ---------------------------------------------------------------------


Initial = dict[int, tuple[float, float, float]]
Row = tuple[int, int, int, int]
Waypoint = tuple[float, int, float, float, float]


def parse_ns2(text: str) -> tuple[Initial, list[Waypoint]]:
    """Initial positions and waypoints, by the rules of CORE's ``Ns2ScriptedMobility.readscriptfile``
    (coreemu/core daemon/core/location/mobility.py): lines not starting ``$n`` are skipped; ``$node_(i) set
    X_/Y_/Z_ v`` give node i's initial position (complete at ``Z_``); ``$ns_ at T "$node_(i) setdest X Y S"``
    is a waypoint, split on whitespace, node number between the parentheses, speed with its quote stripped."""
    initial: dict[int, dict[str, float]] = {}
    waypoints = []
    for line in text.splitlines():
        if line[:2] != "$n":
            continue
        parts = line.split()
        if line[:8] == "$ns_ at ":
            node = int(parts[3][parts[3].index("(") + 1: parts[3].index(")")])
            speed = float(parts[7].strip('"'))
            waypoints.append((float(parts[2]), node, float(parts[5]), float(parts[6]), speed))
        else:
            assert line[:7] == "$node_(" and parts[1] == "set", line
            node = int(parts[0][parts[0].index("(") + 1: parts[0].index(")")])
            initial.setdefault(node, {})[parts[2]] = float(parts[3])
    complete = {k: (v["X_"], v["Y_"], v["Z_"]) for k, v in initial.items()}
    assert len(complete) == len(initial)
    return complete, waypoints


def px_to_cell(px: float, py: float) -> tuple[int, int]:
    fx, fy = (px - CANVAS_ORIGIN_PX[0]) / CELL_PX[0], (py - CANVAS_ORIGIN_PX[1]) / CELL_PX[1]
    assert fx == int(fx) and fy == int(fy), (px, py)
    return int(fx), int(fy)


def replay(text: str, tick_s: float, ticks: int) -> dict[int, list[tuple[int, int] | None]]:
    """Each node's cell at time k * tick_s, k = 0..ticks, moving at each waypoint's speed as CORE does.

    Checks on the way that a waypoint starts only once the node reached the previous one and that every move
    ends within the tick it starts in (what makes the cell at each tick boundary exact)."""
    initial, waypoints = parse_ns2(text)
    cells = {node: [px_to_cell(x, y)] for node, (x, y, z) in initial.items()}
    assert all(z == 0.0 for _, _, z in initial.values())
    pos = {node: (x, y) for node, (x, y, _) in initial.items()}
    arrive = dict.fromkeys(initial, 0.0)
    # CORE keeps waypoints in a heap ordered by (time, node).
    for when, node, x, y, speed in sorted(waypoints, key=lambda w: (w[0], w[1])):
        assert when >= arrive[node] - 1e-9 * tick_s, "a waypoint before the previous move ended"
        d = math.hypot(x - pos[node][0], y - pos[node][1])
        arrive[node] = when + d / speed
        start = round(when / tick_s)
        assert abs(when - start * tick_s) <= 1e-9 * tick_s
        assert arrive[node] <= (start + 1) * tick_s * (1 + 1e-12)
        pos[node] = (x, y)
        path = cells[node]
        while len(path) <= start:  # it stood still until this move
            path.append(path[-1])
        path.append(px_to_cell(x, y))
    return {node: (path + [path[-1]] * (ticks + 1 - len(path)))[: ticks + 1] for node, path in cells.items()}


def read_trajectories(path: Path) -> list[tuple[int, int, int, int]]:
    with open(path, newline="") as f:
        return [(int(r["tick"]), int(r["robot"]), int(r["x"]), int(r["y"])) for r in csv.DictReader(f)]


def assert_script_reproduces(script: str, rows: list[tuple[int, int, int, int]], tick_s: float,
                             first_node: int = 1) -> None:
    ticks = max(t for t, *_ in rows)
    cells = replay(script, tick_s, ticks)
    last_row = {}
    for t, k, x, y in rows:
        assert cells[k + first_node][t] == (x, y), (t, k)
        last_row[k] = t
    # After its last row a robot gets no waypoint (CORE leaves the node where it was).
    _, waypoints = parse_ns2(script)
    for when, node, *_ in waypoints:
        assert round(when / tick_s) < last_row[node - first_node]


# -- a simulated run (fast lane) -----------------------------------------------------------------------------

def sim_run(tmp_path: Path, maze: str = "2012japan-ef", robots: int = 4, max_ticks: int = 120,
            tick_ms: float = 500.0, drop_after: dict[int, int] | None = None) -> tuple[Path, list[Row]]:
    """A run folder with config.json and trajectories.csv from the in-process simulator; ``drop_after`` cuts a
    robot's rows after a tick, as a run where it failed."""
    cfg = resolve_run(maze, "dfs", robots=robots, max_ticks=max_ticks, stop_on_coverage=False,
                      tick_ms=tick_ms)
    rows = run_config(cfg).trajectories
    for k, last in (drop_after or {}).items():
        rows = [r for r in rows if r[1] != k or r[0] <= last]
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(cfg.to_json()))
    with open(run / "trajectories.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["tick", "robot", "x", "y"])
        w.writerows(rows)
    return run, rows


def test_the_script_gives_every_robots_cell_at_every_tick(tmp_path):
    run, rows = sim_run(tmp_path)
    path = export_run(run)
    assert path == run / DEFAULT_NAME
    script = path.read_text()
    assert_script_reproduces(script, rows, 0.5)
    _, waypoints = parse_ns2(script)
    moves = sum(1 for a, b in zip(rows, rows[4:]) if a[2:] != b[2:])
    assert len(waypoints) == moves > 100  # one waypoint per move, none for a robot that stays


def test_initial_positions_and_first_moves_are_written_as_core_reads_them(tmp_path):
    run, rows = sim_run(tmp_path, max_ticks=3)
    lines = export_run(run).read_text().splitlines()
    assert lines[2:5] == ["$node_(1) set X_ 42.0", "$node_(1) set Y_ 25.0", "$node_(1) set Z_ 0.0"]
    assert lines[11:14] == ["$node_(4) set X_ 1122.0", "$node_(4) set Y_ 745.0", "$node_(4) set Z_ 0.0"]
    moves = [line for line in lines if line.startswith("$ns_")]
    assert moves, "dfs moves in its first ticks"
    for line in moves:  # one cell per tick: 72 px in 0.5 s east-west, 48 px north-south
        speed = float(line.split()[-1].strip('"'))
        assert speed in (144.0, 96.0)


def test_a_failed_robot_gets_no_waypoints_after_its_last_row_and_a_comment(tmp_path):
    run, rows = sim_run(tmp_path, drop_after={2: 50})
    script = export_run(run).read_text()
    assert "# robot 2 ($node_(3)) left the run at tick 51" in script.splitlines()
    assert_script_reproduces(script, rows, 0.5)


def test_a_tick_that_is_not_half_a_second_scales_times_and_speeds(tmp_path):
    run, rows = sim_run(tmp_path, tick_ms=333.0, max_ticks=80)
    script = export_run(run).read_text()
    assert_script_reproduces(script, rows, 0.333)
    speeds = {float(line.split()[-1].strip('"')) for line in script.splitlines() if line.startswith("$ns_")}
    assert speeds == {72 / 0.333, 48 / 0.333}


def test_first_node_zero_writes_ns2s_own_numbering(tmp_path):
    run, rows = sim_run(tmp_path, max_ticks=40)
    out = tmp_path / "zero.scen"
    script = export_run(run, out, first_node=0).read_text()
    assert set(parse_ns2(script)[0]) == {0, 1, 2, 3}
    assert_script_reproduces(script, rows, 0.5, first_node=0)


def test_a_larger_team_on_a_32x32_maze(tmp_path):
    run, rows = sim_run(tmp_path, maze="japan2019hef", robots=9, max_ticks=60)
    assert_script_reproduces(export_run(run).read_text(), rows, 0.5)


# -- bad input: one line, exit status 2 ----------------------------------------------------------------------

MOTION = RunMotion(tick_s=0.5, width=4, height=4, robots=2)


def test_a_tiny_run_gives_the_hand_written_script():
    # Robot 0 moves east at tick 0 -> 1 and south at 1 -> 2; robot 1 stays, then leaves at tick 2.
    rows = [(0, 0, 0, 0), (0, 1, 3, 3), (1, 0, 1, 0), (1, 1, 3, 3), (2, 0, 1, 1)]
    assert list(ns2_lines(MOTION, rows))[2:] == [
        "$node_(1) set X_ 42.0", "$node_(1) set Y_ 25.0", "$node_(1) set Z_ 0.0",
        "$node_(2) set X_ 258.0", "$node_(2) set Y_ 169.0", "$node_(2) set Z_ 0.0",
        '$ns_ at 0.0 "$node_(1) setdest 114.0 25.0 144.0"',
        '$ns_ at 0.5 "$node_(1) setdest 114.0 73.0 96.0"',
        "# robot 1 ($node_(2)) left the run at tick 2",
    ]
    # A robot without a row at tick 0 gets no position, and a comment.
    assert list(ns2_lines(MOTION, [(0, 1, 2, 2)], first_node=0))[2:] == [
        "$node_(1) set X_ 186.0", "$node_(1) set Y_ 121.0", "$node_(1) set Z_ 0.0",
        "# robot 0 ($node_(0)) has no row at tick 0: no position written",
    ]


@pytest.mark.parametrize("rows, message", [
    ([], "t: no rows: the run recorded no tick"),
    ([(1, 0, 0, 0)], "t:1: the first row is at tick 1; ticks run 0, 1, 2"),
    ([(0, 0, 0, 0), (0, 1, 1, 0), (2, 0, 0, 0)], "t:3: tick 2 follows tick 0"),
    ([(0, 1, 0, 0), (0, 0, 1, 0)], "t:2: robot 0 after robot 1 at tick 0"),
    ([(0, 0, 0, 0), (0, 0, 1, 0)], "t:2: robot 0 after robot 0 at tick 0"),
    ([(0, 2, 0, 0)], "t:1: robot 2 is not one of the run's 2 robots"),
    ([(0, 0, 4, 0)], "t:1: cell (4, 0) is outside the 4x4 maze"),
    ([(0, 0, 0, 0), (0, 1, 3, 3), (1, 0, 1, 1)],
     "t:3: robot 0 jumps from (0, 0) to (1, 1) between ticks 0 and 1"),
    ([(0, 0, 0, 0), (0, 1, 3, 3), (1, 0, 0, 0), (2, 0, 0, 0), (2, 1, 3, 3)],
     "t:5: robot 1 has a row at tick 2 but none at tick 1"),
    ([(0, 0, 0, 0), (1, 0, 0, 0), (1, 1, 0, 1)], "t:3: robot 1 has a row at tick 1 but none at tick 0"),
])
def test_rows_that_are_not_a_trajectory_are_refused(rows, message):
    with pytest.raises(ExportError) as e:
        list(ns2_lines(MOTION, rows, where="t"))
    assert str(e.value).startswith(message)


def cli_error(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{PROG}: error: "), err
    return err.removeprefix(f"{PROG}: error: ").rstrip("\n")


def test_missing_files_are_one_line_and_exit_2(tmp_path, capsys):
    nope, absent = tmp_path / "nope", "cannot read: No such file or directory"
    assert cli_error(capsys, [str(nope)]) == f"{nope}: not a run folder (no such directory)"
    assert cli_error(capsys, [str(tmp_path)]) == f"{tmp_path / 'config.json'}: {absent}"
    run, _ = sim_run(tmp_path, max_ticks=5)
    (run / "trajectories.csv").unlink()
    assert cli_error(capsys, [str(run)]) == f"{run / 'trajectories.csv'}: {absent}"


@pytest.mark.parametrize("config, message", [
    ("{", "not JSON: "),
    ("[]", "not a JSON object"),
    ('{"tick_ms": 0, "maze_size": [16, 16], "robots": 4}',
     "tick_ms must be a number in [0.1, 3.6e+06], got 0"),
    ('{"tick_ms": true, "maze_size": [16, 16], "robots": 4}',
     "tick_ms must be a number in [0.1, 3.6e+06], got True"),
    ('{"tick_ms": 500, "maze_size": [16], "robots": 4}',
     "maze_size must be [W, H], two integers > 0, got [16]"),
    ('{"tick_ms": 500, "maze_size": [16, 16]}', "robots must be an integer > 0, got None"),
])
def test_a_bad_config_is_one_line(tmp_path, capsys, config, message):
    run, _ = sim_run(tmp_path, max_ticks=5)
    (run / "config.json").write_text(config)
    assert cli_error(capsys, [str(run)]).startswith(f"{run / 'config.json'}: {message}")


@pytest.mark.parametrize("text, message", [
    ("", "1: header must be tick,robot,x,y, got ''"),
    ("tick,robot,x\n0,0,0\n", "1: header must be tick,robot,x,y, got 'tick,robot,x'"),
    ("tick,robot,x,y\n0,0,0,0\n0,1,15,0,7\n", "3: expected 4 integers tick,robot,x,y, got '0,1,15,0,7'"),
    ("tick,robot,x,y\n0,0,0,zero\n", "2: expected 4 integers tick,robot,x,y, got '0,0,0,zero'"),
    ("tick,robot,x,y\n0,0,0,0\n0,1,15,0\n1,0,5,5\n", "4: robot 0 jumps from (0, 0) to (5, 5)"),
    ('tick,robot,x,y\n0,0,0,"0\n', "2: "),
    (b"tick,robot,x,y\n0,0,0,\xff\n", " not UTF-8 text ("),
])
def test_a_malformed_csv_is_one_line_naming_the_line(tmp_path, capsys, text, message):
    run, _ = sim_run(tmp_path, max_ticks=5)
    traj = run / "trajectories.csv"
    if isinstance(text, bytes):
        traj.write_bytes(text)
    else:
        traj.write_text(text)
    err = cli_error(capsys, [str(run)])
    assert err.startswith(f"{traj}:{message}"), err
    assert not (run / DEFAULT_NAME).exists() and not list(run.glob(f"*{DEFAULT_NAME}*tmp"))


def test_a_failed_export_leaves_no_half_file_and_keeps_an_older_script(tmp_path, capsys):
    run, rows = sim_run(tmp_path, max_ticks=30)
    good = export_run(run).read_text()
    with open(run / "trajectories.csv", "a") as f:
        f.write("31,0,15,15\n")  # robot 0 teleports at the end: refused after most of the file was written
    assert "jumps" in cli_error(capsys, [str(run)])
    assert (run / DEFAULT_NAME).read_text() == good
    assert not list(run.glob(f"*{DEFAULT_NAME}*tmp"))


def test_a_fifo_for_trajectories_is_refused_without_blocking(tmp_path, capsys):
    run, _ = sim_run(tmp_path, max_ticks=5)
    (run / "trajectories.csv").unlink()
    os.mkfifo(run / "trajectories.csv")
    assert cli_error(capsys, [str(run)]) == f"{run / 'trajectories.csv'}: not a regular file"


# -- real processes -----------------------------------------------------------------------------------------

@pytest.mark.e2e
def test_a_real_runs_export_reproduces_its_trajectories(tmp_path):
    out = tmp_path / "run"
    summary = run_swarm(out, maze="2013japan", record=False, max_ticks=40)
    p = subprocess.run([sys.executable, "-m", "world.export_ns2", str(out)], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout == f"wrote {out / DEFAULT_NAME}\n"
    tick_s = json.loads((out / "config.json").read_text())["tick_ms"] / 1000.0
    rows = read_trajectories(out / "trajectories.csv")
    assert max(t for t, *_ in rows) == summary["ticks"] > 0
    assert_script_reproduces((out / DEFAULT_NAME).read_text(), rows, tick_s)


@pytest.mark.e2e
def test_the_command_line_refuses_a_missing_run_with_exit_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "world.export_ns2", str(tmp_path / "nope")], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr == f"{PROG}: error: {tmp_path / 'nope'}: not a run folder (no such directory)\n"
