"""Golden tests that pin what the metrics mean: tiny mazes from strings, scripted intents into
world.core.World, and the expected numbers worked out by hand in the comments.

The definitions pinned here (DESIGN section 6, world/core.py):

* coverage = cells visited by any robot / cells reachable from the start cells (unreachable cells never
  count);
* overlap = cells visited by at least two distinct robots / reachable cells (a robot revisiting its own cell
  adds nothing);
* ticks_to_33/66/99 = the first tick with covered * 3 >= reachable, covered * 3 >= 2 * reachable,
  covered * 100 >= 99 * reachable, in integers (so 33 of 100 cells is not a third);
* coverage_at_100/400 (and overlap_at_...) = the state at that tick, or the final state when the episode ended
  before it (it stopped at 99% coverage: nothing would change).
"""

from __future__ import annotations

from swarm.grid import EAST, NORTH, SOUTH, STAY, WEST
from world.core import World
from world.maze import parse_maze
from world.metrics import metrics_row


def corridor(n: int, walls_after: tuple[int, ...] = ()) -> str:
    """A 1 x n maze: one row of n cells, open between neighbours except east of ``walls_after``."""
    inner = "".join(" " + ("|" if x in walls_after else " ") for x in range(n - 1))
    return f"+{'-+' * n}\n|{inner} |\n+{'-+' * n}\n"


def run(world: World, script: list[dict[int, int]]) -> list[dict]:
    """Step the world through the scripted intents; the metrics row after each tick (tick 0 first)."""
    rows = [metrics_row(world, None, {})]
    for intents in script:
        res = world.step(intents)
        rows.append(metrics_row(world, res, {}))
    return rows


def test_thresholds_are_exact_fractions_compared_in_integers():
    # 100 cells in a row, one robot at the west end walking east a cell a tick: at tick t it covered t + 1.
    world = World(parse_maze(corridor(100)), [(0, 0)])
    assert world.reach_count == 100
    rows = run(world, [{0: EAST}] * 99)
    assert [r["covered"] for r in rows[:4]] == [1, 2, 3, 4]
    th = world.summary()
    # 1/3 of 100 is 33.33: 33 cells (tick 32) are not a third, 34 (tick 33) are; 0.33 would say tick 32.
    assert th["ticks_to_33"] == 33
    # 2/3 of 100 is 66.67: 67 cells, tick 66 (0.66 would say tick 65).
    assert th["ticks_to_66"] == 66
    # 99/100: 99 cells, tick 98.
    assert th["ticks_to_99"] == 98
    assert world.complete and rows[98]["coverage"] == 0.99 and rows[97]["coverage"] == 0.98


def test_threshold_met_exactly_at_the_boundary_and_at_tick_zero():
    # 3 cells, one robot at the west end: tick 0 covers 1 of 3 = exactly a third (1 * 3 >= 3): ticks_to_33
    # = 0; tick 1 covers 2 of 3 = exactly two thirds: ticks_to_66 = 1; tick 2 covers 3 (300 >= 297):
    # ticks_to_99 = 2.
    world = World(parse_maze(corridor(3)), [(0, 0)])
    run(world, [{0: EAST}, {0: EAST}])
    s = world.summary()
    assert (s["ticks_to_33"], s["ticks_to_66"], s["ticks_to_99"]) == (0, 1, 2)
    # Never reached: None. 300 cells, 2 moves: 3 of 300 covered.
    long = World(parse_maze(corridor(300)), [(0, 0)])
    run(long, [{0: EAST}, {0: EAST}])
    assert (long.summary()["ticks_to_33"], long.summary()["coverage"]) == (None, 0.01)


def test_coverage_counts_reachable_cells_only():
    # 1 x 4 with a wall east of cell 1: cells 2 and 3 cannot be reached from (0, 0), so reachable = 2.
    world = World(parse_maze(corridor(4, walls_after=(1,))), [(0, 0)])
    assert world.reach_count == 2
    rows = run(world, [{0: EAST}, {0: EAST}])  # the second move hits the wall
    # tick 1: 2 of 2 reachable cells = 100%; tick 2: blocked by the wall, nothing new.
    assert [(r["covered"], r["coverage"], r["blocked_wall"]) for r in rows] == [(1, 0.5, 0), (2, 1.0, 0),
                                                                             (2, 1.0, 1)]
    assert world.summary()["ticks_to_99"] == 1


def test_overlap_counts_cells_seen_by_two_distinct_robots():
    # 1 x 4, robot 0 at cell 0, robot 1 at cell 3. reachable = 4.
    world = World(parse_maze(corridor(4)), [(0, 0), (3, 0)])
    rows = run(world, [
        {0: EAST, 1: WEST},   # t1: 0 -> 1, 1 -> 2. Covered 4 (all), overlap 0.
        {0: EAST, 1: EAST},   # t2: 1 moves back to 3 (its own cell: no overlap), 0 follows into 2, which
                              #     robot 1 visited: 2 distinct visitors -> overlapped 1.
        {0: EAST, 1: STAY},   # t3: 0 wants 3, where 1 stays: 0 is blocked (blocked_robot 1). Nothing changes.
        {0: WEST, 1: WEST},   # t4: 0 -> 1 (its own again), 1 -> 2 (visited by 0 and 1 already: still 1).
        {0: EAST, 1: WEST},   # t5: a swap (0 wants 2, 1 wants 1): both stay, blocked_robot 2.
        {0: NORTH, 1: SOUTH},  # t6: both into the border: blocked_wall 2.
    ])
    got = [(r["tick"], r["covered"], r["overlapped"], r["moved"], r["blocked_wall"], r["blocked_robot"])
           for r in rows]
    assert got == [(0, 2, 0, 0, 0, 0), (1, 4, 0, 2, 0, 0), (2, 4, 1, 2, 0, 0), (3, 4, 1, 0, 0, 1),
                   (4, 4, 1, 2, 0, 0), (5, 4, 1, 0, 0, 2), (6, 4, 1, 0, 2, 0)]
    assert rows[2]["overlap"] == 0.25
    # Robot 1 leaves the run at tick 6: its visits stay counted and its cell no longer blocks. Robot 0 walks
    # 1 -> 2 -> 3; cell 3, seen by robot 1, becomes the second overlapped cell (2 of 4 = 0.5).
    world.fail(1)
    rows = run(world, [{0: EAST}, {0: EAST}])
    assert [(r["covered"], r["overlapped"], r["alive"]) for r in rows] == [(4, 1, 1), (4, 1, 1), (4, 2, 1)]
    assert world.summary()["overlap"] == 0.5 and world.summary()["failed"] == {"1": 6}


def test_a_checkpoint_reached_records_that_tick_and_one_after_the_end_carries_the_final_state():
    # 1 x 3, one robot that stays for 101 ticks and then walks east twice: tick 100 holds coverage 1/3 (the
    # checkpoint records it), the episode ends at tick 103 with 3 of 3; the 400 checkpoint lies after the end
    # and carries that final state.
    world = World(parse_maze(corridor(3)), [(0, 0)])
    run(world, [{0: STAY}] * 101 + [{0: EAST}, {0: EAST}])
    s = world.summary()
    assert s["ticks"] == 103
    assert (s["coverage_at_100"], s["overlap_at_100"]) == (1 / 3, 0.0)
    assert (s["coverage_at_400"], s["overlap_at_400"]) == (1.0, 0.0) == (s["coverage"], s["overlap"])
    assert (s["ticks_to_33"], s["ticks_to_66"], s["ticks_to_99"]) == (0, 102, 103)


def test_an_episode_that_ends_before_tick_100_carries_its_final_state_to_both_checkpoints():
    # 2 x 2 open square, robots at (0, 0) and (1, 1); reachable 4. Tick 1: 0 -> (1, 0), 1 -> (0, 1): all 4
    # covered, no overlap. The episode would stop there (99% coverage).
    square = "+-+-+\n|   |\n+ + +\n|   |\n+-+-+\n"
    world = World(parse_maze(square), [(0, 0), (1, 1)])
    run(world, [{0: EAST, 1: WEST}])
    s = world.summary()
    assert world.complete and s["ticks"] == 1
    assert s["coverage_at_100"] == s["coverage_at_400"] == 1.0
    assert s["overlap_at_100"] == s["overlap_at_400"] == 0
    # Tick 0 covers 2 of 4: a third (2 * 3 = 6 >= 4) but not two thirds (6 >= 8 is false); tick 1 covers all.
    assert (s["ticks_to_33"], s["ticks_to_66"], s["ticks_to_99"]) == (0, 1, 1)


def test_two_thirds_of_four_cells_needs_three():
    # 2 of 4 cells is 50%, below 2/3; 3 of 4 is 75%. One robot on a 1 x 4 row.
    world = World(parse_maze(corridor(4)), [(0, 0)])
    run(world, [{0: EAST}, {0: EAST}, {0: EAST}])
    s = world.summary()
    # covered 1, 2, 3, 4 at ticks 0..3: 1*3 >= 4? no; 2*3 >= 4: tick 1 (33); 3*3 >= 8: tick 2 (66); 4: tick 3.
    assert (s["ticks_to_33"], s["ticks_to_66"], s["ticks_to_99"]) == (1, 2, 3)
