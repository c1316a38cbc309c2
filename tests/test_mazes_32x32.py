"""The shipped 32x32 mazes (world/mazes/32x32/): they load by name, are 32x32 with a closed border, and are
the shared data set's files byte for byte."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from swarm.team import components
from world.maze import MAZES_32X32, E, N, S, W, load_maze, reachable, shipped_mazes, start_cells

SHIPPED = Path(__file__).resolve().parents[1] / "world" / "mazes" / "32x32"
# Cells reachable from the start corner (0, 31), written down in world/mazes/README.md.
REACHABLE = {"japan2013hef": 895, "japan2016hef": 968, "japan2019hef": 867, "japan2024hef": 909}


def _shared_halfsize() -> Path:
    env = os.environ.get("MAZESWARM_SHARED_MAZES")
    from tests.conftest import SHARED

    return (Path(env) if env else SHARED / "mazes") / "mazefiles" / "halfsize"


def test_the_constant_names_the_folder_and_stays_out_of_the_16x16_listing():
    assert list(MAZES_32X32) == sorted(p.stem for p in SHIPPED.glob("*.txt"))
    assert not set(MAZES_32X32) & set(shipped_mazes())


@pytest.mark.parametrize("name", MAZES_32X32)
def test_a_32x32_maze_loads_by_name_with_a_closed_border(name):
    maze = load_maze(name)
    assert (maze.width, maze.height) == (32, 32)
    assert maze.name == name and maze.source == f"package:world/mazes/32x32/{name}.txt"
    w = maze.walls
    assert np.all(w[0, :] & N) and np.all(w[-1, :] & S) and np.all(w[:, 0] & W) and np.all(w[:, -1] & E)
    # The border closed by the file itself, not only by the reader: the reader closes gaps silently.
    text = (SHIPPED / f"{name}.txt").read_text().splitlines()
    assert set(text[0]) == {"o", "-"} and set(text[64]) == {"o", "-"}
    assert all(line[0] == "|" and line.rstrip()[-1] == "|" for line in text[1:64:2])


@pytest.mark.parametrize("name", MAZES_32X32)
def test_every_corner_reaches_the_same_region(name):
    maze = load_maze(name)
    from_start = reachable(maze, [(0, 31)])
    assert int(from_start.sum()) == REACHABLE[name]
    assert np.array_equal(reachable(maze, start_cells(maze, 4)), from_start)
    label = components(maze.walls)
    assert len({int(label[y, x]) for x, y in start_cells(maze, 4)}) == 1


@pytest.mark.parametrize("name", MAZES_32X32)
def test_a_32x32_maze_is_the_shared_file_byte_for_byte(name):
    shared = _shared_halfsize() / f"{name}.txt"
    if not shared.is_file():
        pytest.skip(f"shared data set not found at {shared.parent} (set MAZESWARM_SHARED_MAZES)")
    assert (SHIPPED / f"{name}.txt").read_bytes() == shared.read_bytes()
