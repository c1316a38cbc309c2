"""experiments.tune: what is tuned, on what, with which budget, and what the record says."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from experiments import tune
from swarm.robot.strategies import load
from swarm.robot.strategy import Param
from tests.conftest import REPO
from world.mazesets import set_of


def test_switches_and_files_are_never_tuned() -> None:
    names = set(tune.tunable(load("commrl-v2")))
    assert not names & {"share_walls", "share_q", "policy", "planner"}
    assert {"alpha", "sweeps", "kappa", "intent", "escape_after"} <= names
    assert set(tune.tunable(load("dfs-v3"))) == {"skip_after", "escape_after", "avoid_ticks", "patience"}
    assert not tune.tunable(load("idle-v1"))


@pytest.mark.parametrize("param, expected", [
    (Param(float, 0.5, lo=0.0, hi=1.0), (0.125, 1.0)),  # x4 clipped to the declared bound
    (Param(float, -0.5, lo=-100, hi=100), (-2.0, -0.125)),  # one sign: a factor 4 either way
    (Param(float, 0.0, lo=0.0, hi=100), (0.0, 1.0)),  # zero default: [-1, 1] clipped
    (Param(int, 1, lo=1, hi=64), (1.0, 4.0)),  # ints: at least default +- 2, clipped
    (Param(int, 12, lo=0, hi=1000), (3.0, 48.0)),
])
def test_search_ranges(param: Param, expected: tuple[float, float]) -> None:
    assert tune.search_range(param) == expected


def test_decoded_points_stay_in_range_and_typed() -> None:
    params = tune.tunable(load("commrl-v2"))
    rng = np.random.default_rng(0)
    for u in [np.zeros(len(params)), np.ones(len(params)), *rng.random((50, len(params)))]:
        vals = tune.decode(u, params)
        for n, v in vals.items():
            lo, hi = tune.search_range(params[n])
            assert lo <= v <= hi and type(v) is params[n].type, (n, v)


def test_plan_uses_training_mazes_and_seeds_from_1000() -> None:
    pairs = tune.plan(tune.training_mazes(), 40, 3)
    assert all(set_of(m) == "train" and 1000 <= s < 1_000_000 for m, s in pairs)
    assert len({m for m, _ in pairs}) == len(tune.training_mazes())  # distinct mazes before any repeats
    assert pairs == tune.plan(tune.training_mazes(), 40, 3)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "experiments.tune", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("args, word", [
    (["--strategy", "dfs-v3", "--budget", "16", "--out", "OUT", "--mazes", "2013japan"], "not a training maze"),
    (["--strategy", "dfs-v3", "--budget", "8", "--episodes", "8", "--out", "OUT"], "at least 2 trials"),
    (["--strategy", "idle-v1", "--budget", "16", "--out", "OUT"], "no free numeric constants"),
    (["--strategy", "dfs-v3", "--out", "OUT"], "--budget"),
    (["--strategy", "no-such-v9", "--budget", "16", "--out", "OUT"], "no-such"),
])
def test_bad_requests_are_one_line_errors(args: list[str], word: str, tmp_path) -> None:
    p = _cli(*[str(tmp_path / "o") if a == "OUT" else a for a in args])
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and lines[-1].startswith("python -m experiments.tune: error:") and word in lines[-1], \
        p.stderr
    assert not (tmp_path / "o" / "record.json").exists()


def test_list_names_the_constants_and_runs_nothing() -> None:
    p = _cli("--strategy", "frontier-v1", "--list")
    assert p.returncode == 0
    assert "beta\tfloat\tdefault 0.1\trange [0.025, 0.4]" in p.stdout
    assert p.stdout.strip().splitlines()[-1] == "not tuned: comm, heartbeat, price, repeat, share_intent, share_walls"


def test_record_names_what_it_saw_and_does_not_depend_on_jobs(tmp_path) -> None:
    out = tmp_path / "t"
    p = _cli("--strategy", "dfs-v3", "--budget", "6", "--episodes", "2", "--max-ticks", "400", "--seed", "5",
             "--jobs", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    rec = json.loads((out / "record.json").read_text())
    assert rec["strategy"] == "dfs-v3" and rec["trials"] == 3 and rec["budget_episodes"] == 6
    assert rec["optimiser_seed"] == 5 and "Sobol" in rec["optimiser"]
    assert rec["rows"][0]["params"] == {n: q.default for n, q in tune.tunable(load("dfs-v3")).items()}
    assert all(set_of(m) == "train" for m in rec["mazes"]) and all(s >= 1000 for s in rec["seeds"])
    for r in rec["rows"]:
        assert len(r["ticks_to_99"]) == 2
        capped = [400 if t is None else min(t, 400) for t in r["ticks_to_99"]]
        assert r["rmst_99"] == pytest.approx(np.mean(capped)) and r["never_99"] == r["ticks_to_99"].count(None)
    best = min(rec["rows"], key=lambda r: (r["rmst_99"], r["trial"]))
    assert rec["winner"]["trial"] == best["trial"]
    text = (out / "tuning.md").read_text()
    assert rec["command"] in text and all(m in text for m in rec["mazes"])
    again = tune.tune("dfs-v3", 6, 5, episodes=2, max_ticks=400, jobs=1)
    assert again["rows"] == rec["rows"] and again["winner"] == rec["winner"]


@pytest.mark.parametrize("sid", sorted(n for n, spec in __import__("swarm.robot.strategies", fromlist=["BUILTIN"])
                                       .BUILTIN.items() if spec.startswith("swarm.robot.strategies.tuned:")))
def test_each_tuned_preset_is_its_records_winner_on_its_base(sid: str) -> None:
    """A tuned id is its base with the defaults of its committed tuning record's winner, and nothing else."""
    cls, base = load(sid), load(load(sid).BASE)
    assert issubclass(cls, base) and cls.id != base.id
    rec = json.loads((REPO / "experiments" / "tuning" / f"{base.id}.json").read_text())
    assert rec["strategy"] == base.id and rec["winner"]["changed"]
    assert rec["winner"]["rmst_99"] < rec["defaults_rmst_99"]  # better on its training episodes
    defaults = {n: p.default for n, p in cls.PARAMS.items()}
    assert {n: defaults[n] for n in rec["winner"]["params"]} == rec["winner"]["params"]
    assert {n: p.default for n, p in base.PARAMS.items() if n not in rec["winner"]["params"]} == \
        {n: v for n, v in defaults.items() if n not in rec["winner"]["params"]}


def test_compare_pairs_tuned_ids_with_their_bases_on_censored_times() -> None:
    rows = []
    for maze in ("m1", "m2", "m3"):
        for seed in (1, 2):
            rows.append({"strategy": "dfs-v3", "maze_id": maze, "seed": seed, "loss": 0.0, "ticks_to_99": 100})
            t = None if (maze, seed) == ("m1", 1) else 90  # never reached: 1000 (the horizon), not left out
            rows.append({"strategy": "dfs-tuned-v1", "maze_id": maze, "seed": seed, "loss": 0.0, "ticks_to_99": t})
    rows.append({"strategy": "frontier-tuned-v1", "maze_id": "m1", "seed": 1, "loss": 0.0, "ticks_to_99": 5})
    text = tune.compare(rows, 1000)
    lines = text.splitlines()
    assert len(lines) == 3  # frontier-tuned-v1's base is not in the table: no row
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[:5] == ["dfs-tuned-v1", "dfs-v3", "6", "3", "1 / 0"]
    assert cells[5].startswith(f"+{(900 - 10 * 5) / 6:.1f} [")  # mean of +900 and five -10s
