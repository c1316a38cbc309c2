"""The world's tick, rewritten for large teams, decides exactly what rule 2's passes decide (world.core): the
same cells, the same counts, on crowds where blocked movers form long chains, swaps, walls, speed periods and
failed robots; and the team's visits are counted as the loop over robots counted them."""

from __future__ import annotations

import numpy as np
import pytest

import world.core as core
from world.core import World, arbitrate
from world.generate import generate_maze

MAZE = generate_maze(16, seed=2, loops=0.3)


def _crowd(rng, n: int, H: int, W: int, packed: bool) -> np.ndarray:
    """n distinct cells: packed into a block (long chains of blocked movers) or anywhere."""
    if packed:
        side = int(np.ceil(np.sqrt(n)))
        x0, y0 = int(rng.integers(0, W - side + 1)), int(rng.integers(0, H - side + 1))
        cells = [(x0 + i % side, y0 + i // side) for i in range(side * side)]
        pick = rng.permutation(len(cells))[:n]
        return np.array([cells[i] for i in pick], dtype=np.int64)
    flat = rng.permutation(H * W)[:n]
    return np.stack([flat % W, flat // W], axis=1).astype(np.int64)


def test_the_chains_decide_what_the_passes_decide(monkeypatch):
    chained = 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        walls = MAZE.walls if seed % 2 else np.zeros_like(MAZE.walls)  # no walls: movers meet the crowd
        H, W = walls.shape
        n = int(rng.integers(2, 200))
        pos = _crowd(rng, n, H, W, packed=seed % 3 != 0)
        alive = rng.random(n) < (1.0 if seed % 4 else 0.8)
        bias = int(rng.integers(1, 5))  # most robots push the same way: long chains behind blocked ones
        intents = {k: (bias if rng.random() < 0.7 else int(rng.integers(0, 5))) for k in range(n)
                   if rng.random() < 0.95}
        periods = [int(v) for v in rng.integers(1, 3, n)] if seed % 5 == 0 else None
        t = int(rng.integers(0, 4))
        new_pos, new_res = arbitrate(walls, pos, alive, intents, periods, t)
        with monkeypatch.context() as m:
            m.setattr(core, "_resolve", core._resolve_by_passes)
            old_pos, old_res = arbitrate(walls, pos, alive, intents, periods, t)
        assert np.array_equal(new_pos, old_pos) and new_res == old_res, seed
        chained += old_res.blocked_robot > 1
    assert chained > 20  # most cases had movers blocked behind others


def test_a_chain_of_many_blocked_movers_needs_many_passes_and_is_resolved_alike(monkeypatch):
    """A line of robots heading east into a wall: each pass of the old loop freed one more robot."""
    walls = np.zeros((4, 40), dtype=np.uint8)
    walls[:, -1] |= 2  # east border wall
    pos = np.array([(x, 1) for x in range(39, 9, -1)], dtype=np.int64)
    alive = np.ones(len(pos), dtype=bool)
    intents = {k: 2 for k in range(len(pos))}  # EAST
    new = arbitrate(walls, pos, alive, intents)
    monkeypatch.setattr(core, "_resolve", core._resolve_by_passes)
    old = arbitrate(walls, pos, alive, intents)
    assert np.array_equal(new[0], old[0]) and new[1] == old[1]
    assert old[1].moved == 0 and old[1].blocked_wall == 1 and old[1].blocked_robot == len(pos) - 1


def _visits_by_loop(world: World, state: dict) -> None:
    """The team's visits counted one robot at a time (the loop the world used before)."""
    for k in np.flatnonzero(world.alive).tolist():
        x, y = world.positions[k].tolist()
        if not state["visited"][k, y, x]:
            state["visited"][k, y, x] = True
            state["visitors"][y, x] += 1
            if state["visitors"][y, x] == 1:
                state["covered"] += 1
            elif state["visitors"][y, x] == 2:
                state["overlapped"] += 1


@pytest.mark.parametrize("shared", [False, True])
def test_visits_are_counted_as_the_loop_counted_them(shared):
    rng = np.random.default_rng(5)
    n = 24
    starts = [(int(x), int(y)) for x, y in _crowd(rng, n, 16, 16, packed=True)]
    if shared:  # coinciding starts: several first visitors of one cell in one tick
        starts[1] = starts[2] = starts[0]
    world = World(MAZE, starts)
    H, W = MAZE.walls.shape
    state = {"visited": np.zeros((n, H, W), dtype=bool), "visitors": np.zeros((H, W), dtype=np.int64),
             "covered": 0, "overlapped": 0}
    _visits_by_loop(world, state)
    for t in range(60):
        if t == 20:
            world.fail(3)
        world.step({k: int(rng.integers(0, 5)) for k in range(n)})
        _visits_by_loop(world, state)
        assert (world.covered, world.overlapped) == (state["covered"], state["overlapped"])
        assert np.array_equal(world.visited, state["visited"])
        assert np.array_equal(world._visitors, state["visitors"])
    assert world.overlapped > 0
