"""Tests of world.maze: the reader against every known maze file, golden facts about the data, the API.

The full data set lives outside the repository (``../shared/mazes`` from the repository root, or the folder
named by ``MAZESWARM_SHARED_MAZES``). Without it the tests run on the 18 paper mazes shipped in
``world/mazes/`` (byte-identical copies of ``shared/mazes/paper/``), and only the tests of the mazefiles
collections are skipped, with the reason. ``MAZESWARM_TCP4ME_MAZES`` may name a folder of tcp4me-style files
(e.g. bblodget/MicromouseSim's ``mazes_text/``, GPL, not shipped) for one more test.
"""

from __future__ import annotations

import collections
import copy
import hashlib
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from world.maze import (
    DIRS,
    EAST,
    NORTH,
    PAPER_MAZES,
    SOUTH,
    STAY,
    WEST,
    E,
    Maze,
    MazeError,
    N,
    S,
    W,
    load_maze,
    parse_maze,
    reachable,
    read_maze,
    render_ascii,
    shipped_mazes,
    start_cells,
)
from world.maze_cli import main

REPO = Path(__file__).resolve().parents[1]
SHIPPED_DIR = REPO / "world" / "mazes"


def _shared_mazes() -> Path:
    env = os.environ.get("MAZESWARM_SHARED_MAZES")
    if env:
        return Path(env)
    from tests.conftest import SHARED as shared

    return shared / "mazes"


SHARED = _shared_mazes()
HAVE_SHARED = SHARED.is_dir()
needs_shared = pytest.mark.skipif(
    not HAVE_SHARED,
    reason=f"mazefiles collections not found at {SHARED} (MAZESWARM_SHARED_MAZES names shared/mazes)",
)

# The paper's mazes: the shared originals, or else the shipped copies (test_shipped_copies_byte_identical).
PAPER = SHARED / "paper" if HAVE_SHARED else SHIPPED_DIR
CLASSIC = SHARED / "mazefiles" / "classic"
HALFSIZE = SHARED / "mazefiles" / "halfsize"
ROOT = SHARED if HAVE_SHARED else SHIPPED_DIR
ALL_FILES = sorted(ROOT.rglob("*.txt"))
PAPER_FILES = sorted(PAPER.glob("*.txt"))
HALFSIZE_FILES = sorted(HALFSIZE.glob("*.txt")) if HAVE_SHARED else []
CLASSIC_FILES = sorted(CLASSIC.glob("*.txt")) if HAVE_SHARED else []


def _id(path: Path) -> str:
    return str(path.relative_to(ROOT))


# Reachable cells from the south-west start (0, 15), from SOURCES.md; every other paper maze has 256.
REACHABLE_FROM_START = {
    "2009japanb": 254,
    "2010japan": 249,
    "2011minos": 241,
    "2012japan-ef": 255,
    "2012minos": 243,
    "95japx": 254,
    "maze2": 254,
}
FULLY_CONNECTED = sorted(set(PAPER_MAZES) - set(REACHABLE_FROM_START))

# A 2x2 tcp4me maze used for malformed-input cases: line numbers below refer to this text.
TINY = "+-+-+\n| | |\n+ +-+\n|   |\n+-+-+\n"


def _lines_with(text: str, lineno: int, new: str) -> str:
    lines = text.split("\n")
    lines[lineno - 1] = new
    return "\n".join(lines)


# --- every file ------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", ALL_FILES, ids=_id)
def test_every_file_parses(path: Path) -> None:
    maze = read_maze(path)
    walls = maze.walls
    assert maze.name == path.stem
    assert maze.source == str(path)
    assert maze.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert maze.maze_id == f"{path.stem}-{maze.sha256[:12]}"
    assert walls.dtype == np.uint8 and walls.shape == (maze.height, maze.width)
    assert not walls.flags.writeable
    # Both sides of every wall agree, and the border is closed.
    assert np.array_equal(walls[:-1] & S > 0, walls[1:] & N > 0)
    assert np.array_equal(walls[:, :-1] & E > 0, walls[:, 1:] & W > 0)
    assert (walls[0] & N).all() and (walls[-1] & S).all()
    assert (walls[:, 0] & W).all() and (walls[:, -1] & E).all()


@pytest.mark.parametrize("path", PAPER_FILES, ids=_id)
def test_paper_maze_border_closed_in_file(path: Path) -> None:
    # Checked on the raw text, since the parser closes the border whatever the file says.
    lines = [line for line in path.read_text().splitlines() if line]
    assert len(lines) == 33
    for post_line in (lines[0], lines[-1]):
        assert set(post_line[0::2]) <= set("+."), post_line
        assert set(post_line[1::2]) == {"-"}, post_line
    for wall_line in lines[1::2]:
        assert wall_line[0] == "|" and wall_line[-1] == "|", wall_line


# --- golden facts about the data -------------------------------------------------------------------


def test_paper_sizes() -> None:
    assert len(PAPER_FILES) == 18
    assert {(m.width, m.height) for m in map(read_maze, PAPER_FILES)} == {(16, 16)}


@needs_shared
def test_mazefiles_sizes() -> None:
    halfsize_files = sorted(HALFSIZE.glob("*.txt"))
    halfsize = collections.Counter((m.width, m.height) for m in map(read_maze, halfsize_files))
    assert halfsize == {(32, 32): 33, (21, 21): 6, (16, 16): 3}

    classic = [read_maze(p) for p in sorted(CLASSIC.glob("*.txt"))]
    assert len(classic) == 521
    assert {(m.width, m.height) for m in classic} == {(16, 16)}
    assert len({m.walls.tobytes() for m in classic}) == 508


@pytest.mark.parametrize("name", sorted(REACHABLE_FROM_START))
def test_reachable_from_start_partial(name: str) -> None:
    maze = read_maze(PAPER / f"{name}.txt")
    assert int(reachable(maze, [(0, 15)]).sum()) == REACHABLE_FROM_START[name]


@pytest.mark.parametrize("name", FULLY_CONNECTED)
def test_reachable_from_start_full_and_corners_connected(name: str) -> None:
    maze = read_maze(PAPER / f"{name}.txt")
    for corner in [(0, 0), (15, 0), (0, 15), (15, 15)]:
        assert int(reachable(maze, [corner]).sum()) == 256


def test_fully_connected_count() -> None:
    assert len(FULLY_CONNECTED) == 11


def test_2011minos_north_west_corner_walled_in() -> None:
    maze = load_maze("2011minos")
    assert int(maze.walls[0, 0]) == N | E | S | W == 15
    assert maze.neighbours(0, 0) == []
    assert int(reachable(maze, [(0, 0)]).sum()) == 1
    # 241 cells from the other three corners, 242 with all four corner starts.
    for corner in [(15, 0), (0, 15), (15, 15)]:
        assert int(reachable(maze, [corner]).sum()) == 241
    assert int(reachable(maze, start_cells(maze, 4)).sum()) == 242


@needs_shared
def test_paper_mazes_against_mazefiles() -> None:
    # SOURCES.md: 8 paper mazes are identical to a mazefiles maze, 7 differ in 1-6 walls, 2 are absent.
    others = [read_maze(p) for p in sorted((SHARED / "mazefiles").rglob("*.txt"))]
    others = [m for m in others if m.walls.shape == (16, 16)]

    def segments(m: Maze) -> np.ndarray:
        w = m.walls
        horizontal = np.vstack([w & N > 0, w[-1:] & S > 0])
        vertical = np.hstack([w & W > 0, w[:, -1:] & E > 0])
        return np.concatenate([horizontal.ravel(), vertical.ravel()])

    other_segments = np.array([segments(m) for m in others])
    nearest = {}
    for name in PAPER_MAZES:
        nearest[name] = int((other_segments != segments(load_maze(name))).sum(axis=1).min())
    identical = sorted(n for n, d in nearest.items() if d == 0)
    assert identical == [
        "2009japanb",
        "2011uk-techfest",
        "2012japan-eq",
        "2012minos",
        "2013japan",
        "2014apec",
        "2014japan",
        "2015japan",
    ]
    assert sorted(n for n, d in nearest.items() if 1 <= d <= 6) == [
        "2010japan",
        "2011minos",
        "2011robotic",
        "2012japan-ef",
        "2012uk-techfest",
        "2013apec",
        "2016apec",
    ]
    assert sorted(n for n, d in nearest.items() if d > 6) == ["2015apec", "95japx"]
    assert np.array_equal(load_maze("2013japan").walls, read_maze(CLASSIC / "japan2013ef.txt").walls)


@needs_shared
def test_classic_mazes_with_a_corner_cut_off() -> None:
    count = 0
    for path in sorted(CLASSIC.glob("*.txt")):
        maze = read_maze(path)
        seen = reachable(maze, [(0, 15)])
        count += not all(seen[y, x] for x, y in start_cells(maze, 4))
    assert count == 59


# --- shipped copies and loading --------------------------------------------------------------------


@needs_shared
def test_shipped_copies_byte_identical() -> None:
    names = shipped_mazes()
    assert names == sorted(p.stem for p in PAPER_FILES)
    for name in names:
        assert (SHIPPED_DIR / f"{name}.txt").read_bytes() == (PAPER / f"{name}.txt").read_bytes(), name


def test_paper_mazes_constant() -> None:
    assert len(PAPER_MAZES) == 17
    assert list(PAPER_MAZES) == sorted(PAPER_MAZES)
    assert list(PAPER_MAZES) == [n for n in shipped_mazes() if n != "maze2"]


@pytest.mark.parametrize("name", [*PAPER_MAZES, "maze2"])
def test_load_maze_by_name_and_by_path(name: str) -> None:
    by_name = load_maze(name)
    by_txt = load_maze(f"{name}.txt")
    by_path = load_maze(str(PAPER / f"{name}.txt"))
    assert by_name.source == f"package:world/mazes/{name}.txt"
    assert by_name.name == by_path.name == name
    assert by_path.source == str(PAPER / f"{name}.txt")
    assert np.array_equal(by_name.walls, by_path.walls)
    assert by_name == by_txt
    assert by_name.sha256 == by_path.sha256
    assert by_name.maze_id == by_path.maze_id


def test_load_maze_prefers_an_existing_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A user's file named like a shipped maze is what they meant.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "2013apec").write_text(TINY)
    maze = load_maze("2013apec")
    assert (maze.width, maze.height) == (2, 2)
    assert maze.source == "2013apec"


@pytest.mark.parametrize("name", ["foo", "foo.txt", "../world/mazes/2013apec", "mazes/2013apec.txt", ""])
def test_load_maze_unknown(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(MazeError) as info:
        load_maze(name)
    message = str(info.value)
    assert "\n" not in message
    assert f"unknown maze {name!r}" in message
    assert "not a shipped maze" in message and "--list" in message
    assert info.value.line == 0 and info.value.col is None


# --- tolerant reading ------------------------------------------------------------------------------


@pytest.mark.parametrize("path", PAPER_FILES[:3] + HALFSIZE_FILES[:2], ids=_id)
def test_line_end_and_trailing_blank_variants(path: Path) -> None:
    clean = path.read_text().rstrip("\n") + "\n"
    reference = parse_maze(clean).walls
    variants = {
        "crlf": clean.replace("\n", "\r\n"),
        "cr": clean.replace("\n", "\r"),
        "no final newline": clean.rstrip("\n"),
        "trailing blank lines": clean + "\n\n   \n",
        "crlf and trailing blanks": clean.replace("\n", "\r\n") + "\r\n\r\n",
        "trailing spaces": clean.replace("\n", "   \n"),
        "bom": "\ufeff" + clean,
    }
    for what, text in variants.items():
        assert np.array_equal(parse_maze(text).walls, reference), what


@needs_shared
def test_crlf_files_in_data() -> None:
    for name in ["br2025-robochallenge-day1", "br2025-robochallenge-day2"]:
        raw = (CLASSIC / f"{name}.txt").read_bytes()
        assert b"\r\n" in raw
        maze = read_maze(CLASSIC / f"{name}.txt")
        assert np.array_equal(maze.walls, parse_maze(raw.decode().replace("\r\n", "\n")).walls)


def test_mazefiles_format_with_marks() -> None:
    text = "o---o---o\n| G |   |\no   o---o\n| S     |\no---o---o\n"
    maze = parse_maze(text, source="x/tiny.txt")
    assert maze.name == "tiny"
    assert maze.walls.tolist() == [[N | E | W, N | S | W | E], [S | W, N | S | E]]
    assert np.array_equal(parse_maze(render_ascii(maze)).walls, maze.walls)


def test_short_wall_lines_mean_spaces() -> None:
    # rstrip removes the spaces of open cells at the end of a wall line.
    full = parse_maze("+-+-+\n|    \n+-+-+\n")
    short = parse_maze("+-+-+\n|\n+-+-+\n")
    assert np.array_equal(full.walls, short.walls)
    assert short.is_open(0, 0, EAST) and not short.is_open(1, 0, EAST)


def test_border_gap_is_closed() -> None:
    maze = parse_maze("+ +-+\n|   |\n+-+ +\n")
    assert maze.walls[0, 0] & N and maze.walls[0, 1] & S
    assert not maze.is_open(0, 0, NORTH) and not maze.is_open(1, 0, SOUTH)


def test_parse_defaults() -> None:
    maze = parse_maze(TINY)
    assert maze.name == "unnamed" and maze.source == "<string>"
    assert maze.sha256 == hashlib.sha256(TINY.encode()).hexdigest()
    named = parse_maze(TINY, source="a/b.txt", name="n", sha256="ab" * 32)
    assert (named.name, named.source, named.sha256) == ("n", "a/b.txt", "ab" * 32)
    assert parse_maze(TINY, source="a/b.txt").name == "b"


# --- render round trip -----------------------------------------------------------------------------


@pytest.mark.parametrize("path", PAPER_FILES, ids=_id)
def test_render_round_trip_paper(path: Path) -> None:
    maze = read_maze(path)
    text = render_ascii(maze)
    assert np.array_equal(parse_maze(text).walls, maze.walls)
    # The paper's files are already in this style: rendering reproduces them, '.' posts aside.
    assert text == path.read_text().replace(".", "+").rstrip("\n") + "\n"


@needs_shared
@pytest.mark.parametrize("index", range(10))
def test_render_round_trip_mazefiles(index: int) -> None:
    path = (HALFSIZE_FILES[:5] + CLASSIC_FILES[:5])[index]
    maze = read_maze(path)
    assert np.array_equal(parse_maze(render_ascii(maze)).walls, maze.walls)


# --- malformed input -------------------------------------------------------------------------------

MALFORMED = {
    # name: (text, line, col, words in the reason)
    "bad char in horizontal wall slot": (_lines_with(TINY, 1, "+-+x+"), 1, 4, "horizontal wall slot"),
    "bad char in vertical wall slot": (_lines_with(TINY, 2, "| x |"), 2, 3, "vertical wall slot"),
    "post in vertical wall slot": (_lines_with(TINY, 4, "| + |"), 4, 3, "vertical wall slot"),
    "bad char inside a cell": (_lines_with(TINY, 4, "|#  |"), 4, 2, "inside a cell"),
    "missing post": (_lines_with(TINY, 3, "+  -+"), 3, 3, "missing post"),
    "missing post at the end of a short line": (_lines_with(TINY, 5, "+-+"), 5, 5, "missing post"),
    "wrong char where a post belongs": (_lines_with(TINY, 3, "+ |-+"), 3, 3, "post"),
    "even line count": ("+-+-+\n| | |\n+ +-+\n|   |\n", 4, None, "even"),
    "empty file": ("", 1, None, "empty"),
    "blank file": ("\n  \n\r\n", 1, None, "empty"),
    "no post on line 1": ("x-+-+\n| | |\n+-+-+\n", 1, 1, "post"),
    "line 1 starts with a wall": ("|-+-+\n| | |\n+-+-+\n", 1, 1, "post"),
    "single post": ("+\n|\n+\n", 1, None, "single post"),
    "adjacent posts": ("++\n||\n++\n", 1, 2, "cell width"),
    "line 1 does not end on a post": ("+-+-+-\n| | |\n+-+-+\n", 1, 6, "does not end on a post"),
    "line longer than line 1": (_lines_with(TINY, 2, "| | | |"), 2, 6, "longer"),
    "maze interrupted": (_lines_with(TINY, 3, "x +-+"), 3, 1, "interrupted"),
    "blank line inside the maze": ("+-+-+\n| | |\n\n+ +-+\n|   |\n+-+-+\n", 3, 1, "blank line"),
    "no cells": ("+-+-+\n", 1, None, "no cells"),
    "partial mazefiles wall": ("o---o---o\n|   |   |\no---o-- o\n", 3, 6, "partial"),
    "bad char in mazefiles wall": ("o---o---o\n|   |   |\no---o-=-o\n", 3, 7, "horizontal wall slot"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed(case: str) -> None:
    text, line, col, words = MALFORMED[case]
    with pytest.raises(MazeError) as info:
        parse_maze(text, source="bad.txt")
    err = info.value
    assert (err.path, err.line, err.col) == ("bad.txt", line, col), str(err)
    assert words in err.reason
    where = f"bad.txt:{line}" if col is None else f"bad.txt:{line}:{col}"
    assert str(err) == f"{where}: {err.reason}"
    assert "\n" not in str(err)
    assert isinstance(err, ValueError)


# --- marks in tcp4me files: what the format allows, and what stays an error ----------------------------

# A 4x4 tcp4me maze whose goal-centre post (line 5, column 5) no wall touches, as in 00japan, 82us, 83us, 86,
# 94japan and museum (there it is line 17, column 17 of a 16x16 maze).
GOAL = """\
+-+-+-+-+
|       |
+ +-+-+ +
| |   | |
+ +{centre}+ +
| |   | |
+ +-+-+ +
|{start}      |
+-+-+-+-+
"""


@pytest.mark.parametrize("centre", [" ", "G", "A", "x"])
def test_tcp4me_goal_centre_post_may_be_blank_or_a_letter(centre: str) -> None:
    drawn = parse_maze(GOAL.format(centre=" + ", start=" "))
    marked = parse_maze(GOAL.format(centre=f" {centre} ", start=" "))
    assert np.array_equal(marked.walls, drawn.walls)
    # The goal area (1, 1)..(2, 2) is open inside: the centre post has no wall.
    assert marked.is_open(1, 1, EAST) and marked.is_open(1, 1, SOUTH) and marked.is_open(2, 2, NORTH)


def test_tcp4me_cell_marks_letters_and_a_bar_between_two_walls() -> None:
    # 82us, 83us, 86 and museum draw their start cell '|||': a '|' inside a cell closed on both sides.
    text = "+-+-+\n|||S|\n+ + +\n| | |\n+-+-+\n"
    plain = "+-+-+\n| | |\n+ + +\n| | |\n+-+-+\n"
    assert np.array_equal(parse_maze(text).walls, parse_maze(plain).walls)


_DRAWN = GOAL.format(centre=" + ", start=" ")
TCP4ME_ERRORS = {
    # name: (text, line, col, words in the reason)
    "blank post where a wall ends": (_lines_with(_DRAWN, 3, "+  -+-+ +"), 3, 3, "missing post where a wall"),
    "letter post where a wall ends": (_lines_with(_DRAWN, 3, "+ X-+-+ +"), 3, 3,
                                      "'X' in place of a post where a wall ends"),
    "letter post on a vertical wall": (_lines_with(GOAL.format(centre=" G ", start=" "), 6, "| | | | |"),
                                       5, 5, "where a wall ends"),
    "bar in a cell beside an open side": (GOAL.format(centre=" + ", start="|"), 8, 2, "'|' inside a cell"),
    "inner walls drawn one column off": (_lines_with(_DRAWN, 4, "|  |   ||"), 4, 4, "'|' inside a cell"),
    "digit in a cell": (_lines_with(TINY, 4, "|1  |"), 4, 2, "inside a cell"),
    "mazefiles: blank post": ("o---o---o\n|       |\no   o   o\n|       |\no---o---o\n".replace("o   o   o",
                              "o       o"), 3, 5, "missing post"),
    "mazefiles: letter in a cell": ("o---o---o\n| A     |\no---o---o\n", 2, 3, "inside a cell"),
}


@pytest.mark.parametrize("case", sorted(TCP4ME_ERRORS))
def test_marks_that_could_hide_a_wall_stay_errors(case: str) -> None:
    text, line, col, words = TCP4ME_ERRORS[case]
    with pytest.raises(MazeError) as info:
        parse_maze(text, source="m.txt")
    err = info.value
    assert (err.line, err.col) == (line, col), str(err)
    assert words in err.reason and "\n" not in str(err), str(err)


_TCP4ME = os.environ.get("MAZESWARM_TCP4ME_MAZES")


@pytest.mark.skipif(not _TCP4ME, reason="set MAZESWARM_TCP4ME_MAZES to a folder of tcp4me-style maze files "
                                        "(e.g. bblodget/MicromouseSim's mazes_text/)")
def test_every_tcp4me_file_reads() -> None:
    files = [p for p in sorted(Path(_TCP4ME).iterdir()) if p.is_file() and p.read_bytes()[:1] in (b"+", b".")]
    assert files
    for path in files:
        maze = read_maze(path)
        assert maze.walls.shape == (16, 16), path


def test_malformed_real_file_missing_last_line(tmp_path: Path) -> None:
    lines = (PAPER / "2013apec.txt").read_text().splitlines(keepends=True)
    bad = tmp_path / "2013apec.txt"
    bad.write_text("".join(lines[:-1]))
    with pytest.raises(MazeError) as info:
        read_maze(bad)
    assert (info.value.line, info.value.col) == (32, None)


def test_unreadable_and_undecodable(tmp_path: Path) -> None:
    with pytest.raises(MazeError) as info:
        read_maze(tmp_path / "missing.txt")
    assert info.value.line == 0 and str(info.value).startswith(f"{tmp_path / 'missing.txt'}:0: ")
    with pytest.raises(MazeError) as info:
        read_maze(tmp_path)
    assert info.value.line == 0
    latin = tmp_path / "latin.txt"
    latin.write_bytes(b"+-+\n|\xe9|\n+-+\n")
    with pytest.raises(MazeError) as info:
        read_maze(latin)
    assert (info.value.line, info.value.col) == (0, None) and "UTF-8" in info.value.reason


def test_maze_error_one_line_and_picklable() -> None:
    err = MazeError("p.txt", 3, None, "two\nlines")
    assert str(err) == "p.txt:3: two lines"
    again = pickle.loads(pickle.dumps(MazeError("p.txt", 3, 7, "why")))
    assert (again.path, again.line, again.col, again.reason) == ("p.txt", 3, 7, "why")
    assert str(again) == "p.txt:3:7: why"


# --- command line ----------------------------------------------------------------------------------


def _run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "world.maze_cli", *args], capture_output=True, text=True, cwd=cwd, timeout=60
    )


@pytest.mark.e2e
def test_cli_bad_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text(_lines_with(TINY, 1, "+-+x+"))
    result = _run_cli(str(bad), cwd=tmp_path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.splitlines() == [f"python -m world.maze_cli: error: {bad}:1:4: {parse_error_reason(bad)}"]


def parse_error_reason(path: Path) -> str:
    with pytest.raises(MazeError) as info:
        read_maze(path)
    return info.value.reason


@pytest.mark.e2e
def test_cli_unknown_maze(tmp_path: Path) -> None:
    result = _run_cli("no-such-maze", cwd=tmp_path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m world.maze_cli: error: no-such-maze:0: unknown maze 'no-such-maze'")


@pytest.mark.e2e
def test_cli_describes_and_lists(tmp_path: Path) -> None:
    result = _run_cli("2011minos", str(PAPER / "2013apec.txt"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    minos, apec = result.stdout.splitlines()
    sha = hashlib.sha256((PAPER / "2011minos.txt").read_bytes()).hexdigest()[:12]
    assert minos.split("\t") == ["2011minos", "16x16", sha, "reachable 242/256"]
    assert apec.split("\t")[0] == "2013apec" and apec.endswith("reachable 256/256")
    listed = _run_cli("--list", cwd=tmp_path)
    assert listed.returncode == 0 and listed.stdout.split() == shipped_mazes()


def test_main_in_process(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("")
    assert main([str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"python -m world.maze_cli: error: {bad}:1: empty file: no maze lines\n"
    assert main(["2012japan-ef"]) == 0
    assert "reachable 255/256" in capsys.readouterr().out


# --- the Maze API ----------------------------------------------------------------------------------


def test_constants() -> None:
    assert (N, E, S, W) == (1, 2, 4, 8)
    assert (STAY, NORTH, EAST, SOUTH, WEST) == (0, 1, 2, 3, 4)
    assert DIRS == {NORTH: (0, -1, N), EAST: (1, 0, E), SOUTH: (0, 1, S), WEST: (-1, 0, W)}


def test_is_open_and_neighbours() -> None:
    maze = parse_maze(TINY)
    # TINY, for reference: (1, 0) is walled in; the others form an L.
    #   +-+-+
    #   | | |
    #   + +-+
    #   |   |
    #   +-+-+
    assert maze.neighbours(0, 0) == [(0, 1)]
    assert maze.neighbours(1, 0) == []
    assert maze.neighbours(0, 1) == [(0, 0), (1, 1)]  # order N, E, S, W
    assert maze.neighbours(1, 1) == [(0, 1)]
    assert maze.is_open(0, 0, STAY) and maze.is_open(0, 0, SOUTH) and not maze.is_open(0, 0, NORTH)
    with pytest.raises(ValueError):
        maze.is_open(0, 0, 5)
    with pytest.raises(ValueError):
        maze.is_open(2, 0, NORTH)
    with pytest.raises(ValueError):
        maze.neighbours(-1, 0)


@pytest.mark.parametrize("name", ["2012japan-ef", "2011minos"])
def test_is_open_agrees_with_walls(name: str) -> None:
    maze = load_maze(name)
    for y in range(maze.height):
        for x in range(maze.width):
            for move, (_, _, bit) in DIRS.items():
                assert maze.is_open(x, y, move) == (not maze.walls[y, x] & bit)


def test_maze_is_immutable_and_hashable() -> None:
    maze = load_maze("2013apec")
    with pytest.raises(ValueError):
        maze.walls[0, 0] = 0
    with pytest.raises(AttributeError):
        maze.name = "x"  # type: ignore[misc]
    assert maze == load_maze("2013apec") and hash(maze) == hash(load_maze("2013apec"))
    assert maze != load_maze("2014apec")
    assert len({maze, load_maze("2013apec")}) == 1
    for clone in (pickle.loads(pickle.dumps(maze)), copy.deepcopy(maze)):
        assert clone == maze and not clone.walls.flags.writeable
    assert "walls" not in repr(maze)
    # The maze keeps its own copy of the array it was given.
    walls = np.zeros((2, 2), dtype=np.uint8)
    own = Maze(name="z", walls=walls, source="<string>", sha256="0" * 64)
    walls[0, 0] = 15
    assert own.walls[0, 0] == 0
    with pytest.raises(ValueError):
        Maze(name="z", walls=np.full((2, 2), 16), source="<string>", sha256="0" * 64)


def test_reachable() -> None:
    maze = parse_maze(TINY)
    assert reachable(maze, [(1, 0)]).tolist() == [[False, True], [False, False]]
    assert reachable(maze, [(1, 0), (0, 0)]).tolist() == [[True, True], [True, True]]
    assert reachable(maze, []).sum() == 0
    with pytest.raises(ValueError):
        reachable(maze, [(2, 2)])


# --- start cells -----------------------------------------------------------------------------------


def test_start_cells_corners() -> None:
    maze = load_maze("2012japan-ef")
    assert start_cells(maze, 4) == [(0, 0), (15, 0), (0, 15), (15, 15)]
    assert start_cells(maze, 1) == [(0, 0)]
    assert start_cells(maze, 2) == [(0, 0), (15, 0)]
    # The four centre cells tie at squared distance 98 from the corners; row-major order picks (7, 7).
    assert start_cells(maze, 5)[4] == (7, 7)
    assert start_cells(maze, 6)[:5] == start_cells(maze, 5)


# A 32x32 maze when the half-size collection is absent: the open grid of that size (border only).
_BORDER, _CELLS, _POSTS_ONLY = "+" + "-+" * 32, "|" + " " * 63 + "|", "+" + " +" * 32
_OPEN_32 = "\n".join([_BORDER] + [_CELLS, _POSTS_ONLY] * 31 + [_CELLS, _BORDER]) + "\n"


@pytest.mark.parametrize("source", ["2013apec", "32x32"])
def test_start_cells_distinct(source: str) -> None:
    if source == "32x32":
        maze = read_maze(HALFSIZE_FILES[0]) if HALFSIZE_FILES else parse_maze(_OPEN_32)
    else:
        maze = read_maze(PAPER / f"{source}.txt")
    assert maze.width in (16, 32)
    cells = start_cells(maze, 64)
    assert len(cells) == len(set(cells)) == 64
    assert all(0 <= x < maze.width and 0 <= y < maze.height for x, y in cells)
    assert cells[:4] == [(0, 0), (maze.width - 1, 0), (0, maze.height - 1), (maze.width - 1, maze.height - 1)]
    assert start_cells(maze, 64) == cells


def test_start_cells_limits() -> None:
    maze = load_maze("maze2")
    every = start_cells(maze, 256)
    assert sorted(every) == [(x, y) for x in range(16) for y in range(16)]
    for n in (0, -1, 257):
        with pytest.raises(ValueError):
            start_cells(maze, n)


def test_start_cells_on_degenerate_mazes() -> None:
    line = parse_maze("+-+-+-+\n|     |\n+-+-+-+\n")
    assert start_cells(line, 3) == [(0, 0), (2, 0), (1, 0)]
    single = parse_maze("+-+\n| |\n+-+\n")
    assert start_cells(single, 1) == [(0, 0)]
    with pytest.raises(ValueError):
        start_cells(single, 2)
