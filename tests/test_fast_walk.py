"""dfs-v3's kept-goal distances (search.GoalField) against the search they stand in for: exact equality with
nearest_unvisited on random maps that grow tick by tick, and whole episodes played with the field and with a
search every tick (every robot-tick's move and message, digested as tests.test_hot_paths.play does)."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.grid import DIRS, EAST, OPPOSITE_BIT, SOUTH, E, N, S
from swarm.grid import W as W_
from swarm.robot.search import GoalField, bfs_flat_reference, nearest_unvisited
from swarm.robot.strategies.dfs_v3 import DFSv3
from tests.test_fast_planners import EPISODES, _episode_id, nearest_reference
from tests.test_golden_large import MIXED
from tests.test_hot_paths import play
from world.maze import load_maze


def _sense(walls: np.ndarray, sensed: np.ndarray, truth: np.ndarray, W: int, H: int, c: int) -> None:
    """KnownMap.sense on flat arrays: the cell's true walls, and the facing walls of its neighbours."""
    walls[c] = truth[c]
    sensed[c] = True
    x, y = c % W, c // W
    for dx, dy, bit in DIRS.values():
        nx, ny = x + dx, y + dy
        if truth[c] & bit and 0 <= nx < W and 0 <= ny < H:
            walls[ny * W + nx] |= OPPOSITE_BIT[bit]


def _truth(rng, maze_like: bool) -> tuple[int, int, np.ndarray]:
    """A consistent wall layout (every wall seen from both sides), a real maze or a random grid."""
    if maze_like:
        w2 = load_maze(str(rng.choice(["2013japan", "japan2016hef"]))).walls
        H, W = w2.shape
        return W, H, w2.ravel().astype(np.uint8)
    W, H = (int(v) for v in rng.integers(2, 16, 2))
    return W, H, random_walls(rng, W, H, 0.2)


def random_walls(rng, W: int, H: int, p: float) -> np.ndarray:
    """A W x H grid's flat walls, consistent from both sides: the border, and each inner side with chance p."""
    walls = np.zeros(W * H, dtype=np.uint8)
    for c in range(W * H):
        x, y = c % W, c // W
        for dx, dy, bit in DIRS.values():
            nx, ny = x + dx, y + dy
            if not (0 <= nx < W and 0 <= ny < H):
                walls[c] |= bit
            elif rng.random() < p:
                walls[c] |= bit
                walls[ny * W + nx] |= OPPOSITE_BIT[bit]
    return walls


@pytest.mark.parametrize("maze_like", [False, True])
def test_a_kept_goal_field_answers_what_the_search_answers_while_the_map_grows(maze_like):
    rng = np.random.default_rng(41 + maze_like)
    answered = fell_back = 0
    for _ in range(120 if not maze_like else 40):
        W, H, truth = _truth(rng, maze_like)
        n = W * H
        walls, sensed = np.zeros(n, dtype=np.uint8), np.zeros(n, dtype=bool)
        for c in np.flatnonzero(rng.random(n) < 0.3 + 0.7 * rng.random()).tolist():
            _sense(walls, sensed, truth, W, H, c)
        src = int(rng.integers(n))
        _sense(walls, sensed, truth, W, H, src)
        reached = [c for c, d in enumerate(bfs_flat_reference(walls.tolist(), sensed.tolist(), W, H, src)[0])
                   if d > 0]
        goal = int(rng.choice(reached)) if reached and rng.random() < 0.9 else int(rng.integers(n))
        visited = [False] * n  # only the goal matters with keep: the field never looks at the rest
        field = GoalField(walls.tobytes(), sensed.tobytes(), W, H, goal, src)
        move = None
        for _tick in range(12):
            # the robot walks the way the field said (or a random step, or a jump), a few cells are
            # sensed, cells next to it get blocked
            r = rng.random()
            if move is not None and r < 0.7:
                dx, dy, _ = DIRS[move]
                src += dy * W + dx
            elif r < 0.9:
                src = max(0, min(n - 1, src + int(rng.choice([-W, 1, W, -1]))))
            else:
                src = int(rng.integers(n))
            if src == goal:
                break
            for c in [src] + rng.integers(0, n, int(rng.integers(0, 6))).tolist():  # its own cell, marks
                _sense(walls, sensed, truth, W, H, c)
            x, y = src % W, src // W
            near = [c for c in (src - W, src + 1, src + W, src - 1, src + 2, src - 2 * W) if 0 <= c < n]
            blocked = [c for c in near if rng.random() < 0.12]
            wb, sb = walls.tobytes(), sensed.tobytes()
            assert field.update(wb, sb)
            want = nearest_unvisited(wb, sb, visited, W, H, src, blocked, keep=goal)
            assert want == nearest_reference(walls.tolist(), sensed.tolist(), visited, W, H, src, blocked, goal)
            if field.dist[src] < 0:  # farther than the field reaches: dfs-v3 builds a new one
                field = GoalField(wb, sb, W, H, goal, src)
            got = field.answer(src, blocked)
            move = None if got is None or got[0] < 0 else got[1]
            if got is None:
                fell_back += 1
            else:
                answered += 1
                if got[0] > 0:
                    assert want == (goal, *got), (x, y)
                else:  # not reached: the search without the goal finds what the search with it finds
                    assert want[0] != goal
                    assert want == nearest_unvisited(wb, sb, visited, W, H, src, blocked)
            # a field built now stores the same distances as the one kept up to date, up to its limit
            fresh = GoalField(wb, sb, W, H, goal, src)
            lim = min(field.limit, fresh.limit)
            assert [d if d <= lim else -1 for d in field.dist] == [d if d <= lim else -1 for d in fresh.dist]
    assert answered > 50 and fell_back > 20  # both ways taken, often


def test_a_field_refuses_a_map_whose_sensed_walls_changed():
    W, H, truth = _truth(np.random.default_rng(3), False)
    n = W * H
    walls, sensed = truth.copy(), np.ones(n, dtype=bool)
    field = GoalField(walls.tobytes(), sensed.tobytes(), W, H, 0, n - 1)
    walls[n // 2] ^= 1  # a false mark corrected: an edge may be gone
    assert not field.update(walls.tobytes(), sensed.tobytes())


def test_a_field_answers_for_blocked_cells_and_detours():
    # 5 x 2, open inside but for a wall between (2, 0) and (2, 1); the goal is (4, 0), the robot at (0, 0)
    W, H = 5, 2
    truth = np.zeros(W * H, dtype=np.uint8)
    for c in range(W * H):
        x, y = c % W, c // W
        truth[c] |= (N if y == 0 else 0) | (S if y == H - 1 else 0) | (W_ if x == 0 else 0) | (E if x == W - 1 else 0)
    truth[2] |= S
    truth[7] |= N
    walls, sensed = truth.tobytes(), bytes([1] * W * H)
    field = GoalField(walls, sensed, W, H, 4, 0)
    visited = [False] * (W * H)
    assert field.answer(0) == (4, EAST)
    assert field.answer(4) is None  # at the goal: nothing to say
    for blocked in ([4], [1], [1, 5], [2], [3, 8], [9, 3], [6]):
        got = field.answer(0, blocked)
        want = nearest_unvisited(walls, sensed, visited, W, H, 0, blocked, keep=4)
        if got[0] < 0:  # not reached: the nearest unvisited cell instead, as the search says
            assert want[0] != 4 and want == nearest_unvisited(walls, sensed, visited, W, H, 0, blocked)
        else:
            assert want == (4, *got)
    assert field.answer(0, [1]) == (6, SOUTH)  # round by the lower row
    assert field.answer(0, [4]) == (-1, 0) and field.answer(0, [1, 5]) == (-1, 0)


@pytest.mark.parametrize("share_intent", [False, True])
@pytest.mark.parametrize("episode", EPISODES, ids=_episode_id)
def test_dfs_v3_plays_the_same_with_and_without_its_goal_fields(episode, share_intent, monkeypatch):
    maze, robots, loss, seed, ticks, params = episode
    settings = dict(maze=maze, strategy="dfs-v3", robots=robots, loss=loss, seed=seed)
    if params == "team":
        settings["team"] = MIXED
    else:
        settings["params"] = {**params, **({"share_intent": "true"} if share_intent else {})}
    fast = play(settings, ticks)
    monkeypatch.setattr(DFSv3, "goal_fields", False)
    monkeypatch.setattr("swarm.robot.strategies.dfs_v3.nearest_unvisited", nearest_reference)
    assert play(settings, ticks) == fast


def test_open_moves_are_the_moves_can_move_allows():
    from swarm.robot.knowledge import ORDER_NESW, ORDER_WNES, KnownMap

    rng = np.random.default_rng(8)
    m = KnownMap(5, 4)
    m.walls[:] = rng.integers(0, 16, (4, 5))
    for x in range(-1, 6):
        for y in range(-1, 5):
            for order in (ORDER_NESW, ORDER_WNES):
                try:
                    want = [(mv, x + DIRS[mv][0], y + DIRS[mv][1]) for mv in order if m.can_move(x, y, mv)]
                except IndexError:  # off the map, next to it: can_move reads past the array, as before
                    with pytest.raises(IndexError):
                        m.open_moves(x, y, order)
                    continue
                assert m.open_moves(x, y, order) == want
