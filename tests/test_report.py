"""The report's parts on constructed tables with known answers: statistics against scipy and numbers worked
out by hand, the claims data against the paper's text, each kind of verdict (holds, fails, untestable), the
markdown, and the figures. No sweep runs here (tests/test_experiments.py runs real ones); the one test on
all four strategies takes its rows from the in-process simulator."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats as sps

from experiments import claims as C
from experiments import stats as S
from experiments.claims import (
    CLAIMS,
    CLAIMS_FILE,
    HOLDS,
    INCONCLUSIVE,
    NOT,
    PARTLY,
    RERUN_FIXED,
    UNTESTABLE,
    Frame,
    claims_for,
    judge,
    load_claims,
    normalise,
)
from experiments.episodes import Episode
from experiments.figures import FIGURES, make_figures
from experiments.report import build_report, main
from experiments.tables import TABLE_COLUMNS, read_table, table_row, write_csv, write_parquet
from tests.conftest import REPO, SHARED

PAPER_TEXT = SHARED / "paper" / "000_f2f8325c86849ad2.txt"
PNG = b"\x89PNG\r\n\x1a\n"
IDS = {"dfs": "dfs-v1", "memory-greedy": "memory-greedy-v1", "commrl": "commrl-v1", "frontier": "frontier-v1"}
NEW_COLUMNS = ("horizon", "bytes_to_99", "msgs_to_99", "strategy_id", "params")


# ------------------------------------------------------------------------------------------ constructed rows

def row(strategy: str, maze: str = "m1", seed: int = 1, sweep: str = "coverage", loss: float = 0.0,
        range_: float = 1500.0, horizon: str = "coverage", **values) -> dict:
    """One table row with every column: neutral defaults, then ``values`` (``coverage`` etc. as fractions)."""
    sid = IDS.get(strategy, strategy)
    r = {c: None for c, _ in TABLE_COLUMNS}
    r |= {"sweep": sweep, "maze": maze, "maze_id": f"{maze}-0123", "strategy": sid, "loss": loss,
          "range": range_, "seed": seed, "robots": 4, "max_ticks": 1000, "ticks": 200, "end": "coverage",
          "reachable": 256, "covered": 254, "ticks_to_33": 30, "ticks_to_66": 80, "ticks_to_99": 200,
          "coverage_at_100": 0.5, "coverage_at_400": 0.99, "overlap_at_100": 0.1, "overlap_at_400": 0.2,
          "coverage": 0.99, "overlap": 0.2, "coverage_avg": 0.9, "overlap_avg": 0.15, "msgs_tx": 800,
          "bytes_tx": 8000, "msgs_sent": 2400, "msgs_delivered": 2400, "msgs_dropped_loss": 0,
          "msgs_dropped_range": 0, "failed_robots": 0, "wall_s": 0.5, "episode_s": 2.0,
          "horizon": horizon, "bytes_to_99": 8000, "msgs_to_99": 800, "strategy_id": sid.split("[")[0],
          "params": "{}"}
    r["episode"] = f"{maze}__{sid}__loss{loss!r}__range{range_!r}__seed{seed}__{horizon}"
    return r | values


def grid(values, mazes=("m1", "m2", "m3", "m4", "m5", "m6"), seeds=(1, 2), **common) -> list[dict]:
    """Rows for every strategy x maze x seed; ``values(strategy, i)`` gives the i-th pair's columns."""
    out = []
    for s in ("dfs", "memory-greedy", "commrl"):
        for i, (m, seed) in enumerate((m, seed) for m in mazes for seed in seeds):
            out.append(row(s, m, seed, **common, **values(s, i)))
    return out


def claim(cid: str):
    return next(c for c in CLAIMS if c.id == cid)


def verdict(cid: str, rows, curves=None, ci="t"):
    return judge(claim(cid), Frame(rows, curves, ci))


# A small, mean-zero wobble per (maze, seed) pair. Six mazes x two seeds: enough pairs that a consistent
# difference survives Holm's correction over a claim's checks (six same-signed pairs give p = 1/32 at best).
NOISE = (-2, 1, 0, 2, -1, 0) * 2


# ------------------------------------------------------------------------------------------------- stats

def test_t_interval_matches_scipy_and_the_hand_computation():
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    e = S.t_interval(x)
    # mean 3, sd sqrt(2.5), t(0.975, 4) = 2.776445: half width 2.776445 * sqrt(2.5) / sqrt(5) = 1.963243
    assert (e.mean, e.n) == (3.0, 5)
    assert e.lo == pytest.approx(1.036757, abs=1e-6) and e.hi == pytest.approx(4.963243, abs=1e-6)
    ref = sps.ttest_1samp(x, 0).confidence_interval(0.95)
    assert (e.lo, e.hi) == (pytest.approx(ref.low, rel=1e-12), pytest.approx(ref.high, rel=1e-12))
    assert e.fmt(2) == "3.00 [1.04, 4.96]"


def test_t_interval_edge_cases():
    assert S.t_interval([]).n == 0 and S.t_interval([]).fmt() == "-"
    one = S.t_interval([7.0])
    assert one.mean == 7.0 and not one.has_ci and one.fmt() == "7.0 [n=1: no CI]"
    same = S.t_interval([4.0, 4.0, 4.0])
    assert (same.lo, same.mean, same.hi) == (4.0, 4.0, 4.0)  # identical values: the point interval
    assert S.t_interval([1.0, None, float("nan"), 3.0]).n == 2  # missing values are left out, not zeros


def test_paired_difference_matches_ttest_rel_and_wilcoxon():
    a = np.array([10.0, 12.0, 9.0, 14.0, 11.0, 13.0, 10.0])
    b = np.array([8.0, 11.0, 9.5, 10.0, 10.0, 9.0, 7.0])
    p = S.paired(a, b, method="t")
    ref = sps.ttest_rel(a, b).confidence_interval(0.95)
    assert p.diff.mean == pytest.approx(np.mean(a - b))
    assert (p.diff.lo, p.diff.hi) == (pytest.approx(ref.low), pytest.approx(ref.high))
    assert p.p == pytest.approx(sps.wilcoxon(a - b, zero_method="pratt").pvalue)
    assert p.n == 7


def test_wilcoxon_by_hand_and_its_edge_cases():
    # six positive differences, no ties: the exact two-sided p is 2 / 2^6
    assert S.wilcoxon_p([1, 2, 3, 4, 5, 6]) == pytest.approx(2 / 64)
    assert S.wilcoxon_p([0.0, 0.0, 0.0]) == 1.0  # nothing differs
    assert math.isnan(S.wilcoxon_p([1.0]))
    assert S.paired([1.0, 2.0], [1.0, 2.0], method="t").fmt_p() == "p = 1"


def test_paired_leaves_out_incomplete_pairs_and_rejects_misaligned_samples():
    p = S.paired([1.0, None, 3.0, 5.0], [0.0, 1.0, float("nan"), 4.0], method="t")
    assert p.n == 2 and p.diff.mean == 1.0
    with pytest.raises(ValueError, match="length"):
        S.paired([1.0, 2.0], [1.0], method="t")


def test_stratified_bootstrap_by_hand():
    # Stratum A holds 0 and 2, stratum B 10 and 10. A resample's sum over A is 0, 2 or 4 (p = 1/4, 1/2, 1/4),
    # B's is 20: the resampled means are 5, 5.5 and 6, so the 95% percentile interval is [5, 6].
    e = S.stratified_bootstrap([0.0, 2.0, 10.0, 10.0], ["A", "A", "B", "B"])
    assert e.mean == 5.5 and (e.lo, e.hi) == (5.0, 6.0)
    # One value per maze: nothing varies within a maze, the interval is the point.
    point = S.stratified_bootstrap([1.0, 5.0, 9.0], ["a", "b", "c"])
    assert (point.lo, point.hi) == (5.0, 5.0)
    # Reproducible to the bit (a fixed seed), and the strata's order does not matter.
    x, s = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0], ["p", "q", "p", "q", "p", "q", "p", "q"]
    assert S.stratified_bootstrap(x, s) == S.stratified_bootstrap(x, s)
    assert S.stratified_bootstrap(x[::-1], s[::-1]) == S.stratified_bootstrap(x, s)


def test_estimate_dispatches_and_rejects_unknown_methods():
    assert S.estimate([1.0, 2.0, 3.0], method="t") == S.t_interval([1.0, 2.0, 3.0])
    assert S.estimate([1.0, 3.0], ["a", "a"], "bootstrap") == S.stratified_bootstrap([1.0, 3.0], ["a", "a"])
    with pytest.raises(ValueError, match="strata"):
        S.estimate([1.0, 2.0], None, "bootstrap")
    with pytest.raises(ValueError, match="unknown"):
        S.estimate([1.0, 2.0], None, "jackknife")


def test_band_is_the_t_interval_of_each_column():
    mat = np.array([[1.0, 5.0, 2.0], [2.0, 5.0, 4.0], [4.0, 5.0, 9.0]])
    m, lo, hi = S.band(mat)
    for j in range(3):
        e = S.t_interval(mat[:, j])
        assert (m[j], lo[j], hi[j]) == (pytest.approx(e.mean), pytest.approx(e.lo), pytest.approx(e.hi))


# ------------------------------------------------------------------------------------------ the claims data

def test_every_quote_is_verbatim_in_its_source_sentence():
    for c in CLAIMS:
        assert normalise(c.quote) in normalise(c.source), c.id


@pytest.mark.skipif(not PAPER_TEXT.exists(), reason="the paper's text is not on this machine (CI)")
def test_every_source_sentence_is_verbatim_in_the_paper():
    paper = normalise(PAPER_TEXT.read_text())
    for c in CLAIMS:
        assert normalise(c.source) in paper, c.id
        assert normalise(c.quote) in paper, c.id


def test_quotes_are_single_unwrapped_lines_of_the_data_file():
    raw = CLAIMS_FILE.read_text().splitlines()
    for c in CLAIMS:
        assert f'quote = "{c.quote}"' in raw, c.id  # one line each: nothing can re-wrap it mid-phrase


def test_claims_cover_every_sweep_and_score_communication():
    ids = {s: {c.id for c in claims_for(s)} for s in ("coverage", "loss", "range")}
    assert (len(ids["coverage"]), len(ids["loss"]), len(ids["range"])) == (13, 9, 10)
    assert all("update-cost" in v for v in ids.values())
    assert {c.id for c in CLAIMS if c.comm} == {"update-cost", "degraded-costs"}
    assert {c.id for c in CLAIMS if c.horizon == "fixed"} >= {"at-100", "at-400", "loss-coverage-falls",
                                                              "range-coverage-falls"}


@pytest.mark.parametrize("bad,needle", [
    ('metric = "teleports"', "unknown metric"),
    ('test = "vibes"', "unknown test"),
    ('a = "astar"', "strategies must be"),
    ('b = []', "needs b"),
])
def test_a_malformed_claim_is_refused_with_its_id(tmp_path, bad, needle):
    key = bad.split(" =")[0]
    good = {"test": '"less"', "metric": '"t99"', "a": '"commrl"', "b": '["dfs"]'}
    fields = ", ".join(bad if k == key else f"{k} = {v}" for k, v in good.items())
    f = tmp_path / "claims.toml"
    f.write_text(f'[[claim]]\nid = "broken-one"\nsweeps = ["coverage"]\nsection = "x"\nquote = "q"\n'
                 f'source = "q"\ncheck = [{{ {fields} }}]\n')
    with pytest.raises(ValueError, match=f"broken-one.*{needle}"):
        load_claims(f)


def test_pick_takes_the_papers_strategy_not_a_variant():
    labels = ["commrl-v1[share_q=false]", "commrl-v2", "commrl-v1", "dfs-v2"]
    assert C.pick(labels, "commrl") == "commrl-v1"
    assert C.pick(labels, "dfs") == "dfs-v2"
    assert C.pick(["commrl-v1[share_q=false]"], "commrl") is None
    assert C.is_extra("commrl-v1[share_q=false]") and C.is_extra("frontier-v1") and not C.is_extra("dfs-v1")


def test_combine_truth_table():
    y, d, u, n, na = C.YES, C.DIRECTION, C.UNCLEAR, C.NO, C.NA
    assert C.combine([y, y]) == HOLDS
    assert C.combine([y, u]) == PARTLY and C.combine([y, d]) == PARTLY
    # direction-only agreement is its own verdict; one contradicting check and the claim does not hold
    assert C.combine([d, d]) == C.DIRECTION_ONLY and C.combine([u, d]) == C.DIRECTION_ONLY
    assert C.combine([y, n]) == NOT and C.combine([d, n]) == NOT
    assert C.combine([n, u]) == NOT and C.combine([n, n]) == NOT
    assert C.combine([u, u]) == INCONCLUSIVE
    assert C.combine([y, na]) == UNTESTABLE and C.combine([]) == UNTESTABLE


# ---------------------------------------------------------------------------------- verdicts, constructed

def test_a_direction_claim_holds_fails_or_is_inconclusive():
    """DFS first to one-third: dfs 20 ticks vs 40 (holds), 60 vs 40 (fails), no consistent sign (unclear)."""
    def t33(dfs_at):
        return lambda s, i: {"ticks_to_33": dfs_at(i) if s == "dfs" else 40 + NOISE[i]}

    j = verdict("first-third", grid(t33(lambda i: 20)))
    assert j.verdict == HOLDS
    e = S.t_interval([20 - (40 + x) for x in NOISE])
    assert f"dfs - commrl {e.fmt(1, signed=True)}" in j.text and "n = 12: 6 mazes x 2 seeds" in j.text
    assert verdict("first-third", grid(t33(lambda i: 60))).verdict == NOT
    swing = (-15, 15, -12, 12, -9, 9) * 2
    assert verdict("first-third", grid(t33(lambda i: 40 + swing[i]))).verdict == INCONCLUSIVE


def test_a_magnitude_claim_holds_only_within_its_tolerance():
    """"DFS takes approx. 100, and 25 more iterations": +100 and +25 hold; +200 and +50 have only the
    direction (its own verdict, not "partly holds")."""
    def t99(d_c, d_m):
        less = {"dfs": 0, "commrl": d_c, "memory-greedy": d_m}
        return lambda s, i: {"ticks_to_99": 300 + NOISE[i] - less[s]}

    assert verdict("full-coverage-100-25", grid(t99(100, 25))).verdict == HOLDS
    j = verdict("full-coverage-100-25", grid(t99(200, 50)))
    assert j.verdict == C.DIRECTION_ONLY and [p.outcome for p in j.parts] == [C.DIRECTION, C.DIRECTION]
    assert "dfs - commrl +200.0 [+200.0, +200.0] (paper: +100 +- 25)" in j.text


def test_comparable_is_an_equivalence_test():
    def t66(dfs):
        return lambda s, i: {"ticks_to_66": (dfs + NOISE[i]) if s == "dfs" else 100 - NOISE[i]}

    assert verdict("two-thirds-comparable", grid(t66(102))).verdict == HOLDS
    assert verdict("two-thirds-comparable", grid(t66(150))).verdict == NOT
    # +8% on average but a CI reaching past 10%: not shown to be comparable, not shown not to be
    wide = grid(lambda s, i: {"ticks_to_66": 100 + (8 + 4 * NOISE[i] if s == "dfs" else 0)})
    assert verdict("two-thirds-comparable", wide).verdict == INCONCLUSIVE


def test_within_400_for_all_mazes_counts_mazes_and_never_reached():
    rows = grid(lambda s, i: {"ticks_to_99": 250 + 10 * i})
    assert verdict("within-400", rows).verdict == HOLDS
    rows[1]["ticks_to_99"] = None  # dfs, maze m1, seed 2 never got to 99%
    j = verdict("within-400", rows)
    assert j.verdict == NOT and "dfs: 5 of 6 mazes (every seed; 11 of 12 episodes)" in j.text
    assert "worst m1 seed 2: 1000 (never reached)" in j.text


def test_checkpoint_claims_need_the_fixed_horizon():
    better = grid(lambda s, i: {"coverage_at_400": 0.95 if s == "commrl" else 0.85 + NOISE[i] / 1000})
    j = verdict("at-400", better)
    assert (j.verdict, j.text) == (UNTESTABLE, RERUN_FIXED)
    fixed = grid(lambda s, i: {"coverage_at_400": 0.95 if s == "commrl" else 0.85 + NOISE[i] / 1000},
                 horizon="fixed")
    assert verdict("at-400", fixed).verdict == HOLDS
    assert verdict("at-400", better + fixed).verdict == HOLDS  # a mixed table: only its fixed rows count
    same = grid(lambda s, i: {"coverage_at_400": 0.99}, horizon="fixed")
    assert verdict("at-400", same).verdict == NOT  # all equal: no advantage at all


def test_ablation_change_claims_pair_each_maze_and_seed_across_the_ends():
    def rows_at(dfs_rise, horizon="coverage", cov=None):
        out = []
        for loss in (0.01, 0.05, 0.1):
            hi = loss == 0.1
            out += grid(lambda s, i: {"ticks_to_99": 200 + 30 * i + (dfs_rise + NOISE[i] if s == "dfs" and hi
                                                                     else 0),
                                      **({"coverage": cov(s, hi, i)} if cov else {})},
                        sweep="loss", loss=loss, horizon=horizon)
        return out

    j = verdict("loss-dfs-300", rows_at(300))
    rise = S.t_interval([300 + x for x in NOISE])
    assert j.verdict == HOLDS
    assert (f"ticks to 99% (RMST) of dfs, loss 1% -> loss 10%: rise {rise.fmt(1, signed=True)} (paper: +300 +- 75)"
            in j.text)
    assert verdict("loss-dfs-300", rows_at(80)).verdict == C.DIRECTION_ONLY  # rises, not by 300 +- 75
    # A wobble around no change: no sign shown, but "300 more" is excluded (the whole CI is far below 225).
    j = verdict("loss-dfs-300", rows_at(0))
    assert j.verdict == NOT and [p.outcome for p in j.parts] == [C.NO]
    assert verdict("loss-dfs-300", rows_at(-50)).verdict == NOT  # faster at high loss
    j = verdict("loss-time-impact", rows_at(300))  # commrl 0, memory-greedy 0, dfs +300: a tie counts
    assert j.verdict == HOLDS and "loss 1% -> loss 10%" in j.text
    assert verdict("loss-memory-greedy-753", rows_at(300)).verdict == NOT  # minor yes, 753 no: contradicted
    # "coverage decreases as loss rises": fixed horizon only; the two readings may disagree
    assert verdict("loss-coverage-falls", rows_at(0)).verdict == UNTESTABLE
    falls = rows_at(0, "fixed", lambda s, hi, i: 0.95 - (0.05 + NOISE[i] / 1000 if hi else 0))
    assert verdict("loss-coverage-falls", falls).verdict == HOLDS
    for r in falls:  # time-averaged coverage stays put
        r["coverage_avg"] = 0.9
    j = verdict("loss-coverage-falls", falls)
    assert (j.verdict, j.alt_verdict) == (HOLDS, NOT) and "time-averaged: " in j.text


def test_a_level_claim_is_judged_against_the_papers_number_at_its_level():
    """"DFS only able to cover 82% ... with the 500 range": 80% holds (within 5 pp), 99% fails, a mean of 88%
    whose CI reaches 87% is unclear; only the 500 px episodes count."""
    def table(dfs_at_500, spread=0.0):
        out = []
        for rng in (500.0, 1000.0, 1500.0):
            out += grid(lambda s, i: {"coverage": dfs_at_500 + spread * NOISE[i] if s == "dfs" and rng == 500
                                      else 0.99}, sweep="range", range_=rng, horizon="fixed")
        return out

    j = verdict("range-dfs-82", table(0.80, 0.001))
    e = S.t_interval([80 + 0.1 * x for x in NOISE])
    assert j.verdict == HOLDS
    assert f"final coverage (%) of dfs at range 500 px: {e.fmt(1)} (paper: 82 +- 5)" in j.text
    assert verdict("range-dfs-82", table(0.99)).verdict == NOT
    assert verdict("range-dfs-82", table(0.88, 0.02)).verdict == INCONCLUSIVE
    # "can cover the maximum region even with a range of 500": equal coverage is at least as much (a tie)
    j = verdict("range-proposed-max", table(0.99))
    assert [p.outcome for p in j.parts] == [C.YES] * 4 and j.verdict == HOLDS


def test_a_named_level_absent_from_the_table_is_untestable():
    rows = [r for loss in (0.01, 0.05)
            for r in grid(lambda s, i: {}, sweep="loss", loss=loss, horizon="fixed")]
    j = verdict("loss-memory-greedy-83", rows)
    assert j.verdict == UNTESTABLE and "the table has no loss 10%" in j.text
    one = grid(lambda s, i: {}, sweep="loss", loss=0.1)
    assert "one loss level only" in verdict("loss-dfs-300", one).text


def test_communication_is_scored_per_robot_tick_and_to_99():
    def comm(s, i):
        k = 1 if s == "commrl" else 3
        return {"bytes_tx": k * 4 * (200 + i), "ticks": 200 + i, "bytes_to_99": k * 1000 + 10 * NOISE[i],
                "msgs_tx": 4 * (200 + i), "msgs_to_99": 100 + i}

    j = verdict("update-cost", grid(comm))
    assert j.verdict == HOLDS
    assert "bytes per robot per tick: commrl 1.00 [1.00, 1.00], dfs 3.00 [3.00, 3.00]" in j.text
    assert "messages per robot per tick: dfs 1.000 [1.000, 1.000]" in j.text  # shown beside the claim
    worse = grid(lambda s, i: comm(s, i) | ({"bytes_to_99": 9000} if s == "commrl" else {}))
    assert verdict("update-cost", worse).verdict == NOT  # one check contradicts it: not "partly"
    # An episode that never reached 99% has no bytes to 99%: left out and said so
    rows = grid(comm)
    rows[0] |= {"ticks_to_99": None, "bytes_to_99": None}
    assert "(1 of dfs left out: never reached 99%)" in verdict("update-cost", rows).text
    # No pair where both reached 99%: nothing to compare, and the reason says so
    rows = grid(comm)
    for r in rows:
        if r["strategy"] == "dfs-v1":
            r |= {"ticks_to_99": None, "bytes_to_99": None}
    j = verdict("update-cost", rows)
    assert j.verdict == UNTESTABLE and "both commrl and dfs have a value (never reached 99%?)" in j.text
    # An older table has no bytes_to_99 column: not scored
    old = [{k: v for k, v in r.items() if k not in NEW_COLUMNS} for r in grid(comm)]
    j = verdict("update-cost", old)
    assert j.verdict == UNTESTABLE and "not scored: the table has no bytes_to_99 column" in j.text
    # ... and so has one whose reader filled the missing columns with nulls
    filled = [r | dict.fromkeys(NEW_COLUMNS) for r in old]
    assert "not scored: the table has no bytes_to_99 column" in verdict("update-cost", filled).text


def test_a_missing_strategy_or_curves_make_a_claim_untestable():
    rows = [r for r in grid(lambda s, i: {}) if r["strategy"] != "memory-greedy-v1"]
    assert "the table lacks memory-greedy" in verdict("first-third", rows).text
    j = verdict("initial-iterations", grid(lambda s, i: {}))
    assert j.verdict == UNTESTABLE and "needs curves.parquet" in j.text


def test_curve_claims_read_the_per_tick_coverage():
    rows = grid(lambda s, i: {"ticks_to_99": 150 if s == "commrl" else 300})
    curves = []
    for r in rows:
        lead = 0.04 if r["strategy"] == "dfs-v1" else 0.0
        for t, v in ((0, 0.02), (5, 0.08 + lead), (15, 0.15 + lead), (25, 0.5), (40, 0.7)):
            curves.append({"episode": r["episode"], "strategy": r["strategy"], "tick": t, "coverage": v,
                           "overlap": 0.0})
    frame = Frame(rows, curves, "t")
    # coverage at tick 10 is the value of tick 5 (the last at or before it); at 20 that of tick 15
    assert frame.rows[0]["coverage_at_10"] == pytest.approx(0.12) and frame.rows[0]["coverage_at_20"] == 0.19
    assert frame.rows[0]["t50_to_99"] == 300 - 25
    assert judge(claim("initial-iterations"), frame).verdict == HOLDS
    assert judge(claim("second-half"), frame).verdict == HOLDS


def test_the_bootstrap_changes_the_intervals_not_the_means():
    rows = grid(lambda s, i: {"ticks_to_33": (20 if s == "dfs" else 40) + NOISE[i]})
    t, boot = verdict("first-third", rows, ci="t"), verdict("first-third", rows, ci="bootstrap")
    assert t.verdict == boot.verdict == HOLDS
    assert t.text != boot.text and "dfs 20.0 [" in boot.text


# ------------------------------------------------------------------------------------------------ report

def coverage_table(horizon="coverage") -> list[dict]:
    return grid(lambda s, i: {"ticks_to_99": {"dfs": 300, "memory-greedy": 250, "commrl": 200}[s] + NOISE[i]},
                horizon=horizon) + [row("frontier", m, seed, horizon=horizon)
                                    for m in ("m1", "m2", "m3", "m4", "m5", "m6") for seed in (1, 2)]


@pytest.mark.parametrize("engine,needle", [
    ("runtime", "Engine: `runtime` (the multi-process runtime over Zenoh)."),
    ("sim", "Engine: `sim` (the in-process simulator)."),
    ("dask:tcp://10.0.0.1:8786", "Engine: `dask:tcp://10.0.0.1:8786` (episodes distributed by Dask)."),
    (None, "Engine: not recorded in sweep.json"),
])
def test_the_header_names_the_engine(tmp_path, engine, needle):
    meta = {"command": "python -m experiments.coverage", **({"engine": engine} if engine else {})}
    text = build_report(coverage_table(), None, tmp_path, meta).read_text()
    assert needle in text.splitlines()[2]


def test_report_numbers_have_intervals_and_n(tmp_path):
    rows = coverage_table()
    text = build_report(rows, None, tmp_path, None).read_text()
    mazes = [f"m{k}-0123" for k in range(1, 7) for _ in (1, 2)]
    dfs_t99 = S.cluster_bootstrap([300 + x for x in NOISE], mazes).fmt(1)  # the default: over mazes
    assert re.search(rf"\| dfs-v1 \| 6x2 \| [^|]+ \| [^|]+ \| {re.escape(dfs_t99)}; med 300 \| 0 \|", text)
    diff = S.paired([300 + x for x in NOISE], [200 + x for x in NOISE], mazes)
    assert f"{diff.diff.fmt(1, signed=True)}, {diff.fmt_p()}, n=12" in text  # dfs - commrl, paired
    assert "| frontier-v1 (extra) | 6x2 |" in text and "frontier-v1 (extra baseline" not in text
    assert "cluster (maze-level) percentile bootstrap" in text and "Wilcoxon signed-rank" in text
    assert "not testable with this table: rerun with --fixed-horizon" in text
    assert "## Communication" in text and "bytes to 99%" in text
    for name in FIGURES["coverage"]:
        assert f"figures/{name}" in text


def test_an_older_table_without_the_new_columns_still_renders(tmp_path):
    old = [{k: v for k, v in r.items() if k not in NEW_COLUMNS} for r in coverage_table()]
    text = build_report(old, None, tmp_path, None).read_text()
    assert "not scored: the table has no bytes_to_99 column" in text
    assert "| n/s | n/s |" in text  # bytes and messages to 99% in the communication table
    assert "an episode ends at 99% coverage" in text  # a missing horizon reads as "coverage"
    for name in FIGURES["coverage"]:
        assert (tmp_path / "figures" / name).read_bytes()[:8] == PNG


@pytest.mark.parametrize("sweep", ["coverage", "loss", "range"])
@pytest.mark.parametrize("horizon", ["coverage", "fixed"])
def test_figures_render_from_a_constructed_table(tmp_path, sweep, horizon):
    levels = {"coverage": [0.0], "loss": [0.01, 0.05, 0.1], "range": [500.0, 1000.0, 1500.0]}[sweep]
    rows = []
    for v in levels:
        kw = {"loss": v} if sweep == "loss" else {"range_": v} if sweep == "range" else {}
        rows += grid(lambda s, i: {"ticks_to_99": 200 + 10 * i, "overlap": 0.1 * (i % 3)}, sweep=sweep,
                     horizon=horizon, **kw)
    curves = [{"episode": r["episode"], "strategy": r["strategy"], "tick": t, "coverage": min(1.0, t / 250),
               "overlap": 0.0} for r in rows for t in range(0, 260, 10)]
    paths = make_figures(rows, curves, tmp_path, "t")
    assert [p.name for p in paths] == list(FIGURES[sweep])
    for p in paths:
        assert p.read_bytes()[:8] == PNG and p.stat().st_size > 20_000, p


def test_bootstrap_reports_are_reproducible_and_say_so(tmp_path):
    a = build_report(coverage_table("fixed"), None, tmp_path / "a", None, ci="bootstrap").read_text()
    b = build_report(coverage_table("fixed"), None, tmp_path / "b", None, ci="bootstrap").read_text()
    assert a == b and "stratified (by maze) percentile bootstrap" in a


def test_build_report_refuses_mixed_sweeps_and_unknown_intervals(tmp_path):
    with pytest.raises(ValueError, match="mixes sweeps"):
        build_report(coverage_table() + grid(lambda s, i: {}, sweep="loss"), None, tmp_path, None)
    with pytest.raises(ValueError, match="ci"):
        build_report(coverage_table(), None, tmp_path, None, ci="jackknife")
    assert "empty" in build_report([], None, tmp_path, None).read_text()


def test_the_command_regenerates_the_report_from_csv_and_parquet(tmp_path, capsys):
    rows = coverage_table()
    for name, write in (("csv", write_csv), ("parquet", write_parquet)):
        d = tmp_path / name
        d.mkdir()
        write(d / f"table.{name}", rows)  # common's writers: the earlier columns (the new ones come with them)
        (d / "sweep.json").write_text(json.dumps({"engine": "sim", "command": "x"}))
        assert main(["--table", str(d / f"table.{name}")]) == 0
        assert "wrote" in capsys.readouterr().out
    assert read_table(tmp_path / "csv" / "table.csv") == read_table(tmp_path / "parquet" / "table.parquet")
    assert (tmp_path / "csv" / "report.md").read_text() == (tmp_path / "parquet" / "report.md").read_text()
    assert "Engine: `sim`" in (tmp_path / "csv" / "report.md").read_text()


@pytest.mark.e2e
@pytest.mark.parametrize("args,needle", [
    (["--table", "/nonexistent/table.parquet"], "--table"),
    (["--table", "TABLE", "--ci", "jackknife"], "--ci"),
    (["--table", "JUNK"], "cannot read"),
])
def test_bad_report_arguments_exit_2_with_one_line(tmp_path, args, needle):
    write_csv(tmp_path / "table.csv", coverage_table())
    (tmp_path / "junk.parquet").write_text("not parquet")
    args = [str(tmp_path / "table.csv") if a == "TABLE" else str(tmp_path / "junk.parquet") if a == "JUNK"
            else a for a in args]
    p = subprocess.run([sys.executable, "-m", "experiments.report", *args], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert needle in lines[0]


# ------------------------------------------------- every claim on simulated episodes (from test_experiments)

def sim_rows(sweep: str, losses=(0.0,), mazes=("2013japan", "2015apec"), max_ticks=1000, fixed=False):
    """Rows of the simulator's episodes (fast; equal to the runtime's), with the newer columns filled in
    from the per-tick metrics as the sweep will (bytes and messages to the tick that reached 99%)."""
    from swarm.config import resolve_run
    from swarm.sim import run_config
    from world.maze import load_maze

    rows, curves = [], []
    for name in mazes:
        m = load_maze(name)
        for sid in ("dfs-v1", "memory-greedy-v1", "commrl-v1", "frontier-v1"):
            for loss in losses:
                ep = Episode(resolve_run(m, sid, loss=loss, max_ticks=max_ticks, stop_on_coverage=not fixed))
                res = run_config(ep.config, m)
                end = "coverage" if res.summary["ticks_to_99"] is not None else "max-ticks"
                s = res.summary | {"maze": name, "wall_s": 0.1, "end": end}
                key = ep.key
                curve = [{"episode": key, "strategy": sid, "tick": r["tick"], "coverage": r["coverage"],
                          "overlap": r["overlap"], "bytes_tx": r["bytes_tx"], "msgs_tx": r["msgs_tx"]}
                         for r in res.rows]
                r = table_row(sweep, ep, s, {"episode_s": 1.0}, curve) | {"episode": key}
                t99 = r["ticks_to_99"]
                upto = [x for x in res.rows if t99 is not None and x["tick"] <= t99]
                r |= {"horizon": "fixed" if fixed else "coverage", "strategy_id": sid, "params": "{}",
                      "bytes_to_99": sum(x["bytes_tx"] for x in upto) if t99 is not None else None,
                      "msgs_to_99": sum(x["msgs_tx"] for x in upto) if t99 is not None else None}
                rows.append(r)
                curves += curve
    return rows, curves


def test_report_on_all_paper_strategies(tmp_path):
    """Every claim is testable on the paper's three strategies given both horizons and the curves."""
    rows, curves = sim_rows("coverage")
    frows, fcurves = sim_rows("coverage", fixed=True)
    frame = Frame(rows + frows, curves + fcurves)
    judged = [judge(c, frame) for c in claims_for("coverage")]
    assert len(judged) == 13 and all(j.verdict != UNTESTABLE for j in judged), [
        (j.claim.id, j.text) for j in judged if j.verdict == UNTESTABLE]
    build_report(rows, curves, tmp_path, None)
    text = (tmp_path / "report.md").read_text()
    assert "DFS takes approx. 100" in text and "| commrl-v1 |" in text
    for f in FIGURES["coverage"]:
        assert (tmp_path / "figures" / f).read_bytes()[:8] == PNG
    rows, curves = sim_rows("loss", losses=(0.01, 0.1), mazes=("2013japan",), max_ticks=400, fixed=True)
    judged = [judge(c, Frame(rows, curves)) for c in claims_for("loss")]
    assert len(judged) == 9 and all(j.verdict != UNTESTABLE for j in judged), [
        (j.claim.id, j.text) for j in judged if j.verdict == UNTESTABLE]
    rows = [r | {"sweep": "range", "range": 500.0 if r["loss"] == 0.1 else 1500.0, "loss": 0.0} for r in rows]
    judged = [judge(c, Frame(rows)) for c in claims_for("range")]
    assert len(judged) == 10 and all(j.verdict != UNTESTABLE for j in judged)
