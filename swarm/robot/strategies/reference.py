"""``reference-v1``: replays an offline plan (python -m experiments.reference), the optimum's upper bracket.

The plan knows the true maze: it is not an exploration strategy but the proof that its ticks are achievable
under the world's rules. ``--param plan=FILE`` names a plans.json (``{MAZE: {"lower_bound": int, "ticks": int,
"paths": [[[x, y], ...], ...]}}``, one path per robot, one cell per tick from its start) and ``--param
maze=NAME`` the entry to replay (may be left out when the file holds one maze). Robot k walks ``paths[k]``:
each tick it moves towards its next cell (a repeated cell is a planned wait); a move the world refused (another
robot held or won the cell) is retried the next tick; after its last cell it stays. It sends nothing.

The file is read with the project's bounded regular-file reader (swarm.paths.read_bounded) and checked when the
run's configuration is resolved: a missing, oversized or malformed file is one line and exit status 2. A plan
for another team (robot count, grid size, start cells) is refused when the robot starts.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarm.grid import EAST, NORTH, SOUTH, STAY, WEST
from swarm.paths import PathError, read_bounded
from swarm.robot.strategy import Outgoing, Param, Strategy, StrategyError

MAX_BYTES = 16 << 20
_MOVE = {(0, -1): NORTH, (1, 0): EAST, (0, 1): SOUTH, (-1, 0): WEST, (0, 0): STAY}
_CACHE: dict[tuple[str, int, int], dict[str, Any]] = {}


def read_plans(path: str) -> dict[str, Any]:
    """The checked plans.json at ``path``: maze name -> {"lower_bound", "ticks", "paths"}.

    Raises:
        StrategyError: Unreadable, not JSON, or not of the plans.json form (one line).
    """
    file = Path(path)
    try:
        st = file.stat()
        key = (str(file.resolve()), st.st_mtime_ns, st.st_size)
    except OSError as e:
        raise StrategyError(f"plan file {path}: {e.strerror or e}") from None
    if key in _CACHE:
        return _CACHE[key]
    try:
        doc = json.loads(read_bounded(path, MAX_BYTES))
    except PathError as e:
        raise StrategyError(f"plan file {e}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise StrategyError(f"plan file {path} is not JSON: {e}") from None
    if not isinstance(doc, dict) or not doc:
        raise StrategyError(f"plan file {path} is not an object of maze name -> plan")
    for name, entry in doc.items():
        where = f"plan file {path}, maze {name!r}"
        if not isinstance(entry, dict) or not {"lower_bound", "ticks", "paths"} <= set(entry):
            raise StrategyError(f"{where}: needs lower_bound, ticks and paths")
        if any(type(entry[k]) is not int or entry[k] < 0 for k in ("lower_bound", "ticks")):
            raise StrategyError(f"{where}: lower_bound and ticks must be integers >= 0")
        paths = entry["paths"]
        if not isinstance(paths, list) or not paths:
            raise StrategyError(f"{where}: paths must be a non-empty list of paths")
        for k, p in enumerate(paths):
            if not isinstance(p, list) or not p or not all(
                    isinstance(c, list) and len(c) == 2 and all(type(v) is int and v >= 0 for v in c) for c in p):
                raise StrategyError(f"{where}: path {k} is not a non-empty list of [x, y] cells")
            for a, b in zip(p, p[1:]):
                if (b[0] - a[0], b[1] - a[1]) not in _MOVE:
                    raise StrategyError(f"{where}: path {k} jumps from {a} to {b}")
    _CACHE[key] = doc
    return doc


def _check_plan(value: str) -> str:
    if not value.strip():
        raise StrategyError("empty plan file name")
    read_plans(value)
    return str(Path(value).resolve())


class Reference(Strategy):
    id = "reference-v1"
    PARAMS = {
        "plan": Param(str, "", "a plans.json of python -m experiments.reference (required)", check=_check_plan),
        "maze": Param(str, "", "the plan file's entry to replay (the run's maze); empty: the file's only one"),
    }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not self.params["plan"]:
            raise StrategyError("reference-v1 needs --param plan=FILE (python -m experiments.reference)")
        doc = read_plans(self.params["plan"])
        name = self.params["maze"]
        if not name:
            if len(doc) != 1:
                raise StrategyError(f"plan file {self.params['plan']} holds {len(doc)} mazes: give "
                                    f"--param maze=NAME")
            name = next(iter(doc))
        if name not in doc:
            raise StrategyError(f"plan file {self.params['plan']} has no plan for maze {name!r}")
        paths = doc[name]["paths"]
        if len(paths) != self.n_robots:
            raise StrategyError(f"the plan for {name!r} is for {len(paths)} robots, the run has {self.n_robots}")
        self.path = [tuple(c) for c in paths[self.robot_id]]
        if any(x >= self.map.width or y >= self.map.height for x, y in self.path):
            raise StrategyError(f"the plan for {name!r} leaves the {self.map.width}x{self.map.height} grid")
        self._at = 0  # index of the path cell the robot stands in
        self._next: int | None = None  # the index it headed for last tick

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        here = (x, y)
        if t == 0 and here != self.path[0]:
            raise StrategyError(f"robot {self.robot_id} starts in {here}, its plan in {self.path[0]}")
        if self._next is not None and here == self.path[self._next]:
            self._at = self._next
        if self._at + 1 >= len(self.path):
            self._next = None
            return STAY, []
        self._next = self._at + 1
        nx, ny = self.path[self._next]
        return _MOVE[(nx - x, ny - y)], []
