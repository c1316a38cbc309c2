"""``python -m experiments.strategy_table --list`` lists the episodes and runs none."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO


def test_list_only_lists(tmp_path) -> None:
    out = tmp_path / "st"
    p = subprocess.run([sys.executable, "-m", "experiments.strategy_table", "--mazes", "2013japan", "--seeds",
                        "1-2", "--losses", "0", "--strategies", "dfs,frontier", "--out", str(out), "--list"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 4 and all(line.startswith("todo 2013japan-") for line in lines), p.stdout
    assert not out.exists() or not any(out.rglob("episode.json")), "an episode ran"
    assert not (out / "table.csv").exists()
