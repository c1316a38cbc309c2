"""Parameters, the switches of the ablations, learning that matters, and trained-policy files.

In-process (swarm.sim) except the two command-line checks and the run of a trained policy through the real
multi-process runtime.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgpack
import numpy as np
import pytest

from swarm import conformance
from swarm.config import ConfigError, resolve_run
from swarm.robot.strategies import commrl, load, strategy_label
from swarm.robot.strategies import policy_file as policy
from swarm.robot.strategy import StrategyError, check_params
from swarm.sim import simulate
from tests.conftest import REPO, run_swarm
from world.maze import PAPER_MAZES, load_maze, training_mazes

BUILTINS = ["dfs", "memory-greedy", "commrl", "frontier"]


# -- parameters ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_declares_share_walls_on_by_default(name: str) -> None:
    cls = load(name)
    assert cls.PARAMS["share_walls"].type is bool and cls.PARAMS["share_walls"].default is True
    assert strategy_label(cls, {}) == cls.id  # all defaults: the bare id


def test_parameters_are_typed_and_checked() -> None:
    cls = load("commrl")
    p = check_params(cls, {"share_q": "false", "sweeps": "6", "gamma": 0.9})
    assert p["share_q"] is False and p["sweeps"] == 6 and p["gamma"] == 0.9 and p["share_walls"] is True
    assert strategy_label(cls, {"share_q": "off", "sweeps": "6"}) == "commrl-v2[share_q=false,sweeps=6]"
    for bad in ({"nope": "1"}, {"share_q": "maybe"}, {"sweeps": "-1"}, {"sweeps": "1.5"}, {"alpha": "2"},
                {"gamma": "nan"}, {"policy": 3}):
        with pytest.raises(StrategyError):
            check_params(cls, bad)
    with pytest.raises(StrategyError, match="unknown parameter nope"):
        check_params(load("dfs"), {"nope": 1})


@pytest.mark.e2e
@pytest.mark.parametrize("param", ["nope=1", "share_q=perhaps", "policy=/nonexistent/policy.json"])
def test_run_cli_rejects_a_bad_parameter_with_one_line(param: str) -> None:
    p = subprocess.run([sys.executable, "-m", "swarm.run", "--maze", "2013japan", "--strategy", "commrl",
                        "--param", param, "--out", "/nonexistent/never-made"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and param.split("=")[0] in lines[0], p.stderr


# -- learning that matters -----------------------------------------------------------------------------------

def test_memory_greedy_learning_changes_its_choices() -> None:
    """With its update off (learn=false) memory-greedy moves differently on at least 15 of the 17 paper mazes
    (seed 1; measured: 17 of 17, and 170 of 170 over seeds 1..10 in the ablation)."""
    differ = 0
    for m in PAPER_MAZES:
        maze = load_maze(m)
        full = simulate(maze, "memory-greedy", seed=1, max_ticks=300)
        off = simulate(maze, "memory-greedy", seed=1, max_ticks=300, params={"learn": False})
        differ += full.trajectories != off.trajectories
    assert differ >= 15, differ


def test_memory_greedy_without_learning_keeps_q_at_zero() -> None:
    res = simulate(load_maze("2013japan"), "memory-greedy", seed=1, max_ticks=50, params={"learn": False})
    for a in res.agents:
        q = a.strategy.Q
        assert not np.any(q[a.strategy.model.legal])  # every learnable entry untouched


def _mark_from(sender_params: dict, x: int, y: int, walls: int) -> bytes:
    """The message a commrl robot at (x, y) sends after sensing ``walls``."""
    s = commrl.CommRL(1, 4, 16, 16, np.random.default_rng(0), sender_params)
    s.observe(0, x, y, walls)
    _, out = s.decide(0, x, y)
    return msgpack.packb(out[0][1], use_bin_type=True)


def test_commrl_share_q_merges_values_and_intent_only_when_on() -> None:
    from world.maze import E, N, W

    payload = msgpack.unpackb(_mark_from({}, 5, 5, N | W | E), raw=False)  # only SOUTH open: a clear intent
    for share_q in (True, False):
        r = commrl.CommRL(0, 4, 16, 16, np.random.default_rng(0), {"share_q": share_q})
        r.observe(0, 0, 0, N | W | E)
        before = r.Q.copy()
        r.receive(1, payload)
        s = 5 * 16 + 5
        assert r.map.sensed[5, 5]  # walls arrive with the default share_walls either way
        assert (1 in r._intents) == share_q
        assert (not np.array_equal(r.Q[s], before[s])) == share_q


def test_commrl_received_q_values_change_results() -> None:
    """share_q=false changes the episodes; without shared walls (where received Q-values are the only news of
    teammates' ground) it costs time: paired over the 17 paper mazes, seed 1, the mean ticks to 99% is higher
    (measured in the ablation, 170 episodes: docs/strategies.md)."""
    full, off = [], []
    for m in PAPER_MAZES:
        maze = load_maze(m)
        a = simulate(maze, "commrl", seed=1, params={"share_walls": False})
        b = simulate(maze, "commrl", seed=1, params={"share_walls": False, "share_q": False})
        full.append(a.summary["ticks_to_99"] or 1000)
        off.append(b.summary["ticks_to_99"] or 1000)
    assert sum(a != b for a, b in zip(full, off)) >= 15
    assert np.mean(off) > np.mean(full)


# -- share_walls: message content and size ------------------------------------------------------------------

@pytest.mark.parametrize("name, with_walls, without", [("dfs", 4, 3), ("memory-greedy", 4, 3),
                                                      ("frontier", 7, 6), ("commrl", 15, 15)])
def test_share_walls_sets_what_the_message_carries(name: str, with_walls: int, without: int) -> None:
    maze = load_maze("2013japan")
    for share, size in ((True, with_walls), (False, without)):
        res = simulate(maze, name, seed=1, max_ticks=40, params={"share_walls": share})
        sizes = {r["bytes_tx"] / r["msgs_tx"] for r in res.rows[1:] if r["msgs_tx"]}
        assert sizes == {float(size)}, (share, sizes)
        # Receivers know the walls of the cells teammates reported only with share_walls.
        s0 = res.agents[0].strategy
        mates = s0.map.visited & ~s0.map.own
        assert mates.any()
        assert bool(s0.map.sensed[mates].all()) == share
        assert share or not s0.map.sensed[mates].any()


def test_commrl_message_without_walls_hides_them() -> None:
    from world.maze import N, W

    x, y, mark, q = commrl.decode(msgpack.unpackb(_mark_from({"share_walls": False}, 5, 5, N | W), raw=False))
    assert (x, y, mark) == (5, 5, commrl.EXPLORED_NO_WALLS) and all(np.isfinite(q))  # on the grid: no -inf
    x, y, mark, q = commrl.decode(msgpack.unpackb(_mark_from({}, 5, 5, N | W), raw=False))
    assert mark == commrl.EXPLORED and q[0] == -np.inf and q[3] == -np.inf and np.isfinite(q[1:3]).all()


# -- determinism of every built-in with every switch ---------------------------------------------------------

SWITCHES = [("dfs", {"share_walls": False}), ("memory-greedy", {"share_walls": False}),
            ("memory-greedy", {"learn": False}), ("commrl", {"share_q": False}),
            ("commrl", {"share_walls": False}), ("commrl", {"share_walls": False, "share_q": False}),
            ("frontier", {"share_walls": False})]


@pytest.mark.parametrize("loss", [0.0, 0.1])
@pytest.mark.parametrize("name, params", SWITCHES, ids=[f"{n}-{p}" for n, p in SWITCHES])
def test_every_switch_is_deterministic(name: str, params: dict, loss: float) -> None:
    rep = conformance.check_strategy(name, "2015apec", loss=loss, seed=3, max_ticks=400, params=params)
    assert rep.no_wall_moves and rep.deterministic, str(rep)
    if not (name == "memory-greedy" and not params.get("learn", True)):  # a random walk need not finish
        assert rep.reached_99, str(rep)


# -- trained policies ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    from experiments import train

    out = tmp_path_factory.mktemp("train")
    doc, rows = train.train("commrl", training_mazes()[:2], episodes=4, seed=5, jobs=1)
    train.write_outputs(out, doc, rows)
    return out / "policy.json"


def test_training_writes_policy_curve_and_figure(trained: Path) -> None:
    doc = json.loads(trained.read_text())
    assert doc["strategy"] == "commrl-v2" and doc["sha256"] == policy.digest(doc)
    assert set(doc["weights"]) == set(commrl.POLICY_WEIGHTS)
    assert doc["training"]["episodes"] == 4 and doc["training"]["seed"] == 5
    assert all(m.startswith("train/") for m in doc["training"]["mazes"])
    rows = (trained.parent / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("episode,iteration,maze,seed,ticks_to_99") and len(rows) == 5
    assert (trained.parent / "curve.png").stat().st_size > 0


def test_training_is_deterministic(trained: Path) -> None:
    from experiments import train

    doc, _ = train.train("commrl", training_mazes()[:2], episodes=4, seed=5, jobs=2)
    assert doc["weights"] == json.loads(trained.read_text())["weights"]


def test_policy_round_trip(trained: Path) -> None:
    w = json.loads(trained.read_text())["weights"]
    cfg = resolve_run("2013japan", "commrl", params={"policy": str(trained)})
    digest = json.loads(trained.read_text())["sha256"][:12]  # bound to its content (policy.BIND)
    assert cfg.strategy_params["policy"] == f"{trained.resolve()}#sha256={digest}"
    assert cfg.strategy.startswith("commrl-v2[policy=")
    s = commrl.CommRL(0, 4, 16, 16, np.random.default_rng(0), {"policy": str(trained)})
    assert {k: s.params[k] for k in w} == w
    # The weights do what the same values given as parameters do.
    a = simulate(load_maze("2012japan-ef"), "commrl", seed=2, params={"policy": str(trained)})
    b = simulate(load_maze("2012japan-ef"), "commrl", seed=2, params=w)
    assert a.trajectories == b.trajectories


def _edited(src: Path, dst: Path, edit) -> Path:
    doc = json.loads(src.read_text())
    edit(doc)
    dst.write_text(json.dumps(doc))
    return dst


def test_bad_policy_files_are_one_line_errors(trained: Path, tmp_path: Path) -> None:
    def rehash(doc):
        doc["sha256"] = policy.digest(doc)

    cases = {
        "missing": (tmp_path / "nope.json", "cannot read"),
        "not json": (tmp_path / "x.json", "not JSON"),
        "format": (_edited(trained, tmp_path / "f.json", lambda d: d.update(format="x")), "not a mazeswarm"),
        "edited": (_edited(trained, tmp_path / "e.json", lambda d: d["weights"].update(kappa=9.0)), "sha256"),
        "strategy": (_edited(trained, tmp_path / "s.json", lambda d: (d.update(strategy="memory-greedy-v2"),
                                                                      rehash(d))), "trained for"),
        "weight": (_edited(trained, tmp_path / "w.json",
                           lambda d: (d["weights"].update(sweeps=3.0), rehash(d))), "no policy weight"),
        "bounds": (_edited(trained, tmp_path / "b.json",
                           lambda d: (d["weights"].update(kappa=-1.0), rehash(d))), "outside"),
    }
    (tmp_path / "x.json").write_text("{not json")
    for name, (path, why) in cases.items():
        with pytest.raises(ConfigError, match=why) as e:
            resolve_run("2013japan", "commrl", params={"policy": str(path)})
        assert "\n" not in str(e.value), name


@pytest.mark.e2e
def test_trained_policy_through_the_runtime_equals_the_simulator(trained: Path, tmp_path: Path) -> None:
    params = {"policy": str(trained)}
    s = run_swarm(tmp_path, maze="2012japan-ef", strategy="commrl", params=params, loss=0.05, seed=4,
                  record=False)
    sim = simulate(load_maze("2012japan-ef"), "commrl", loss=0.05, seed=4, params=params).summary
    for k in ("ticks", "ticks_to_33", "ticks_to_66", "ticks_to_99", "coverage", "overlap"):
        assert s[k] == sim[k], k
    assert s["comm"]["bytes_tx"] == sim["comm"]["bytes_tx"]
    cfg = json.loads((tmp_path / "config.json").read_text())
    digest = json.loads(trained.read_text())["sha256"][:12]  # bound to its content (policy.BIND)
    assert cfg["strategy_params"]["policy"] == f"{trained.resolve()}#sha256={digest}"


def test_commrl_v2_without_intent_is_v1() -> None:
    """With intent=0, commrl-v2 moves exactly as commrl-v1 (the first version stays reproducible)."""
    for maze, loss in (("2013japan", 0.0), ("2015apec", 0.1)):
        a = simulate(load_maze(maze), "commrl-v1", loss=loss, seed=3)
        b = simulate(load_maze(maze), "commrl", loss=loss, seed=3, params={"intent": 0.0})
        assert a.trajectories == b.trajectories and a.rows == b.rows


def test_dfs_v2_moves_as_v1() -> None:
    a = simulate(load_maze("2015apec"), "dfs-v1", loss=0.1, seed=3)
    b = simulate(load_maze("2015apec"), "dfs-v2", loss=0.1, seed=3)
    assert a.trajectories == b.trajectories
    assert b.summary["comm"]["bytes_tx"] == a.summary["comm"]["bytes_tx"] * 4 // 3  # 4 bytes instead of 3


def test_training_mazes_are_shipped_and_disjoint_from_the_paper_mazes() -> None:
    names = training_mazes()
    assert len(names) == 32 and all(n.startswith("train/") for n in names)
    paper = {load_maze(m).walls.tobytes() for m in PAPER_MAZES}
    for n in names:
        mz = load_maze(n)
        assert (mz.width, mz.height) == (16, 16) and mz.source == f"package:world/mazes/{n}.txt"
        assert mz.walls.tobytes() not in paper


# -- the ablation and training commands ----------------------------------------------------------------------

def test_ablation_table_pairs_variants_with_the_full_strategy() -> None:
    from experiments import ablation

    names = ("dfs-v2", "dfs-v2:share_walls=false", "commrl", "commrl:sweeps=1")
    variants = [ablation.Variant.parse(v) for v in names]
    grid = ablation.run_grid(variants, ["2013japan", "2015apec"], [1, 2], [0.0], robots=4, max_ticks=1000,
                             jobs=1)
    strata = ["2013japan", "2013japan", "2015apec", "2015apec"]  # the outcomes' order: maze, then seed
    text = ablation.table(grid, 1000, strata)
    rows = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines()[2:]}
    assert set(rows) == {"dfs-v2", "dfs-v2:share_walls=false", "commrl", "commrl:sweeps=1"}
    no_walls = rows["dfs-v2:share_walls=false"]
    assert "| 0/4 |" in no_walls and "+0.0 [+0.0, +0.0]" in no_walls
    full = [o.t99 for o in grid[(variants[2], 0.0)]]
    one = [o.t99 for o in grid[(variants[3], 0.0)]]
    d = ablation.paired(one, full, strata)  # experiments.stats.paired: intervals over mazes
    assert d.diff.mean == pytest.approx(np.mean(np.subtract(one, full))) and d.diff.lo <= d.diff.mean <= d.diff.hi
    assert 0 <= d.p <= 1 and d.diff.fmt(1, signed=True) in rows["commrl:sweeps=1"]


@pytest.mark.parametrize("argv, why", [
    (["experiments.ablation", "--variants", "commrl:nope=1"], "unknown parameter nope"),
    (["experiments.ablation", "--seeds", "x"], "is not a seed, A-B or A,B,C"),
    (["experiments.train", "--strategy", "dfs", "--out", "/nonexistent/x"], "cannot be trained"),
    (["experiments.train", "--strategy", "commrl", "--mazes", "nope", "--out", "/nonexistent/x"],
     "unknown maze"),
    (["experiments.train", "--strategy", "commrl", "--batch", "3", "--out", "/nonexistent/x"], "batch"),
])
def test_ablation_and_train_reject_bad_input_with_one_line(argv: list[str], why: str, capsys) -> None:
    import importlib

    mod = importlib.import_module(argv[0])
    with pytest.raises(SystemExit) as e:
        mod.main(argv[1:])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0], err
