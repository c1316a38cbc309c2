"""The reference optimum: bounds never above the brute-force optimum, plans that replay exactly as the
``reference-v1`` strategy on the simulator, the plan file's errors, and the optimality gap's arithmetic."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest

from experiments.optimum import bounds, planner
from experiments.optimum.graph import CellGraph, cells_needed
from swarm.grid import start_cells
from swarm.sim import main as sim_main
from swarm.sim import simulate
from tests.test_hot_paths import play
from world.core import World
from world.generate import generate_maze
from world.maze import load_maze


def brute_force(g: CellGraph) -> int:
    """The least ticks for the robots to cover K cells, collisions ignored: BFS over (cells, covered set)."""
    K = g.needed
    start = (tuple(g.starts), sum(1 << s for s in set(g.starts)))
    if bin(start[1]).count("1") >= K:
        return 0
    layer, seen, t = {start}, {start}, 0
    while layer:
        t += 1
        nxt = set()
        for cells, mask in layer:
            options = [[c, *g.adj[c]] for c in cells]
            combos = [()]
            for opt in options:
                combos = [(*c, o) for c in combos for o in opt]
            for combo in combos:
                m = mask
                for c in combo:
                    m |= 1 << c
                if bin(m).count("1") >= K:
                    return t
                state = (combo, m)
                if state not in seen:
                    seen.add(state)
                    nxt.add(state)
        layer = nxt
    raise AssertionError("never covered")


SMALL = [(3, 3, seed, loops, robots) for seed in range(6) for loops in (0.0, 0.5) for robots in (1, 2)] + \
        [(4, 4, seed, loops, 1) for seed in range(4) for loops in (0.0, 0.5)] + \
        [(4, 3, seed, 0.0, 2) for seed in range(3)]


@pytest.mark.parametrize("w,h,seed,loops,robots", SMALL)
def test_every_bound_is_at_most_the_brute_force_optimum(w, h, seed, loops, robots):
    maze = generate_maze(w, h, seed=seed, loops=loops)
    g = CellGraph.of(maze, start_cells(w, h, robots))
    opt = brute_force(g)
    lb = bounds.lower_bound(g, lp_solves=3)
    assert lb["flow"] <= opt and lb["best"] <= opt, (lb, opt)
    # a plan replayed under the world's rules is never below the optimum either
    plan = planner.replay(maze, planner.expand(g, planner.tree_partition(g)))
    assert plan.ticks >= opt


def test_the_branch_bound_charges_the_walk_back_out_of_a_dead_end():
    """A perfect maze from one corner: dead ends the simple bounds ignore; the brute force agrees it costs."""
    maze = generate_maze(4, 4, seed=1)
    g = CellGraph.of(maze, start_cells(4, 4, 1))
    lb = bounds.lower_bound(g)
    assert lb["branch"] > max(lb["workload"], lb["distance"])
    assert lb["branch"] <= brute_force(g)


def test_cells_needed_is_the_worlds_rule():
    for r in range(1, 300):
        k = cells_needed(r)
        assert k * 100 >= 99 * r and (k - 1) * 100 < 99 * r


def write_plan(tmp_path: Path, name: str, robots: int = 4) -> tuple[Path, dict]:
    """A plan of the seed routes (no solver needed), as experiments.reference writes it."""
    maze = load_maze(name)
    g = CellGraph.of(maze, start_cells(maze.width, maze.height, robots))
    plan = planner.replay(maze, planner.expand(g, planner.tree_partition(g)))
    entry = {"lower_bound": bounds.lower_bound(g)["best"], "ticks": plan.ticks,
             "paths": [[list(c) for c in p] for p in plan.paths]}
    path = tmp_path / "plans.json"
    path.write_text(json.dumps({name: entry}))
    return path, entry


@pytest.mark.parametrize("name", ["2013japan", "2011minos"])  # minos: robot 0 is walled in
def test_the_plan_replays_exactly_as_the_reference_strategy(tmp_path, name):
    path, entry = write_plan(tmp_path, name)
    res = simulate(name, "reference", params={"plan": str(path), "maze": name}, max_ticks=5000)
    assert res.summary["ticks_to_99"] == entry["ticks"]
    got: dict[int, list] = {}
    for t, k, x, y in res.trajectories:
        got.setdefault(k, []).append([x, y])
    assert [got[k] for k in range(4)] == entry["paths"]
    assert sum(r["blocked_robot"] for r in res.rows) == 0


def test_a_refused_move_is_retried(tmp_path):
    """Two robots planned into one cell at one tick: the loser retries next tick and still arrives."""
    maze = generate_maze(3, 1, seed=0)  # a corridor
    path = tmp_path / "plans.json"
    path.write_text(json.dumps({"c": {"lower_bound": 0, "ticks": 0,
                                      "paths": [[[0, 0], [1, 0]], [[2, 0], [1, 0], [0, 0]]]}}))
    world = World(maze, [(0, 0), (2, 0)])
    assert world.reach_count == 3
    res = simulate(maze, "reference", robots=2, starts=[(0, 0), (2, 0)], params={"plan": str(path)},
                   max_ticks=10, stop_on_coverage=False)
    cells = {(t, k): (x, y) for t, k, x, y in res.trajectories}
    assert cells[(1, 0)] == (1, 0) and cells[(1, 1)] == (2, 0)  # robot 0 (lower id) won the cell
    assert res.rows[1]["blocked_robot"] == 1


@pytest.mark.parametrize("content,needle", [
    ("not json", "not JSON"),
    ("[1]", "maze name -> plan"),
    ('{"m": {"ticks": 1}}', "needs lower_bound"),
    ('{"m": {"lower_bound": 1, "ticks": 1, "paths": [[[0, 0], [5, 5]]]}}', "jumps"),
])
def test_a_bad_plan_file_is_one_line_and_exit_2(tmp_path, capsys, content, needle):
    path = tmp_path / "plans.json"
    path.write_text(content)
    with pytest.raises(SystemExit) as e:
        sim_main(["--maze", "2013japan", "--strategy", "reference", "--param", f"plan={path}"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("python -m swarm.sim: error:") and needle in err[-1]


def test_a_directory_as_plan_file_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        sim_main(["--maze", "2013japan", "--strategy", "reference", "--param", f"plan={tmp_path}"])
    assert e.value.code == 2
    assert "not a regular file" in capsys.readouterr().err


#: reference-v1's golden digest (tests/test_golden.py exempts it: it needs a plan file, made here by the
#: solver-free seed plan, deterministic), 150 ticks as there. The plan's path travels in every robot's setup
#: (and so in the digest): it is a fixed folder under the system's temporary directory.
GOLDEN = {("2013japan", 0.0, 1, 4): "fed8dd4fa701b863"}


@pytest.mark.parametrize("case", sorted(GOLDEN))
def test_reference_keeps_its_recorded_bits(case):
    name, loss, seed, robots = case
    folder = Path(tempfile.gettempdir()) / "mazeswarm-test-reference-golden"
    folder.mkdir(exist_ok=True)
    path, _ = write_plan(folder, name, robots)
    settings = dict(maze=name, strategy="reference-v1", robots=robots, loss=loss, seed=seed,
                    params={"plan": str(path), "maze": name})
    assert play(settings, 150) == GOLDEN[case]


def test_the_gap_command_writes_its_table_and_figure(tmp_path, capsys):
    from experiments.gap import main as gap_main

    path, entry = write_plan(tmp_path, "2013japan")
    out = tmp_path / "gap"
    assert gap_main(["--plans", str(path), "--strategies", "dfs", "--losses", "0", "--seeds", "1",
                     "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| dfs | 0 |" in text and (out / "gap.png").stat().st_size > 0
    (line,) = [json.loads(s) for s in (out / "episodes.jsonl").read_text().splitlines()]
    ticks = simulate("2013japan", "dfs", seed=1).summary["ticks_to_99"]
    assert line["ticks_to_99"] == ticks
    assert f"{ticks / entry['ticks']:.2f}" in (out / "gap.md").read_text()


@pytest.mark.parametrize("content", ["{", '{"m": {"ticks": "x"}}'])
def test_the_gap_command_refuses_a_bad_plans_file_in_one_line(tmp_path, capsys, content):
    from experiments.gap import main as gap_main

    path = tmp_path / "plans.json"
    path.write_text(content)
    with pytest.raises(SystemExit) as e:
        gap_main(["--plans", str(path), "--out", str(tmp_path / "o")])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("python -m experiments.gap: error:")


def test_the_reference_command_refuses_an_unknown_maze(tmp_path, capsys):
    from experiments.reference import main as ref_main

    with pytest.raises(SystemExit) as e:
        ref_main(["--mazes", "no-such-maze", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert "error:" in capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.e2e
def test_the_plan_replays_exactly_on_the_multi_process_runtime(tmp_path):
    """swarm.run (world, netem and robot processes over Zenoh) reaches 99% at the plan's ticks, cell by cell."""
    from tests.conftest import read_csv, run_swarm

    path, entry = write_plan(tmp_path, "2011minos")
    summary = run_swarm(tmp_path / "run", maze="2011minos", strategy="reference",
                        params={"plan": str(path), "maze": "2011minos"}, record=False)
    assert summary["ticks_to_99"] == entry["ticks"]
    rows = read_csv(tmp_path / "run" / "trajectories.csv")
    got: dict[int, list] = {}
    for r in rows:
        got.setdefault(int(r["robot"]), []).append([int(r["x"]), int(r["y"])])
    assert [got[k] for k in range(4)] == entry["paths"]


def test_a_strategys_episode_is_a_candidate_plan_that_replays_exactly():
    """What frontier did at loss 0 is achievable: replayed as a plan it completes at the same tick."""
    maze = load_maze("2015apec")
    res = simulate(maze, "frontier", seed=1)
    plan = planner.replay(maze, planner.from_trajectories(res.trajectories, 4))
    assert plan.ticks == res.summary["ticks_to_99"]
