"""experiments.pareto: the points, their front, censoring, the goal line, and one small real sweep."""

from __future__ import annotations

import csv

import pytest

from experiments import pareto


def row(strategy, setting, loss, maze, t99, bytes_tx, ticks=100, robots=4, msgs_tx=400, seed=1):
    return {"strategy": strategy, "strategy_id": strategy.split("[")[0], "setting": setting, "loss": loss,
            "maze_id": maze, "ticks_to_99": t99,
            "bytes_tx": bytes_tx, "msgs_tx": msgs_tx, "ticks": ticks, "robots": robots, "seed": seed}


def test_front_censoring_and_goal():
    rows = []
    for maze in ("a", "b", "c"):
        rows.append(row("fast", "every", 0.0, maze, 100, 1600))          # 4 B/robot/tick, 100 ticks
        rows.append(row("slow", "every", 0.0, maze, 150, 2400))          # dominated: more bytes, slower
        rows.append(row("cheap", "comm=event", 0.0, maze, 104, 320))     # 0.8 B, within 5%
        rows.append(row("never", "comm=voi", 0.0, maze, None, 100, ticks=1000))  # censored at the horizon
    points = {p["strategy"]: p for p in pareto.summarise(rows, max_ticks=1000)}
    assert points["fast"]["bytes"] == pytest.approx(4.0) and points["cheap"]["bytes"] == pytest.approx(0.8)
    assert points["never"]["not_99"] == 3 and points["never"]["t99_rmst"] == 1000  # RMST at the horizon
    assert {n for n, p in points.items() if p["front"]} == {"fast", "cheap", "never"}  # slow is dominated
    (line,) = pareto.goal_lines(list(points.values()))
    assert "goal reached" in line and "cheap" in line
    rows = [dict(r, ticks_to_99=120) if r["strategy"] == "cheap" else r for r in rows]
    (line,) = pareto.goal_lines(pareto.summarise(rows, max_ticks=1000))
    assert "goal not reached" in line


def test_paired_against_every_pairs_by_maze_and_caps_at_the_horizon():
    rows = []
    for i, maze in enumerate("abcdefgh"):
        rows.append(row("s", "every", 0.1, maze, 140 + i, 1600))
        rows.append(row("s", "comm=event", 0.1, maze, 130 + i, 800))  # 10 faster on every maze
        rows.append(row("s", "comm=voi", 0.1, maze, None if i == 0 else 140 + i, 100))  # one censored at 1000
    diffs = {d["setting"]: d for d in pareto.paired_against_every(rows, max_ticks=1000)}
    assert diffs["comm=event"]["diff"] == pytest.approx(-10) and diffs["comm=event"]["pairs"] == 8
    assert diffs["comm=event"]["lo"] == diffs["comm=event"]["hi"] == pytest.approx(-10)
    assert diffs["comm=voi"]["diff"] == pytest.approx((1000 - 140) / 8)
    assert diffs["comm=event"]["p_holm"] >= diffs["comm=event"]["p"]


def test_setting_text():
    assert pareto.setting("every") == ()
    assert pareto.setting("comm=voi+price=1.5") == ("comm=voi", "price=1.5")
    for bad in ("comm", "comm=event+", "comm event"):
        with pytest.raises(ValueError):
            pareto.setting(bad)


def test_a_small_sweep_writes_table_and_figure(tmp_path, capsys):
    status = pareto.main(["--mazes", "2013japan", "--strategies", "nearest", "--settings", "every,comm=event",
                          "--losses", "0", "--seeds", "1", "--out", str(tmp_path), "--jobs", "1"])
    assert status == 0
    with open(tmp_path / "pareto.csv", newline="") as f:
        points = list(csv.DictReader(f))
    assert {p["strategy"] for p in points} == {"nearest-v1", "nearest-v1[comm=event]"}
    by = {p["setting"]: p for p in points}
    assert float(by["comm=event"]["msgs"]) < float(by["every"]["msgs"]) == 1.0
    assert (tmp_path / "pareto.png").stat().st_size > 1000
    with open(tmp_path / "episodes.csv", newline="") as f:
        assert sorted(r["setting"] for r in csv.DictReader(f)) == ["comm=event", "every"]
    assert "nearest-v1[comm=event]" in (tmp_path / "pareto.md").read_text()
    assert "goal" in capsys.readouterr().out
