"""The optimality gap in the reports: the censoring-aware ratio's arithmetic (experiments.optimum.gap), the
checked plans.json (experiments.optimum.plans), and the ``--plans`` option of the strategy table, the ablation,
the sweeps and experiments.report, each checked against the episode's own ticks over the plan's."""

from __future__ import annotations

import json
import math

import pytest

from experiments.optimum import gap
from experiments.optimum.plans import PlansError, read_plans
from swarm.sim import simulate

PLANS = {"a": {"ticks": 100, "lower_bound": 50, "robots": 4}, "b": {"ticks": 200, "lower_bound": 100}}


def test_a_censored_episode_enters_at_the_horizon_and_is_counted():
    times = [150, None, 300, 500, 7]
    mazes = ["a", "a", "b", "b", "c"]  # c: no plan
    g = gap.restricted_gap(times, mazes, [1000] * 5, PLANS, robots=[4] * 5)
    assert (g.episodes, g.never, g.no_plan) == (4, 1, 1)
    # per episode min(T, H) / plan: 1.5, 10 (censored at 1000), 1.5, 2.5
    assert g.over_plan.mean == pytest.approx((1.5 + 10 + 1.5 + 2.5) / 4)
    assert g.over_bound.mean == pytest.approx((3 + 20 + 3 + 5) / 4)
    assert g.over_plan.lo <= g.over_plan.mean <= g.over_plan.hi  # two mazes: an interval over mazes
    per = gap.per_maze_gaps(times, mazes, [1000] * 5, PLANS, 4)
    assert [(m["maze"], m["episodes"], m["never"], m["over_plan"]) for m in per] == [
        ("a", 2, 1, (150 + 1000) / 2 / 100), ("b", 2, 0, 2.0)]


def test_a_plan_for_another_team_is_not_used():
    assert gap.plan_for(PLANS, "a", 4) is not None
    assert gap.plan_for(PLANS, "a", 2) is None  # the plan is for 4 robots
    assert gap.plan_for(PLANS, "b", 2) is not None  # b does not say: any robot count
    assert gap.plan_for(PLANS, "a", 4, team="t1") is None  # a team file's own starts
    g = gap.restricted_gap([120, 130], ["a", "a"], [1000, 1000], PLANS, robots=[2, 2])
    assert (g.episodes, g.no_plan) == (0, 2) and math.isnan(g.over_plan.mean)


def test_the_table_row_says_what_it_averaged():
    lines = gap.gap_table([("dfs-v3", 0.1, [150, None], ["a", "b"], [1000, 1000])], PLANS, 4)
    assert lines[0].startswith("| strategy | loss | episodes | not 99% |")
    assert lines[2].startswith("| dfs-v3 | 0.1 | 2 | 1 | 3.25 [") and "| 2 | 3.25 [" in lines[2]
    lines = gap.gap_table([("x", 0.0, [150, 150], ["a", "zzz"], [1000, 1000])], PLANS, 4)
    assert "| 1 (+1 without a plan) |" in lines[2] and "1.50 [n=1: no CI]" in lines[2]


@pytest.mark.parametrize("content,needle", [
    ("{", "not JSON"), ("[]", "not a plans.json"), ('{"m": 3}', "must be an object"),
    ('{"m": {"ticks": 0, "lower_bound": 0}}', "ticks must be"),
    ('{"m": {"ticks": 90, "lower_bound": 91}}', "lower_bound must be"),
    ('{"m": {"ticks": 90, "lower_bound": 9, "robots": "4"}}', "robots must be"),
])
def test_a_bad_plans_file_is_refused_in_one_line(tmp_path, content, needle):
    path = tmp_path / "plans.json"
    path.write_text(content)
    with pytest.raises(PlansError) as e:
        read_plans(str(path))
    assert needle in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("module", ["experiments.strategy_table", "experiments.ablation", "experiments.report",
                                    "experiments.loss_sweep"])
def test_every_report_refuses_a_bad_plans_flag_with_exit_2(tmp_path, capsys, module):
    import importlib

    path = tmp_path / "plans.json"
    path.write_text('{"m": {"ticks": 5, "lower_bound": 9}}')
    argv = ["--plans", str(path)] + (["--table", str(tmp_path / "t.csv")] if module.endswith("report") else [])
    with pytest.raises(SystemExit) as e:
        importlib.import_module(module).main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"python -m {module}: error: argument --plans:") and "lower_bound" in err[-1]


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """A plans.json for 2013japan with a known plan and bound (any positive numbers do for the arithmetic)."""
    path = tmp_path_factory.mktemp("plans") / "plans.json"
    path.write_text(json.dumps({"2013japan": {"ticks": 100, "lower_bound": 80, "robots": 4}}))
    return path


def test_the_ablation_shows_each_variants_gap(plan_file, capsys):
    from experiments.ablation import main

    assert main(["--variants", "dfs", "--mazes", "2013japan", "--seeds", "1", "--jobs", "1",
                 "--plans", str(plan_file)]) == 0
    out = capsys.readouterr().out
    t99 = simulate("2013japan", "dfs", seed=1).summary["ticks_to_99"]
    gap_part = out[out.index("t99 RMST / plan"):]
    (row,) = [line for line in gap_part.splitlines() if line.startswith("| dfs | 0 | 1 |")]
    assert f"| {t99 / 100:.2f} [n=1: no CI] | {t99 / 80:.2f} [n=1: no CI] |" in row
    assert "Optimality gap" in out


def test_the_strategy_table_and_the_report_show_the_gap(plan_file, tmp_path, capsys):
    from experiments.report import main as report_main
    from experiments.strategy_table import main

    out = tmp_path / "st"
    assert main(["--strategies", "frontier", "--mazes", "2013japan", "--seeds", "1", "--losses", "0",
                 "--jobs", "1", "--out", str(out), "--plans", str(plan_file)]) == 0
    text = capsys.readouterr().out
    t99 = simulate("2013japan", "frontier", seed=1).summary["ticks_to_99"]
    assert f"| frontier-v1 | 0 | 1 | 0 | {t99 / 100:.2f} [n=1: no CI] | {t99 / 80:.2f} [n=1: no CI] | 1 |" in text
    csv_rows = (out / "gap_mazes.csv").read_text().splitlines()
    assert csv_rows[1].split(",")[3:6] == ["2013japan", "1", "0"]
    assert report_main(["--table", str(out / "table.csv"), "--plans", str(plan_file)]) == 0
    report = (out / "report.md").read_text()
    assert "## Optimality gap" in report
    assert f"| {t99 / 100:.2f} [n=1: no CI] | {t99 / 80:.2f} [n=1: no CI] |" in report
    assert f"| 2013japan | 100 | 80 | {t99 / 100:.2f} |" in report
