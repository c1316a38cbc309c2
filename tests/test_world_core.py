"""World's pure logic: move arbitration (walls, one robot per cell, no swaps, the tie rule) and metrics."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.grid import move_target
from world.core import World, arbitrate, corridor_view
from world.maze import EAST, NORTH, SOUTH, STAY, WEST, E, N, S, W, load_maze, parse_maze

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


# --- speed periods (heterogeneous teams, swarm.team) --------------------------------------------------------


def test_a_slow_robot_moves_only_on_its_ticks_and_its_intent_elsewhere_counts_as_blocked_speed():
    p = pos((0, 1))
    new, res = arbitrate(walls(), p, ALIVE[:1], {0: EAST}, periods=(2,), t=1)
    assert new.tolist() == [[0, 1]] and (res.moved, res.blocked_speed, res.blocked_wall) == (0, 1, 0)
    new, res = arbitrate(walls(), p, ALIVE[:1], {0: EAST}, periods=(2,), t=2)
    assert new.tolist() == [[1, 1]] and (res.moved, res.blocked_speed) == (1, 0)
    new, res = arbitrate(walls(), p, ALIVE[:1], {0: EAST}, periods=(3,), t=0)  # 0 % k == 0: everyone's tick
    assert new.tolist() == [[1, 1]]


def test_staying_and_dead_robots_are_not_counted_as_blocked_by_speed():
    alive = np.array([True, True, False])
    _, res = arbitrate(walls(), pos((0, 0), (2, 2), (1, 1)), alive, {0: STAY, 2: EAST}, periods=(2,) * 3, t=1)
    assert (res.moved, res.blocked_speed, res.blocked_wall, res.blocked_robot) == (0, 0, 0, 0)


def test_a_robot_held_by_its_speed_keeps_its_cell_against_a_faster_one():
    # Robot 1 (period 2) wants to leave (1, 0) at tick 1 but may not; robot 0, following it, is refused.
    new, res = arbitrate(walls(), pos((0, 0), (1, 0)), ALIVE[:2], {0: EAST, 1: EAST}, periods=(1, 2), t=1)
    assert new.tolist() == [[0, 0], [1, 0]] and (res.blocked_speed, res.blocked_robot) == (1, 1)
    new, res = arbitrate(walls(), pos((0, 0), (1, 0)), ALIVE[:2], {0: EAST, 1: EAST}, periods=(1, 2), t=2)
    assert new.tolist() == [[1, 0], [2, 0]] and res.moved == 2


def test_a_refused_move_spends_the_slow_robots_turn():
    world = World(_maze(OPEN_3x3), [(0, 0)], periods=(2,))
    trace = []
    for move in (NORTH, EAST, EAST, EAST, SOUTH):  # tick 0: into the border; 1: not its tick; 2: moves ...
        res = world.step({0: move})
        trace.append((world.live_cells()[0], res.blocked_wall, res.blocked_speed))
    assert trace == [((0, 0), 1, 0), ((0, 0), 0, 1), ((1, 0), 0, 0), ((1, 0), 0, 1), ((1, 1), 0, 0)]


def test_periods_of_one_decide_exactly_what_no_periods_decide():
    rng = np.random.default_rng(7)
    w = load_maze("2013japan").walls
    for t in range(300):
        cells = rng.choice(256, size=8, replace=False)
        p = np.stack([cells % 16, cells // 16], axis=1)
        alive = rng.random(8) < 0.9
        intents = {k: int(rng.integers(5)) for k in range(8)}
        a, ra = arbitrate(w, p, alive, intents)
        b, rb = arbitrate(w, p, alive, intents, periods=(1,) * 8, t=t)
        assert a.tolist() == b.tolist() and ra == rb


def test_a_mixed_team_never_moves_a_robot_off_its_ticks():
    rng = np.random.default_rng(3)
    w = load_maze("2013japan").walls
    periods = (1, 2, 3, 5)
    p = pos((0, 0), (15, 0), (0, 15), (15, 15))
    for t in range(400):
        intents = {k: int(rng.integers(5)) for k in range(4)}
        new, res = arbitrate(w, p, ALIVE, intents, periods=periods, t=t)
        for k in range(4):
            if t % periods[k]:
                assert new[k].tolist() == p[k].tolist()
        assert res.blocked_speed == sum(1 for k in range(4) if t % periods[k] and intents[k] != STAY)
        p = new


def test_world_refuses_periods_that_do_not_fit_the_team():
    with pytest.raises(ValueError, match="periods"):
        World(_maze(OPEN_3x3), [(0, 0), (1, 1)], periods=(1,))
    with pytest.raises(ValueError, match="periods"):
        World(_maze(OPEN_3x3), [(0, 0)], periods=(0,))


# --- corridor sensing --------------------------------------------------------------------------------------

# Five cells in a row, a wall between (2, 0) and (3, 0).
ROW_5 = "+-+-+-+-+-+\n|     |   |\n+-+-+-+-+-+\n"


def _maze(text):
    return parse_maze(text)


def test_corridor_view_of_the_centre_of_an_open_room():
    # Own cell first, then N, E, S, W; depth 1 sees the four neighbours and their walls (border bits only).
    assert corridor_view(walls(), 1, 1, 1) == ((1, 1, 0), (1, 0, N), (2, 1, E), (1, 2, S), (0, 1, W))
    # Depth 5 in a 3x3 room: the border ends every line after one cell.
    assert corridor_view(walls(), 1, 1, 5) == corridor_view(walls(), 1, 1, 1)


def test_corridor_view_stops_at_the_first_wall_and_at_the_depth():
    w = walls(ROW_5)
    assert corridor_view(w, 0, 0, 10) == ((0, 0, N | S | W), (1, 0, N | S), (2, 0, N | E | S))
    assert corridor_view(w, 0, 0, 1) == ((0, 0, N | S | W), (1, 0, N | S))
    # From (3, 0) the wall is west of the robot's own cell: nothing to the west, (4, 0) to the east.
    assert corridor_view(w, 3, 0, 10) == ((3, 0, N | S | W), (4, 0, N | E | S))
    # Lists index like the array (what World passes).
    assert corridor_view(w.tolist(), 1, 0, 2) == corridor_view(w, 1, 0, 2)


def test_depth_zero_is_the_cell_rule():
    world = World(load_maze("2013japan"), [(0, 0), (15, 15)])
    for k in range(2):
        x, y, cell = world.observation(k)
        assert world.sense(k) == ((x, y, cell),) == corridor_view(world.maze.walls, x, y, 0)


def test_corridor_view_agrees_with_walking_the_maze_cell_by_cell():
    maze = load_maze("2012japan-ef")
    for depth in (1, 3, 15):
        for y in range(16):
            for x in range(16):
                expected = [(x, y, int(maze.walls[y, x]))]
                for move in (NORTH, EAST, SOUTH, WEST):
                    cx, cy = x, y
                    for _ in range(depth):
                        if not maze.is_open(cx, cy, move):
                            break
                        cx, cy = move_target(cx, cy, move)
                        expected.append((cx, cy, int(maze.walls[cy, cx])))
                view = corridor_view(maze.walls, x, y, depth)
                assert view == tuple(expected)
                assert len(set(view)) == len(view) <= 1 + 4 * depth


def test_world_sense_follows_the_robot():
    world = World(_maze(ROW_5), [(0, 0)])
    world.step({0: EAST})
    assert world.sense(0, 2) == ((1, 0, N | S), (2, 0, N | E | S), (0, 0, N | S | W))


def test_world_sense_reuses_views_that_are_the_pure_functions():
    maze = load_maze("japan2019hef")
    rng = np.random.default_rng(5)
    world = World(maze, [(0, 31), (31, 0)])
    for _ in range(300):
        world.step({0: int(rng.integers(5)), 1: int(rng.integers(5))})
        for k in range(2):
            x, y = world.live_cells()[k]
            for depth in (0, 2, 64):
                assert world.sense(k, depth) == corridor_view(maze.walls, x, y, depth)
