"""experiments.reference's other candidate plans: an earlier plans.json (its plan replayed, its proven bounds
kept) and the episodes a sweep recorded (what a strategy did is achievable)."""

from __future__ import annotations

import json

from experiments.optimum import planner
from experiments.reference import main as ref_main
from experiments.reference import recorded_candidates
from swarm.grid import start_cells
from world.maze import load_maze


def test_an_earlier_plan_and_its_bounds_are_kept_when_better(tmp_path):
    maze = load_maze("2013japan")
    starts = [list(c) for c in start_cells(16, 16, 4)]
    earlier = tmp_path / "earlier.json"
    first = tmp_path / "first"
    assert ref_main(["--mazes", "2013japan", "--seconds", "0.5", "--polish-seconds", "0", "--lp-solves", "0", "--cut-rounds", "0",
                     "--out", str(first)]) == 0
    entry = json.loads((first / "plans.json").read_text())["2013japan"]
    entry["bounds"]["flow"] = entry["lower_bound"] + 3  # as if an LP solve had proven more
    earlier.write_text(json.dumps({"2013japan": entry}))
    out = tmp_path / "second"
    assert ref_main(["--mazes", "2013japan", "--seconds", "0.1", "--polish-seconds", "0", "--lp-solves", "0", "--cut-rounds", "0",
                     "--earlier", str(earlier), "--out", str(out)]) == 0
    got = json.loads((out / "plans.json").read_text())["2013japan"]
    assert got["lower_bound"] == entry["lower_bound"] + 3 and got["bounds"]["flow"] == got["lower_bound"]
    assert got["ticks"] <= entry["ticks"]
    assert planner.replay(maze, got["paths"]).ticks == got["ticks"] and got["starts"] == starts


def test_a_recorded_episode_is_a_candidate(tmp_path):
    from experiments.strategy_table import main as table_main

    out = tmp_path / "st"
    assert table_main(["--strategies", "frontier", "--mazes", "2015apec", "--seeds", "1", "--losses", "0.1",
                       "--jobs", "1", "--out", str(out)]) == 0
    maze = load_maze("2015apec")
    (label, paths), = recorded_candidates(out, maze, start_cells(16, 16, 4))
    assert label == "frontier-v1 (loss 0.1, seed 1, recorded)"
    rows = [line.split(",") for line in (out / "table.csv").read_text().splitlines()]
    t99 = int(rows[1][rows[0].index("ticks_to_99")])
    assert planner.replay(maze, paths).ticks == t99
    assert recorded_candidates(out, load_maze("2013japan"), start_cells(16, 16, 4)) == []
