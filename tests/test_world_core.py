"""World's pure logic: move arbitration (walls, one robot per cell, no swaps, the tie rule) and metrics."""

from __future__ import annotations

import numpy as np
import pytest

from world.core import World, arbitrate
from world.maze import EAST, NORTH, SOUTH, STAY, WEST, load_maze, parse_maze

OPEN_3x3 = "+-+-+-+\n|     |\n+ + + +\n|     |\n+ + + +\n|     |\n+-+-+-+\n"
ALIVE = np.ones(4, dtype=bool)


def walls(text: str = OPEN_3x3) -> np.ndarray:
    return parse_maze(text).walls


def pos(*cells):
    return np.array(cells, dtype=np.int64)


def test_walls_and_the_border_block():
    w = walls("+-+-+\n| | |\n+-+-+\n")  # two cells with a wall between them
    new, res = arbitrate(w, pos((0, 0)), ALIVE[:1], {0: EAST})
    assert new.tolist() == [[0, 0]] and res.blocked_wall == 1
    new, res = arbitrate(w, pos((0, 0)), ALIVE[:1], {0: NORTH})
    assert new.tolist() == [[0, 0]] and res.blocked_wall == 1


def test_two_robots_never_share_a_cell_and_the_lowest_id_wins():
    new, res = arbitrate(walls(), pos((0, 1), (2, 1)), ALIVE[:2], {0: EAST, 1: WEST})
    assert new.tolist() == [[1, 1], [2, 1]] and res.blocked_robot == 1
    new, _ = arbitrate(walls(), pos((2, 1), (0, 1)), ALIVE[:2], {0: WEST, 1: EAST})
    assert new.tolist() == [[1, 1], [0, 1]]  # robot 0 wins from either side


def test_a_robot_staying_in_its_cell_keeps_it_and_the_mover_stays():
    new, res = arbitrate(walls(), pos((0, 0), (1, 0)), ALIVE[:2], {0: EAST, 1: STAY})
    assert new.tolist() == [[0, 0], [1, 0]] and res.blocked_robot == 1


def test_swaps_are_refused():
    new, res = arbitrate(walls(), pos((0, 0), (1, 0)), ALIVE[:2], {0: EAST, 1: WEST})
    assert new.tolist() == [[0, 0], [1, 0]] and res.blocked_robot == 2


def test_following_a_robot_that_moves_away_is_allowed():
    new, res = arbitrate(walls(), pos((0, 0), (1, 0)), ALIVE[:2], {0: EAST, 1: EAST})
    assert new.tolist() == [[1, 0], [2, 0]] and res.moved == 2


def test_a_refusal_cascades_down_a_chain():
    # 2 wants (2,0) where 3 stays; 1 follows 2, 0 follows 1: all three stay.
    new, res = arbitrate(walls(), pos((0, 1), (1, 1), (2, 1), (2, 0)), ALIVE, {0: EAST, 1: EAST, 2: NORTH, 3: STAY})
    assert new.tolist() == [[0, 1], [1, 1], [2, 1], [2, 0]] and res.blocked_robot == 3


def test_a_rotation_of_four_moves_everyone():
    cells = pos((0, 0), (1, 0), (1, 1), (0, 1))
    new, res = arbitrate(walls(), cells, ALIVE, {0: EAST, 1: SOUTH, 2: WEST, 3: NORTH})
    assert new.tolist() == [[1, 0], [1, 1], [0, 1], [0, 0]] and res.moved == 4


def test_dead_robots_neither_move_nor_block():
    alive = np.array([True, False])
    new, res = arbitrate(walls(), pos((0, 0), (1, 0)), alive, {0: EAST, 1: WEST})
    assert new.tolist() == [[1, 0], [1, 0]] and res.moved == 1


def test_arbitration_is_order_independent():
    rng = np.random.default_rng(0)
    w = load_maze("2013japan").walls
    for _ in range(200):
        cells = rng.choice(256, size=8, replace=False)
        p = np.stack([cells % 16, cells // 16], axis=1)
        intents = {k: int(rng.integers(5)) for k in range(8)}
        a, _ = arbitrate(w, p, np.ones(8, bool), intents)
        b, _ = arbitrate(w, p, np.ones(8, bool), dict(reversed(list(intents.items()))))
        assert a.tolist() == b.tolist()
        assert len({tuple(c) for c in a.tolist()}) == 8  # never two in a cell


def test_metrics_coverage_overlap_and_thresholds():
    maze = load_maze("2011minos")
    world = World(maze, [(0, 0), (15, 0), (0, 15), (15, 15)])
    assert world.reach_count == 242 and world.covered == 4 and world.coverage == pytest.approx(4 / 242)
    assert world.summary()["ticks_to_33"] is None
    world.fail(3)
    assert world.summary()["failed"] == {"3": 0}
    assert world.live_cells() == {0: (0, 0), 1: (15, 0), 2: (0, 15)}
