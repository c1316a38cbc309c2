"""The flow bound with the first-entry rule (experiments.optimum.bounds.flow_bound): the LP and its Lagrangian
never above the brute-force optimum on small generated mazes, the Lagrangian never below the LP it relaxes
(weak duality), the first-entry LP never looser than the plain one and strictly tighter where a robot must
walk back out of a dead end, and the time limit respected by proving nothing more."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.optimum import bounds
from experiments.optimum.graph import CellGraph
from swarm.grid import start_cells
from tests.test_gap_bounds import open_maze
from tests.test_reference import brute_force
from world.generate import generate_maze

CASES = [(w, h, seed, loops, robots) for w, h in ((3, 3), (4, 3)) for seed in range(5)
         for loops in (0.0, 0.4) for robots in (1, 2)] + [(4, 4, seed, 0.0, 1) for seed in range(3)]


def graph(w, h, seed, loops, robots) -> CellGraph:
    return CellGraph.of(generate_maze(w, h, seed=seed, loops=loops), start_cells(w, h, robots))


@pytest.mark.parametrize("w,h,seed,loops,robots", CASES)
def test_the_flow_bounds_are_at_most_the_brute_force_optimum(w, h, seed, loops, robots):
    g = graph(w, h, seed, loops, robots)
    opt = brute_force(g)
    lp = bounds.flow_bound(g, 0, max_solves=30, method="lp")
    lag = bounds.flow_bound(g, 0, max_solves=30, method="lagrangian", iterations=80)
    plain = bounds.flow_bound(g, 0, max_solves=30, method="lp", first_entry=False)
    assert lag <= opt and lp <= opt, (lag, lp, opt)
    assert plain <= lp  # the first-entry relaxation's feasible set is a subset of the plain one's


@pytest.mark.parametrize("w,h,seed,loops,robots", CASES[::4])
def test_the_lagrangian_is_never_below_the_lp_it_relaxes(w, h, seed, loops, robots):
    g = graph(w, h, seed, loops, robots)
    T = max(1, bounds.lower_bound(g)["best"] - 1)
    lp = bounds.lp_coverage(g, T)
    for lam in (np.full(g.n, 1.0), np.zeros(g.n), np.random.default_rng(seed).random(g.n)):
        val, _ = bounds.lagrangian_coverage(g, T, iterations=1, lam=lam)
        assert val >= lp - 1e-6
    val, _ = bounds.lagrangian_coverage(g, T, iterations=200)
    assert lp - 1e-6 <= val <= lp + 0.5  # the search gets close to the LP's value on these small mazes


def t_maze():
    """A corridor (0,0)..(4,0) with a dead-end branch (2,1)..(2,3) south of its middle; the robot starts at
    (0,0). Covering everything means walking into one of the two dead ends beyond the junction and back."""
    corridor = [((x, 0), (x + 1, 0)) for x in range(4)]
    branch = [((2, y), (2, y + 1)) for y in range(3)]
    return open_maze(5, 4, corridor + branch)


def test_the_first_entry_rule_charges_the_walk_back_out():
    g = CellGraph.of(t_maze(), [(0, 0)])
    assert g.n == 8 and g.needed == 8
    opt = brute_force(g)
    plain = bounds.flow_bound(g, 0, max_solves=30, method="lp", first_entry=False)
    first = bounds.flow_bound(g, 0, max_solves=30, method="lp")
    assert opt == 4 + 2 + 3  # to the corridor's end, back to the junction, down the branch
    assert plain < first <= opt, (plain, first, opt)
    # moving back up the branch covers nothing: (2,1) is entered for the first time only from (2,0)
    sources = bounds.first_entry_sources(g)
    assert sources[g.index[(2, 1)]] == [g.index[(2, 0)]]


def test_a_spent_time_limit_proves_nothing_more():
    g = graph(4, 4, 1, 0.0, 1)
    start = bounds.lower_bound(g)["best"]
    assert bounds.flow_bound(g, start, max_solves=10, seconds=0.0) == start
    assert bounds.flow_bound(g, start, max_solves=0) == start


def test_the_reference_command_splits_its_time_limit_and_writes_the_flow_bound(tmp_path):
    import json

    from experiments.optimum import planner
    from experiments.reference import main as ref_main
    from experiments.reference import split_time
    from world.maze import load_maze

    parts = split_time(60)
    assert sum(parts) <= 60 and min(parts) > 0
    assert ref_main(["--mazes", "2013japan", "--time-limit", "3", "--lp-solves", "2", "--out", str(tmp_path)]) == 0
    entry = json.loads((tmp_path / "plans.json").read_text())["2013japan"]
    got = entry["bounds"]
    assert got["flow"] >= max(got["bridge"], got["cut"]) and entry["lower_bound"] == got["best"] == got["flow"]
    assert entry["lower_bound"] <= entry["ticks"] == planner.replay(load_maze("2013japan"), entry["paths"]).ticks


@pytest.mark.parametrize("w,h,seed,loops,robots", CASES)
def test_the_cut_bound_is_at_most_the_brute_force_optimum(w, h, seed, loops, robots):
    g = graph(w, h, seed, loops, robots)
    assert bounds.cut_bound(g) <= brute_force(g)


def test_the_cut_bound_charges_a_walk_back_the_bridge_bound_misses():
    """Two loops joined by a corridor, the robot in the middle (tests/test_gap_bounds.two_loops): one loop is
    covered first and the corridor walked back; the cut bound sees it as the bridge bound does."""
    from tests.test_gap_bounds import two_loops

    g = CellGraph.of(two_loops(), [(3, 0)])
    assert bounds.cut_bound(g) >= bounds.bridge_bound(g) == 12 and bounds.cut_bound(g) <= brute_force(g) == 13
