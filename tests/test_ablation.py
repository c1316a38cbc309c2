"""experiments.ablation: every strategy spec form as a variant (file.py:Class included), maze sets, censored
times never averaged at the cap, intervals over mazes, Holm across the rows, Pratt's Wilcoxon."""

from __future__ import annotations

import pytest

from experiments import ablation
from experiments.ablation import Outcome, Variant
from experiments.stats import holm, paired, wilcoxon_p
from tests.conftest import REPO

WALLFOLLOWER = f"{REPO}/examples/mazeswarm-wallfollower/mazeswarm_wallfollower/__init__.py:WallFollower"


@pytest.mark.parametrize("text, strategy, params", [
    ("commrl", "commrl", ()),
    ("commrl:share_q=false", "commrl", (("share_q", "false"),)),
    ("commrl:share_walls=false,share_q=false", "commrl", (("share_q", "false"), ("share_walls", "false"))),
    ("swarm.robot.strategies.dfs:DFS", "swarm.robot.strategies.dfs:DFS", ()),
    ("swarm.robot.strategies.dfs:DFS:share_walls=false", "swarm.robot.strategies.dfs:DFS",
     (("share_walls", "false"),)),
    ("path/to/mine.py:Mine", "path/to/mine.py:Mine", ()),
    ("path/to/mine.py:Mine:hand=right", "path/to/mine.py:Mine", (("hand", "right"),)),
])
def test_a_variant_takes_every_strategy_spec_form(text, strategy, params):
    v = Variant.parse(text)
    assert (v.strategy, v.params) == (strategy, params)
    assert v.reference == Variant(strategy)
    assert Variant.parse(ablation.label(v)) == v


def test_a_variant_without_a_strategy_is_refused():
    with pytest.raises(ValueError, match="no strategy"):
        Variant.parse(":share_q=false")


def test_the_ablation_runs_a_file_strategy_on_a_maze_set(capsys):
    argv = ["--variants", WALLFOLLOWER, f"{WALLFOLLOWER}:hand=right", "--mazes", "2013japan", "2015apec",
            "--seeds", "1", "--max-ticks", "60", "--jobs", "1"]
    assert ablation.main(argv) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith(f"| {WALLFOLLOWER}")]
    assert len(rows) == 2
    # 60 ticks is too short for 99%: every episode is censored, counted, and has no KM median
    cells = rows[1].split(" | ")
    assert cells[3] == "2" and cells[4] == "> 60"
    assert "--mazes 2013japan 2015apec" in out and "censored at the horizon" in out


def test_maze_sets_are_accepted_and_a_bad_variant_is_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        ablation.main(["--variants", "nowhere.py:Mine", "--mazes", "train"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nowhere.py" in err[0]


def outcome(t99):
    return Outcome(t99, t99 or 100, 10, 10, str(t99))


def test_the_table_censors_corrects_and_uses_pratt():
    """Constructed outcomes: the reference finishes at 40-50 on 3 mazes x 2 seeds; variant A never finishes
    within 100 on maze m2; variant B is the reference plus ties. RMST treats the censored episodes at the
    horizon and says how many; the p-values are Pratt's over maze means, Holm-adjusted over the rows."""
    ref = [40, 42, 44, 46, 48, 50]
    a = [60, 62, None, None, 64, 70]
    b = [40, 43, 44, 47, 48, 50]
    mazes = ["m1", "m1", "m2", "m2", "m3", "m3"]
    full, va, vb = Variant("x"), Variant("x", (("k", "1"),)), Variant("x", (("k", "2"),))
    grid = {(full, 0.0): [outcome(t) for t in ref], (va, 0.0): [outcome(t) for t in a],
            (vb, 0.0): [outcome(t) for t in b]}
    text = ablation.table(grid, 100, mazes)
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in text.splitlines()[2:]}
    assert rows["x:k=1"][3] == "2"  # never reached 99%
    capped = [60, 62, 100, 100, 64, 70]
    d = paired(capped, ref, mazes)
    assert d.diff.mean == pytest.approx(sum(c - r for c, r in zip(capped, ref)) / 6)
    assert rows["x:k=1"][6] == d.diff.fmt(1, signed=True)
    pa = wilcoxon_p([(60 - 40 + 62 - 42) / 2, (100 - 44 + 100 - 46) / 2, (64 - 48 + 70 - 50) / 2])
    pb = wilcoxon_p([0.5, 0.5, 0.0])
    qa, qb = holm([pa, pb])
    assert rows["x:k=1"][7] == f"p = {pa:.2g}" and rows["x:k=1"][8].startswith(f"{qa:.2g}")
    assert rows["x:k=2"][8].startswith(f"{qb:.2g}")
    assert rows["x"][6:9] == ["-", "-", "-"]
