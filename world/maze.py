"""Micromouse mazes: one tolerant reader for both text formats, wall queries, start cells.

Conventions fixed for the whole project (world, netem, robots and metrics rely on them):

* A cell is ``(x, y)``: ``x`` is the column, 0..W-1 from west to east; ``y`` is the row, 0..H-1 from
  north to south. Row 0 is the top of the text file, the north border. The micromouse start cell is
  the south-west corner ``(0, H-1)``.
* ``Maze.walls[y, x]`` is a uint8 bitmask: ``N=1, E=2, S=4, W=8``. Every wall is recorded on both of
  its sides, and the outer border is always closed (see ``parse_maze``).
* Moves are plain ints: ``STAY=0, NORTH=1, EAST=2, SOUTH=3, WEST=4``; ``NORTH`` means ``y - 1``.

Two text formats are read by the same code, which takes the cell width from line 0:

* tcp4me style (the paper's mazes), 2 characters per cell::

      +-+-+
      |   |
      + +-+
      | | |
      .-+-+

  Posts and cell centres may carry marks where they cannot hide a wall: a post that no wall touches may be
  blank or a letter (the goal-centre ``G`` or ``A`` of some contest files), a cell may hold a letter, or
  ``|`` between two walls (some files draw the start cell ``|||``); a post where a wall ends must be drawn.

* micromouseonline/mazefiles style, 4 characters per cell, posts ``o`` (every one drawn), cell centres may
  hold ``S`` or ``G``::

      o---o---o
      | G     |
      o   o---o
      | S |   |
      o---o---o

Everything here is pure except ``read_maze``, ``load_maze``, and ``shipped_mazes``, which
touch files (the command line is world.maze_cli); the rest can be unit-tested on strings.
"""

from __future__ import annotations

import hashlib
import importlib.resources
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swarm import grid
from swarm.grid import DIRS, EAST, NORTH, SOUTH, STAY, WEST, E, N, S, W
from swarm.paths import MAX_MAZE_BYTES, PathError, read_bounded

__all__ = [
    "DIRS",
    "E",
    "EAST",
    "MAZES_32X32",
    "N",
    "NORTH",
    "PAPER_MAZES",
    "training_mazes",
    "eval_mazes",
    "S",
    "SOUTH",
    "STAY",
    "W",
    "WEST",
    "Maze",
    "MazeError",
    "load_maze",
    "parse_maze",
    "reachable",
    "read_maze",
    "render_ascii",
    "shipped_mazes",
    "start_cells",
]

# The 17 mazes of the paper's experiments, shipped in world/mazes/. Written out rather than derived
# from the package listing so that importing this module does no I/O; a test checks it against
# shipped_mazes().
PAPER_MAZES: tuple[str, ...] = (
    "2009japanb",
    "2010japan",
    "2011minos",
    "2011robotic",
    "2011uk-techfest",
    "2012japan-ef",
    "2012japan-eq",
    "2012minos",
    "2012uk-techfest",
    "2013apec",
    "2013japan",
    "2014apec",
    "2014japan",
    "2015apec",
    "2015japan",
    "2016apec",
    "95japx",
)

# Larger mazes: 32x32 half-size contest finals from micromouseonline/mazefiles, shipped in world/mazes/32x32/
# (provenance in world/mazes/README.md). Loaded by name like the paper's (load_maze("japan2019hef")), but not
# among shipped_mazes(), which lists the 16x16 set the experiments sweep. A test checks this list against
# the folder.
MAZES_32X32: tuple[str, ...] = ("japan2013hef", "japan2016hef", "japan2019hef", "japan2024hef")
_FOLDER_32X32 = "32x32"

# '.' is the bottom-left post of 16 of the paper's files; 'o' is the mazefiles post.
_POSTS = frozenset("+o.")
# In tcp4me files (2 characters per cell) only the wall slots carry walls; posts and cell centres are drawing,
# and some files mark them: the goal-centre post is blank in 00japan and holds 'A' or 'G' in 82us, 83us, 86,
# 94japan and museum, and the start cell of 82us, 83us, 86 and museum is drawn '|||' (bblodget/MicromouseSim's
# copies of www.tcp4me.com/mmr/mazes; that simulator's converter reads the wall slots only). We accept such
# marks where they cannot hide a wall: a post may be blank or a letter only if no wall touches it (a wall
# ends on a drawn post), a cell may hold a letter, or '|' only between two walls (a wall line shifted by one
# column puts each '|' between spaces, and stays an error). The mazefiles format (4 characters per cell)
# requires every post ("all posts must be present in the grid even if there is no wall attached to them",
# micromouseonline/mazefiles README) and marks cells with 'S' or 'G' only.
_TCP4ME_CELL = 2
# What a cell centre may hold: mazefiles mark the start and goal cells.
_CELL_MARKS = frozenset(" SG")
_LINE_STARTS = _POSTS | {"|"}
_NOT_A_POST = "does not start with a post ('+', 'o' or '.')"
_PACKAGE = "world"
_PACKAGE_DIR = "mazes"
_LIST_HINT = "see python -m world.maze_cli --list"


class MazeError(ValueError):
    """A maze that cannot be read, located like a compiler error.

    ``str(e)`` is one line, ``"{path}:{line}:{col}: {reason}"`` (``":{col}"`` left out when ``col`` is
    None), so command-line tools can print it as is.

    Attributes:
        path: The file (or pseudo-path such as ``"<string>"``) the maze came from.
        line: 1-based line number of the problem; 0 when the file as a whole is at fault (unreadable,
            undecodable, unknown name).
        col: 1-based column of the offending character, or None when no single character is to blame.
        reason: What is wrong, in words.
    """

    def __init__(self, path: str, line: int, col: int | None, reason: str) -> None:
        # Keep all four in args so the exception pickles (e.g. across a process pool) unchanged.
        super().__init__(path, line, col, reason)
        self.path = str(path)
        self.line = line
        self.col = col
        # A reason spanning lines would break the one-line contract of the CLI.
        self.reason = " ".join(str(reason).split())

    def __str__(self) -> str:
        where = f"{self.path}:{self.line}" if self.col is None else f"{self.path}:{self.line}:{self.col}"
        return f"{where}: {self.reason}"


@dataclass(frozen=True)
class Maze:
    """An immutable maze: the wall bitmask plus where it came from.

    Equality compares name, source, sha256 and the walls' contents; the hash uses the first three
    (the walls are a function of the bytes that sha256 names).

    Attributes:
        name: Short name, the file stem (e.g. ``"2012japan-ef"``).
        walls: uint8 array of shape (H, W); ``walls[y, x]`` holds the N/E/S/W bits of cell (x, y).
            Read-only.
        source: The path the maze was read from, or ``"package:world/mazes/NAME.txt"`` for a shipped one.
        sha256: Hex SHA-256 of the file's raw bytes; ties results to the exact maze content.
    """

    name: str
    walls: np.ndarray = field(repr=False)
    source: str
    sha256: str

    def __post_init__(self) -> None:
        walls = np.array(self.walls, dtype=np.uint8, copy=True)
        if walls.ndim != 2 or walls.shape[0] < 1 or walls.shape[1] < 1:
            raise ValueError(f"walls must be a non-empty 2-D array, got shape {walls.shape}")
        if int(walls.max()) > N | E | S | W:
            raise ValueError("walls holds bits other than N, E, S, W")
        # Our own copy, read-only: a maze is shared by world, metrics and tests, and nobody may move a
        # wall under the others' feet.
        walls.flags.writeable = False
        object.__setattr__(self, "walls", walls)

    def __eq__(self, other: object) -> bool:
        # The generated __eq__ would compare the arrays with ==, whose truth value is ambiguous.
        if not isinstance(other, Maze):
            return NotImplemented
        return (
            self.name == other.name
            and self.source == other.source
            and self.sha256 == other.sha256
            and np.array_equal(self.walls, other.walls)
        )

    def __hash__(self) -> int:
        return hash((self.name, self.source, self.sha256))

    def __reduce__(self) -> tuple[Any, ...]:
        # Rebuild through __init__ so an unpickled or deep-copied maze is read-only again.
        return (Maze, (self.name, np.array(self.walls), self.source, self.sha256))

    @property
    def width(self) -> int:
        """Number of columns W."""
        return int(self.walls.shape[1])

    @property
    def height(self) -> int:
        """Number of rows H."""
        return int(self.walls.shape[0])

    @property
    def maze_id(self) -> str:
        """Versioned id, ``"{name}-{sha256[:12]}"``: an edited file gets a new id."""
        return f"{self.name}-{self.sha256[:12]}"

    def _check_cell(self, x: int, y: int) -> None:
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ValueError(f"cell ({x}, {y}) is outside the {self.width}x{self.height} maze")

    def is_open(self, x: int, y: int, move: int) -> bool:
        """Whether a robot in cell (x, y) can make ``move``.

        Args:
            x: Column of the cell.
            y: Row of the cell.
            move: One of STAY, NORTH, EAST, SOUTH, WEST.

        Returns:
            False if a wall blocks the move or it would leave the grid; True otherwise (STAY is
            always possible).

        Raises:
            ValueError: If (x, y) is outside the grid or ``move`` is not a move.
        """
        self._check_cell(x, y)
        if move == STAY:
            return True
        try:
            dx, dy, bit = DIRS[move]
        except KeyError:
            raise ValueError(f"unknown move {move!r}; expected one of 0..4") from None
        if not (0 <= x + dx < self.width and 0 <= y + dy < self.height):
            # The grid edge blocks whatever the bitmask says, so a robot can never leave the maze.
            return False
        return not (int(self.walls[y, x]) & bit)

    def neighbours(self, x: int, y: int) -> list[tuple[int, int]]:
        """Cells reachable from (x, y) in one move, in the order N, E, S, W.

        Raises:
            ValueError: If (x, y) is outside the grid.
        """
        return [(x + dx, y + dy) for move, (dx, dy, _) in DIRS.items() if self.is_open(x, y, move)]


def _default_name(source: str) -> str:
    # "<string>" and similar pseudo-sources have no useful stem.
    if source.startswith("<"):
        return "unnamed"
    return Path(source.removeprefix("package:")).stem or "unnamed"


def _maze_lines(text: str, source: str) -> list[str]:
    """Split text into the maze's lines: normalised, rstripped, the leading run of maze lines."""
    # A BOM would make line 1 start with a non-post character; editors on Windows add one.
    text = text.removeprefix("\ufeff")
    lines = [line.rstrip() for line in text.replace("\r\n", "\n").replace("\r", "\n").split("\n")]
    if not any(lines):
        raise MazeError(source, 1, None, "empty file: no maze lines")

    kept = 0
    while kept < len(lines) and lines[kept][:1] in _LINE_STARTS:
        kept += 1
    if kept == 0:
        raise MazeError(source, 1, 1, f"line {_NOT_A_POST}, found {lines[0][:1]!r}")

    # What follows the maze is ignored (trailing blank lines occur in the data), unless more maze lines
    # come later: then the maze was interrupted and silently truncating it would give a wrong maze.
    if any(line[:1] in _LINE_STARTS for line in lines[kept + 1 :]):
        found = lines[kept][:1]
        what = "a blank line" if not found else f"{found!r}"
        raise MazeError(
            source,
            kept + 1,
            1,
            f"maze interrupted: line starts with {what}, not a post or '|' (a gap in the west border?)",
        )
    return lines[:kept]


def _geometry(lines: list[str], source: str) -> tuple[int, int, int]:
    """Cell width c, W and H from the maze lines, checking that they fit together."""
    line0 = lines[0]
    if line0[0] not in _POSTS:
        raise MazeError(source, 1, 1, f"line {_NOT_A_POST}, found {line0[0]!r}")
    c = next((i for i in range(1, len(line0)) if line0[i] in _POSTS), None)
    if c is None:
        raise MazeError(source, 1, None, "line has a single post, so the cell width cannot be told")
    if c < 2:
        raise MazeError(source, 1, 2, "two adjacent posts leave no room for a wall (cell width 1)")
    width, extra = divmod(len(line0) - 1, c)
    if extra:
        reason = f"line does not end on a post (length {len(line0)} is not {c}*W+1)"
        raise MazeError(source, 1, c * width + 2, reason)
    if len(lines) % 2 == 0:
        reason = f"the maze has {len(lines)} lines, an even number; it must be 2H+1, ending with a post line"
        raise MazeError(source, len(lines), None, reason)
    height = (len(lines) - 1) // 2
    if width < 1 or height < 1:
        raise MazeError(source, 1, None, f"maze has no cells ({width}x{height})")
    for i, line in enumerate(lines):
        if len(line) > len(line0):
            reason = f"line is longer than line 1 ({len(line)} > {len(line0)} characters)"
            raise MazeError(source, i + 1, len(line0) + 1, reason)
    return c, width, height


def _post_line(line: str, lineno: int, c: int, width: int, source: str, above: str | None = None,
               below: str | None = None) -> list[bool]:
    """The horizontal walls of a post line (posts at columns c*x, walls between them).

    ``above`` and ``below`` are the neighbouring wall lines (padded), to tell whether a wall touches a post.
    """
    for x in range(width + 1):
        ch = line[c * x]
        if ch in _POSTS:
            continue
        if c == _TCP4ME_CELL and (ch == " " or (ch.isascii() and ch.isalpha())):
            col = c * x
            touching = [line[col - 1] if x > 0 else " ", line[col + 1] if x < width else " ",
                        above[col] if above is not None else " ", below[col] if below is not None else " "]
            if all(t == " " for t in touching):
                continue  # a post no wall touches: tcp4me may leave it out or label it
            reason = (f"{'missing post' if ch == ' ' else f'{ch!r} in place of a post'} where a wall ends "
                      f"(expected '+' or '.'; only a post that no wall touches may be blank or a letter)")
            raise MazeError(source, lineno, col + 1, reason)
        what = "missing post" if ch == " " else f"unexpected {ch!r} where a post belongs"
        raise MazeError(source, lineno, c * x + 1, f"{what} (expected '+', 'o' or '.')")
    walls = []
    for x in range(width):
        slot = line[c * x + 1 : c * x + c]
        for k, ch in enumerate(slot):
            if ch not in "- ":
                reason = f"unexpected {ch!r} in a horizontal wall slot (expected '-' or ' ')"
                raise MazeError(source, lineno, c * x + 2 + k, reason)
        if len(set(slot)) > 1:
            # A half-drawn wall is ambiguous: is the wall there or not?
            reason = f"partial horizontal wall {slot!r} (expected {'-' * (c - 1)!r} or spaces)"
            raise MazeError(source, lineno, c * x + 2, reason)
        walls.append(slot[0] == "-")
    return walls


def _wall_line(line: str, lineno: int, c: int, width: int, source: str) -> list[bool]:
    """The vertical walls of a cell line ('|' at columns c*x, cell centres between them)."""
    walls = []
    for x in range(width + 1):
        ch = line[c * x]
        if ch not in "| ":
            reason = f"unexpected {ch!r} in a vertical wall slot (expected '|' or ' ')"
            raise MazeError(source, lineno, c * x + 1, reason)
        walls.append(ch == "|")
    for x in range(width):
        for k in range(1, c):
            ch = line[c * x + k]
            if ch in _CELL_MARKS:
                continue
            letter = ch.isascii() and ch.isalpha()
            if c == _TCP4ME_CELL and (letter or (ch == "|" and walls[x] and walls[x + 1])):
                continue  # a mark: a letter, or '|' between two walls (the start cell of 82us is drawn '|||')
            expected = "' ', a letter, or '|' between two walls" if c == _TCP4ME_CELL else "' ', 'S' or 'G'"
            reason = f"unexpected {ch!r} inside a cell (expected {expected})"
            raise MazeError(source, lineno, c * x + k + 1, reason)
    return walls


def parse_maze(
    text: str,
    *,
    source: str = "<string>",
    name: str | None = None,
    sha256: str | None = None,
) -> Maze:
    """Parse a maze in tcp4me (2 characters per cell) or mazefiles (4 characters per cell) style.

    The reader normalises CRLF and CR line ends, strips trailing whitespace, and keeps the leading run
    of lines that start with a post (``+``, ``o``, ``.``) or ``|``; trailing blank lines are ignored.
    The cell width ``c`` is the distance between the first two posts of line 1; a maze is ``2H+1``
    lines of ``c*W+1`` characters, shorter lines meaning spaces. The wall above cell (x, y) is on line
    ``2y`` (0-based) at columns ``c*x+1 .. c*x+c-1`` (``-`` or ``---``), the wall west of it on line
    ``2y+1`` at column ``c*x`` (``|``).

    The outer border is always closed in the result, even where the file leaves a gap, so that the
    bitmask and ``Maze.is_open`` agree everywhere (none of the known contest files has a gap).

    Args:
        text: The file's content.
        source: Where the text came from; used in error messages and stored on the maze.
        name: Maze name; defaults to the stem of ``source``.
        sha256: Hex SHA-256 of the file's raw bytes; defaults to the hash of ``text`` encoded as UTF-8
            (equal to the file's hash only if ``text`` is the file's exact, untranslated content).

    Returns:
        The maze.

    Raises:
        MazeError: With the 1-based line and column of the first offending character.
    """
    lines = _maze_lines(text, source)
    c, width, height = _geometry(lines, source)

    # h[j, x]: wall on the j-th horizontal line (0..H) above column x; v[y, j]: wall on the j-th
    # vertical line (0..W) of row y. One slot per wall, so both sides of a wall get the same answer.
    h = np.zeros((height + 1, width), dtype=bool)
    v = np.zeros((height, width + 1), dtype=bool)
    padded = [raw.ljust(len(lines[0])) for raw in lines]  # lines shorter than needed mean spaces
    for i, line in enumerate(padded):
        if i % 2 == 0:
            above = padded[i - 1] if i > 0 else None
            below = padded[i + 1] if i + 1 < len(padded) else None
            h[i // 2] = _post_line(line, i + 1, c, width, source, above, below)
        else:
            v[i // 2] = _wall_line(line, i + 1, c, width, source)

    # Close the border: robots must never see an opening to the outside that is_open would refuse.
    h[0, :] = h[-1, :] = True
    v[:, 0] = v[:, -1] = True

    walls = (
        h[:-1, :] * N  # the line above row y
        | v[:, 1:] * E  # the line right of column x
        | h[1:, :] * S  # the line below row y
        | v[:, :-1] * W  # the line left of column x
    ).astype(np.uint8)
    if sha256 is None:
        sha256 = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if name is None:
        name = _default_name(source)
    return Maze(name=name, walls=walls, source=source, sha256=sha256)


def _parse_bytes(data: bytes, *, source: str, name: str | None = None) -> Maze:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        reason = f"not UTF-8 text: byte {exc.start} is 0x{data[exc.start]:02x}"
        raise MazeError(source, 0, None, reason) from None
    return parse_maze(text, source=source, name=name, sha256=hashlib.sha256(data).hexdigest())


def read_maze(path: str | Path) -> Maze:
    """Read a maze file of either format.

    Args:
        path: The file.

    Returns:
        The maze, named after the file's stem, with the SHA-256 of the file's raw bytes.

    Raises:
        MazeError: If the file cannot be read (line 0: missing, not a regular file, e.g. a FIFO or a
            device, or larger than swarm.flag_types.MAX_MAZE_BYTES, 1 MiB), is not UTF-8 (line 0), or is malformed.
    """
    source = str(path)
    try:
        data = read_bounded(path, MAX_MAZE_BYTES)
    except PathError as exc:
        raise MazeError(source, 0, None, f"cannot read file: {exc.reason}") from None
    return _parse_bytes(data, source=source)


def shipped_mazes() -> list[str]:
    """Sorted names of the mazes shipped in the package (``world/mazes/*.txt``)."""
    folder = importlib.resources.files(_PACKAGE).joinpath(_PACKAGE_DIR)
    names = (entry.name.removesuffix(".txt") for entry in folder.iterdir() if entry.name.endswith(".txt"))
    return sorted(names)


_TRAIN = "train"


def training_mazes() -> list[str]:
    """Sorted names (``train/NAME``) of the shipped training mazes (``world/mazes/train/``, no paper maze)."""
    folder = importlib.resources.files(_PACKAGE).joinpath(_PACKAGE_DIR, _TRAIN)
    names = (e.name.removesuffix(".txt") for e in folder.iterdir() if e.name.endswith(".txt"))
    return sorted(f"{_TRAIN}/{n}" for n in names)


_EVAL = "eval"


def eval_mazes() -> list[str]:
    """Sorted names (``eval/NAME``) of the shipped evaluation mazes (``world/mazes/eval/``: contest mazes that
    are neither paper nor training mazes, world.maze_split)."""
    folder = importlib.resources.files(_PACKAGE).joinpath(_PACKAGE_DIR, _EVAL)
    names = (e.name.removesuffix(".txt") for e in folder.iterdir() if e.name.endswith(".txt"))
    return sorted(f"{_EVAL}/{n}" for n in names)


def load_maze(name_or_path: str) -> Maze:
    """Load a maze by file path, or by the name of a shipped maze.

    An existing file wins over a shipped name, so a user's own file is never shadowed.

    Args:
        name_or_path: A path to a maze file, or a shipped name with or without ``.txt``
            (e.g. ``"2012japan-ef"``, or ``"train/13ye"`` for a training maze, see :func:`training_mazes`,
            ``"eval/NAME"`` for an evaluation maze, :func:`eval_mazes`).

    Returns:
        The maze. A shipped maze's source is ``"package:world/mazes/NAME.txt"``.

    Raises:
        MazeError: If it is neither a file nor a shipped maze, or the file is malformed.
    """
    path = Path(name_or_path)
    if path.exists() and not path.is_dir():  # a FIFO or a device is refused by read_maze, never opened
        return read_maze(path)
    name = str(name_or_path).removesuffix(".txt")
    # Membership in the listing (not a path join) keeps names like "../x" from reaching outside.
    if (name in shipped_mazes() or name.startswith(f"{_TRAIN}/") and name in training_mazes()
            or name.startswith(f"{_EVAL}/") and name in eval_mazes()):
        resource = importlib.resources.files(_PACKAGE).joinpath(_PACKAGE_DIR, f"{name}.txt")
        source = f"package:{_PACKAGE}/{_PACKAGE_DIR}/{name}.txt"
        return _parse_bytes(resource.read_bytes(), source=source, name=name)
    if name in MAZES_32X32:
        resource = importlib.resources.files(_PACKAGE).joinpath(_PACKAGE_DIR, _FOLDER_32X32, f"{name}.txt")
        source = f"package:{_PACKAGE}/{_PACKAGE_DIR}/{_FOLDER_32X32}/{name}.txt"
        return _parse_bytes(resource.read_bytes(), source=source, name=name)
    why = "a directory, not a file" if path.is_dir() else "not a file"
    reason = f"unknown maze {str(name_or_path)!r}: {why} and not a shipped maze ({_LIST_HINT})"
    raise MazeError(str(name_or_path), 0, None, reason)


def reachable(maze: Maze, starts: Iterable[tuple[int, int]]) -> np.ndarray:
    """Cells reachable from any of the start cells.

    Args:
        maze: The maze.
        starts: Start cells (x, y).

    Returns:
        bool array of shape (H, W); ``[y, x]`` is True if (x, y) is reachable (starts included).

    Raises:
        ValueError: If a start is outside the grid.
    """
    # Maze.neighbours' rule (a wall bit or the grid's edge blocks a move) on plain lists: a 64x64 maze took
    # tens of milliseconds through is_open, cell by cell, at the start of every episode.
    H, W = maze.height, maze.width
    rows = maze.walls.tolist()
    seen = [[False] * W for _ in range(H)]
    queue: deque[tuple[int, int]] = deque()
    for x, y in starts:
        maze._check_cell(x, y)
        if not seen[y][x]:
            seen[y][x] = True
            queue.append((x, y))
    steps = tuple(DIRS.values())
    while queue:
        x, y = queue.popleft()
        walls = rows[y][x]
        for dx, dy, bit in steps:
            nx, ny = x + dx, y + dy
            if not walls & bit and 0 <= nx < W and 0 <= ny < H and not seen[ny][nx]:
                seen[ny][nx] = True
                queue.append((nx, ny))
    return np.array(seen, dtype=bool).reshape(H, W)


def start_cells(maze: Maze, n: int) -> list[tuple[int, int]]:
    """Deterministic, distinct start cells for ``n`` robots.

    Robots 0..3 start in the corners in the order of the reference CORE scenario's nodes n1..n4:
    0 = NW (0, 0), 1 = NE (W-1, 0), 2 = SW (0, H-1), 3 = SE (W-1, H-1). Further robots are placed by
    farthest-point sampling over all cells: each next cell maximises the minimum squared Euclidean
    distance to the cells already chosen, ties going to the first cell in row-major order (y, then x).
    Walls are ignored, as the corners ignore them (paper/2011minos' NW corner is walled in).

    Args:
        maze: The maze.
        n: Number of robots, 1..W*H.

    Returns:
        ``n`` distinct cells (x, y), robot i at index i.

    Raises:
        ValueError: If n < 1 or n > W*H.
    """
    return grid.start_cells(maze.width, maze.height, n)


def render_ascii(maze: Maze) -> str:
    """Draw the maze in tcp4me style (2 characters per cell, posts ``+``).

    ``parse_maze(render_ascii(m)).walls`` equals ``m.walls``.

    Returns:
        2H+1 lines of 2W+1 characters, each ending in a newline.
    """
    walls = maze.walls
    out: list[str] = []
    for y in range(maze.height + 1):
        # The line above row y; the last line is the south side of the bottom row.
        if y < maze.height:
            tops = [bool(walls[y, x] & N) for x in range(maze.width)]
        else:
            tops = [bool(walls[y - 1, x] & S) for x in range(maze.width)]
        out.append("+" + "".join(("-" if t else " ") + "+" for t in tops))
        if y < maze.height:
            left = ["|" if walls[y, x] & W else " " for x in range(maze.width)]
            right = "|" if walls[y, maze.width - 1] & E else " "
            out.append("".join(f"{w} " for w in left) + right)
    return "\n".join(out) + "\n"
