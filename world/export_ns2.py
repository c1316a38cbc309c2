"""``python -m world.export_ns2 RUN_DIR [--out FILE]``: a run's motion as an ns-2 mobility script for CORE.

The script is what CORE's ns-2 scripted mobility model plays (``Ns2ScriptedMobility``; coreemu/core @ a5cff7f,
``daemon/core/location/mobility.py``, the same reader as CORE 4.8's ``daemon/core/mobility.py``):

* ``$node_(i) set X_ x`` / ``Y_ y`` / ``Z_ 0.0``: robot's initial position (CORE stores it at ``Z_``);
* ``$ns_ at T "$node_(i) setdest X Y SPEED"``: at time T (seconds) node i heads for (X, Y) at SPEED (px/s).

What the export fixes:

* **Positions** are CORE canvas pixels, ``swarm.grid.cell_to_px``: cell (x, y) at (42 + 72 x, 25 + 48 y),
  the frame of the reference code's CORE controller and of netem. CORE applies script coordinates to a node
  as they are (``setnodeposition`` -> ``node.position.set(x, y, z)``, no transformation), so y grows
  downwards, south, as on CORE's canvas. A tool that draws ns-2 coordinates with y up, such as NAM, shows
  the maze mirrored north to south.
* **Time.** A move from tick t to t + 1 is written at ``T = t * tick_s`` with ``SPEED = distance / tick_s``
  (144 px/s east-west, 96 px/s north-south at 0.5 s), so it ends at (t + 1) * tick_s: at time k * tick_s
  every node stands at its cell of tick k. ``tick_s`` is the run's ``tick_ms`` / 1000 (config.json). A robot
  that stays writes nothing.
* **Node numbering.** CORE reads ``$node_(i)`` as CORE node id i (``Ns2ScriptedMobility.map``: the optional
  "node mapping" setting, else i itself). Robot k is written as ``$node_(k + 1)`` by default, so the script
  plays on the reference scenario ``shared/core/maze.xml`` as it is: robot 0 = n1 (COREID 1), ..., robot 3
  = n4. ``--first-node 0`` writes ns-2's own 0-based numbering (ns-3's ``Ns2MobilityHelper``, BonnMotion);
  CORE then needs the node mapping ``0:1,1:2,2:3,3:4``.
* **Failed robots.** A robot that leaves the run has no rows after its last tick; the script gives it no
  more waypoints, so CORE leaves the node where it was (ns-2 mobility cannot remove a node), and a comment
  line ``# robot k ($node_(i)) left the run at tick t`` records when. CORE skips lines not starting ``$n``.

Input, checked (one line naming the file and line, exit status 2 on any problem): ``config.json``
(``tick_ms``, ``maze_size``, ``robots``) and ``trajectories.csv`` (header ``tick,robot,x,y``; one row per
live robot per tick, ticks from 0 without gaps, robots in id order within a tick, each step at most one
cell, a robot that is gone never comes back). Both are read streaming, so memory stays proportional to the
team, not the run; the script is written to a new temporary file beside it and renamed, so a failed export
leaves no half file.

Output, checked before anything is written (one line, exit status 2): ``--out`` must not be one of the run's
recorded files (``config.json``, ``trajectories.csv``, ``metrics.csv``, ``summary.json``, the recording: an
export never replaces what it reads or what the run recorded, whatever path names them), must not be an
existing directory, FIFO, device or socket (renaming over ``/dev/null`` would replace the device with a
regular file), and must be in an existing folder.
"""

from __future__ import annotations

import csv
import json
import math
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from swarm.config import MAX_TICK_MS, MIN_TICK_MS
from swarm.flag_types import Parser, fail_usage, int_range
from swarm.grid import cell_to_px
from swarm.paths import file_kind
from world.artifacts import PARTIAL_RECORDING, RECORDING

PROG = "python -m world.export_ns2"
COLUMNS = ["tick", "robot", "x", "y"]
MAX_CONFIG_BYTES = 1 << 20
DEFAULT_NAME = "mobility.scen"
#: A run folder's recorded files, which an export never writes over.
RUN_FILES = ("config.json", "trajectories.csv", "metrics.csv", "summary.json", RECORDING, PARTIAL_RECORDING)


class ExportError(ValueError):
    """Input the export cannot take; ``str(e)`` is one line, ``"{file}:{line}: {reason}"`` or
    ``"{file}: {reason}"``."""


@dataclass(frozen=True)
class RunMotion:
    """What the export needs of a run's configuration."""

    tick_s: float
    width: int
    height: int
    robots: int


def _fmt(v: float) -> str:
    # repr: the shortest text that reads back to the same float, so the script loses nothing.
    return repr(float(v))


def ns2_lines(motion: RunMotion, rows: Iterable[tuple[int, int, int, int]], first_node: int = 1,
              where: str = "trajectories", first_line: int = 1) -> Iterator[str]:
    """The mobility script's lines (no line ends), from trajectory rows in file order.

    Args:
        motion: Tick length, maze size and team size.
        rows: (tick, robot, x, y), one per live robot per tick, in tick order and robot order within a tick
            (trajectories.csv, or ``swarm.sim.SimResult.trajectories``).
        first_node: ns-2 node number of robot 0.
        where: Named in errors, with the row's line number.
        first_line: The line number of the first row (2 in trajectories.csv, after the header).

    Raises:
        ExportError: Rows that are not a trajectory (see the module docstring).
    """
    tick_s, n = motion.tick_s, motion.robots
    yield (f"# mazeswarm run: ns-2 mobility for CORE's ns-2 scripted mobility, {n} robots on a "
           f"{motion.width}x{motion.height} maze, tick {_fmt(tick_s)} s")
    yield ("# positions: CORE canvas pixels, cell (x, y) at (42 + 72 x, 25 + 48 y), y growing south; "
           f"$node_(k + {first_node}) is robot k")
    seen: dict[int, tuple[int, int, int]] = {}  # robot -> (tick, x, y) of its latest row
    tick, prev = -1, -1  # the current tick, and the robot of its latest row

    def missing(done: int) -> Iterator[str]:
        """Comments for the robots that have no row at tick ``done``, which has just ended."""
        if done == 0:
            for j in sorted(set(range(n)) - set(seen)):
                yield f"# robot {j} ($node_({j + first_node})) has no row at tick 0: no position written"
        else:
            for j in sorted(j for j, (last, _, _) in seen.items() if last == done - 1):
                yield f"# robot {j} ($node_({j + first_node})) left the run at tick {done}"

    for i, (t, k, x, y) in enumerate(rows, start=first_line):
        if tick < 0 and t != 0:
            raise ExportError(f"{where}:{i}: the first row is at tick {t}; ticks run 0, 1, 2 ... "
                              f"without gaps")
        if t != tick:
            if t != tick + 1:
                raise ExportError(f"{where}:{i}: tick {t} follows tick {tick}; ticks run 0, 1, 2 ... "
                                  f"without gaps")
            if tick >= 0:
                yield from missing(tick)
            tick, prev = t, -1
        if not 0 <= k < n:
            raise ExportError(f"{where}:{i}: robot {k} is not one of the run's {n} robots")
        if k <= prev:
            raise ExportError(f"{where}:{i}: robot {k} after robot {prev} at tick {t}; rows of a tick "
                              f"come once per robot, in id order")
        if not (0 <= x < motion.width and 0 <= y < motion.height):
            size = f"{motion.width}x{motion.height}"
            raise ExportError(f"{where}:{i}: cell ({x}, {y}) is outside the {size} maze")
        if t > 0 and seen.get(k, (-2,))[0] != t - 1:
            raise ExportError(f"{where}:{i}: robot {k} has a row at tick {t} but none at tick {t - 1}")
        prev, node = k, k + first_node
        px, py = cell_to_px(x, y)
        if t == 0:
            yield f"$node_({node}) set X_ {_fmt(px)}"
            yield f"$node_({node}) set Y_ {_fmt(py)}"
            yield f"$node_({node}) set Z_ 0.0"
        else:
            _, ox, oy = seen[k]
            step = abs(x - ox) + abs(y - oy)
            if step > 1:
                raise ExportError(f"{where}:{i}: robot {k} jumps from ({ox}, {oy}) to ({x}, {y}) between "
                                  f"ticks {t - 1} and {t}; a tick moves a robot one cell at most")
            if step:
                qx, qy = cell_to_px(ox, oy)
                speed = math.hypot(px - qx, py - qy) / tick_s
                dest = f"{_fmt(px)} {_fmt(py)} {_fmt(speed)}"
                yield f'$ns_ at {_fmt((t - 1) * tick_s)} "$node_({node}) setdest {dest}"'
        seen[k] = (t, x, y)
    if tick < 0:
        raise ExportError(f"{where}: no rows: the run recorded no tick")
    yield from missing(tick)


# ------------------------------------------------------------------------------------------------- files

def _open_regular(path: Path, mode: str = "r") -> IO[str]:
    """Open a run file for reading, refusing anything but a regular file (a FIFO would block the export)."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise ExportError(f"{path}: cannot read: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ExportError(f"{path}: not a regular file")
    try:
        return open(path, mode, newline="", encoding="utf-8")
    except OSError as e:
        raise ExportError(f"{path}: cannot read: {e.strerror or e}") from None


def read_motion(config_path: Path) -> RunMotion:
    """Tick length, maze size and team size from a run's config.json.

    Raises:
        ExportError: Unreadable, not JSON, or without valid ``tick_ms``, ``maze_size`` and ``robots``.
    """
    with _open_regular(config_path) as f:
        try:
            text = f.read(MAX_CONFIG_BYTES + 1)
        except (OSError, UnicodeDecodeError) as e:
            raise ExportError(f"{config_path}: cannot read: {' '.join(str(e).split())}") from None
    if len(text) > MAX_CONFIG_BYTES:
        raise ExportError(f"{config_path}: larger than 1 MiB, not a run configuration")
    try:
        cfg = json.loads(text)
    except (ValueError, RecursionError) as e:
        raise ExportError(f"{config_path}: not JSON: {' '.join(str(e).split())}") from None
    if not isinstance(cfg, dict):
        raise ExportError(f"{config_path}: not a JSON object")
    tick_ms, size, robots = cfg.get("tick_ms"), cfg.get("maze_size"), cfg.get("robots")
    # The run configuration's bounds (swarm.config): a tick too short for a float (5e-324 ms) would make
    # every speed infinite.
    if (isinstance(tick_ms, bool) or not isinstance(tick_ms, int | float)
            or not MIN_TICK_MS <= tick_ms <= MAX_TICK_MS):
        raise ExportError(f"{config_path}: tick_ms must be a number in [{MIN_TICK_MS:g}, {MAX_TICK_MS:g}], "
                          f"got {tick_ms!r}")
    if not (isinstance(size, list) and len(size) == 2 and all(_positive_int(v) for v in size)):
        raise ExportError(f"{config_path}: maze_size must be [W, H], two integers > 0, got {size!r}")
    if not _positive_int(robots):
        raise ExportError(f"{config_path}: robots must be an integer > 0, got {robots!r}")
    return RunMotion(tick_s=float(tick_ms) / 1000.0, width=size[0], height=size[1], robots=robots)


def _positive_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v > 0


def read_rows(f: IO[str], where: str) -> Iterator[tuple[int, int, int, int]]:
    """trajectories.csv rows as int tuples, the header checked; errors name the file and the line."""
    reader = csv.reader(f, strict=True)
    try:
        header = next(reader, None)
        if header != COLUMNS:
            got = ",".join(header or [])
            raise ExportError(f"{where}:1: header must be {','.join(COLUMNS)}, got {got!r}")
        for row in reader:
            line = reader.line_num
            try:
                if len(row) != 4:
                    raise ValueError
                t, k, x, y = (int(v) for v in row)
            except ValueError:
                raise ExportError(f"{where}:{line}: expected 4 integers tick,robot,x,y, got "
                                  f"{','.join(row)[:60]!r}") from None
            yield t, k, x, y
    except UnicodeDecodeError as e:  # decoded a buffer at a time, so no line to name
        raise ExportError(f"{where}: not UTF-8 text ({e.reason})") from None
    except (csv.Error, OSError) as e:
        raise ExportError(f"{where}:{reader.line_num}: {' '.join(str(e).split())}") from None


def export_run(run_dir: str | Path, out: str | Path | None = None, first_node: int = 1) -> Path:
    """Write a run's ns-2 mobility script.

    Args:
        run_dir: The run's output folder (config.json, trajectories.csv).
        out: The script's path; default ``RUN_DIR/mobility.scen``.
        first_node: ns-2 node number of robot 0 (1: CORE's n1 in shared/core/maze.xml).

    Returns:
        The script's path.

    Raises:
        ExportError: Missing or malformed input, or the script cannot be written.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise ExportError(f"{run}: not a run folder (no such directory)")
    target = Path(out) if out is not None else run / DEFAULT_NAME
    check_target(run, target)
    motion = read_motion(run / "config.json")
    traj = run / "trajectories.csv"
    tmp: Path | None = None
    try:
        # A new file of its own (O_EXCL), never an existing name: a FIFO or device called "<out>.tmp" is
        # neither opened nor renamed.
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        tmp = Path(name)
        os.fchmod(fd, 0o666 & ~_umask())  # what open() would have made, not mkstemp's 0600
        with _open_regular(traj) as f, os.fdopen(fd, "w", encoding="utf-8") as w:
            for line in ns2_lines(motion, read_rows(f, str(traj)), first_node, str(traj), first_line=2):
                w.write(line + "\n")
        check_target(run, target)  # again: the path may have become something else meanwhile
        os.replace(tmp, target)
        tmp = None
    except OSError as e:
        raise ExportError(f"{target}: cannot write: {(e.strerror or str(e)).lower()}") from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    return target


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def check_target(run: Path, target: Path) -> None:
    """Refuse a script path that would replace a run's recorded file or anything but a regular file.

    Raises:
        ExportError: ``target`` is one of the run's files (by identity: any path to them), an existing
            directory, FIFO, device or socket, or not in an existing folder.
    """
    parent = target.parent
    try:
        pst = os.stat(parent)
    except OSError as e:
        why = "a part of it is not a directory" if isinstance(e, NotADirectoryError) else \
            (e.strerror or str(e)).lower()
        raise ExportError(f"{target}: cannot write there: {parent}: {why}") from None
    if not stat.S_ISDIR(pst.st_mode):
        raise ExportError(f"{target}: cannot write there: {parent} is {file_kind(pst.st_mode)}, "
                          f"not a directory")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return
    except OSError as e:
        raise ExportError(f"{target}: cannot write: {(e.strerror or str(e)).lower()}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ExportError(f"{target}: exists and is {file_kind(st.st_mode)}, not a regular file; the export "
                          f"writes only new or regular files")
    for name in RUN_FILES:
        try:
            own = os.stat(run / name)
        except OSError:
            continue
        if (own.st_dev, own.st_ino) == (st.st_dev, st.st_ino):
            raise ExportError(f"{target}: is the run's {name}; the export never writes over a run's recorded "
                              f"files (give --out another file)")


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="Write a run's motion as an ns-2 mobility script (CORE's ns-2 scripted "
                                      "mobility plays it).")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run's output folder (config.json, trajectories.csv)")
    p.add_argument("--out", default=None, metavar="FILE", help=f"the script (default RUN_DIR/{DEFAULT_NAME})")
    p.add_argument("--first-node", type=int_range(0, 2**31 - 1), default=1, metavar="N",
                   help="ns-2 node number of robot 0 (default 1: robot k is CORE node n(k+1), as in "
                        "shared/core/maze.xml; 0 for ns-2's own numbering)")
    args = p.parse_args(argv)
    try:
        path = export_run(args.run_dir, args.out, args.first_node)
    except ExportError as e:
        fail_usage(PROG, str(e))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
