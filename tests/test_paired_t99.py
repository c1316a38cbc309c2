"""experiments.paired_t99: paired ticks-to-99% differences from strategy_table folders, censored episodes
counted at the horizon (restricted means), never averaged as times of their own."""

from __future__ import annotations

import csv
from pathlib import Path

from experiments.paired_t99 import compare, main, rows

FIELDS = ["strategy_id", "maze_id", "seed", "loss", "max_ticks", "ticks_to_99"]


def table(folder: Path, entries: list[tuple]) -> Path:
    folder.mkdir()
    with open(folder / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS)
        w.writerows(entries)
    return folder


def test_differences_pair_maze_and_seed_and_count_censored_episodes_at_the_horizon(tmp_path, capsys):
    entries = [("a", m, s, 0.0, 100, t) for m, s, t in
               (("m1", 1, 50), ("m1", 2, 60), ("m2", 1, ""), ("m3", 1, 40), ("m9", 1, 10))]
    entries += [("b", m, s, 0.0, 100, t) for m, s, t in
                (("m1", 1, 40), ("m1", 2, 40), ("m2", 1, 90), ("m3", 1, 30))]
    folder = table(tmp_path / "t", entries)
    c = compare(rows(folder), "a", "b")
    # m9 has no partner; a's censored m2 counts as 100 (the horizon): (10 + 20 + 10 + 10) / 4
    assert (c["episodes"], c["mazes"], c["never_a"], c["never_b"]) == (4, 3, 1, 0)
    assert c["diff"].mean == 12.5 and c["diff"].lo <= 12.5 <= c["diff"].hi
    assert main(["--strategy", "a", "--against", "b", "--tables", str(folder)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2].startswith("| t | a - b | 4 (3) | 12.5 [") and "| 1 / 0 |" in out[2]
