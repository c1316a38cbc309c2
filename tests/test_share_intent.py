"""share_intent (swarm.robot.intent): every built-in that plans can announce its target; receivers prefer the
cells no teammate of lower id claims; the defaults keep every id's messages and records; the strategy table's
equal-information flag and compute column."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from experiments.tables import read_table
from swarm.conformance import check_strategy
from swarm.grid import BROADCAST, EAST, WEST, N, S
from swarm.protocol import Observation
from swarm.robot import intent
from swarm.robot.agent import Agent
from swarm.robot.strategies import load, names
from swarm.robot.strategies.commrl import encode, encode_target
from swarm.robot.strategy import check_params
from swarm.sim import simulate
from tests.conftest import REPO

#: Every built-in that declares share_intent, and its default.
DECLARING = {n: load(n).PARAMS["share_intent"].default for n in names() if "share_intent" in load(n).PARAMS}
#: Built-ins that plan but do not declare it: marl-v1 (its network's observation has no teammates' targets:
#: it would need another observation and retraining), memory-greedy-v1 (frozen first version), reference-v1
#: (plays a precomputed plan), idle-v1 (does nothing).
NOT_DECLARING = {"idle-v1", "marl-v1", "memory-greedy-v1", "reference-v1"}


def pack(msg) -> bytes:
    return msgpack.packb(msg, use_bin_type=True)


def test_which_builtins_declare_share_intent_and_their_defaults() -> None:
    assert set(names()) - set(DECLARING) == NOT_DECLARING
    # on where the method already sends a target (the ablation is share_intent=false), off elsewhere
    on = {n for n, d in DECLARING.items() if d}
    assert on == {"frontier-v1", "frontier-tuned-v1", "utility-v1", "auction-v1", "auction-tuned-v1"}


@pytest.mark.parametrize("strategy", sorted(DECLARING))
def test_defaults_record_nothing_new(strategy: str) -> None:
    """At its default share_intent is left out of records, so every existing label and episode key holds."""
    cls = load(strategy)
    assert "share_intent" not in check_params(cls, {})
    flipped = not cls.PARAMS["share_intent"].default
    assert check_params(cls, {"share_intent": flipped})["share_intent"] is flipped


# -- conformance with the switch flipped (the sim engine; the runtime engine below) ---------------------------

@pytest.mark.parametrize("maze,loss", [("2013japan", 0.1), ("2011minos", 0.0)])
@pytest.mark.parametrize("strategy", sorted(DECLARING))
def test_conformance_with_share_intent_flipped(strategy: str, maze: str, loss: float) -> None:
    flipped = not DECLARING[strategy]
    rep = check_strategy(strategy, maze, loss, seed=1, params={"share_intent": flipped})
    assert rep.ok, str(rep)


@pytest.mark.parametrize("strategy", ["dfs-v3", "nearest-v1", "commrl-v2", "memory-greedy-v2"])
def test_share_intent_composes_with_comm_event_and_a_team(strategy: str) -> None:
    rep = check_strategy(strategy, "2013japan", 0.05, seed=2, params={"share_intent": True, "comm": "event"})
    assert rep.ok, str(rep)
    team = REPO / "examples" / "teams" / "mixed.toml"
    res = simulate("2013japan", strategy, loss=0.05, params={"share_intent": True}, team=str(team))
    assert res.summary["ticks_to_99"] is not None


@pytest.mark.e2e
def test_the_runtime_engine_plays_share_intent_as_the_simulator(tmp_path) -> None:
    """Real robot processes over Zenoh give the simulator's table, every message form with intent."""
    import subprocess
    import sys

    def sweep(engine: str, strategies: str, value: str) -> list[dict]:
        out = tmp_path / f"{engine}-{value}"
        p = subprocess.run([sys.executable, "-m", "experiments.loss_sweep", "--mazes", "2013japan", "--strategies",
                            strategies, "--losses", "0.1", "--seeds", "1", "--max-ticks", "150", "--param",
                            f"share_intent={value}", "--engine", engine, "--jobs", "2", "--out", str(out)],
                           cwd=REPO, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, p.stderr[-2000:]
        from experiments.tables import TIMING_COLUMNS

        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_table(out / "table.parquet")]

    for strategies, value in (("dfs-v3,memory-greedy,commrl,minpos", "true"), ("utility,auction", "false")):
        sim = sweep("sim", strategies, value)
        assert sim == sweep("runtime", strategies, value)
        assert all(f"share_intent={value}" in r["strategy"] for r in sim)


# -- the wire ------------------------------------------------------------------------------------------------

def _first(strategy: str, params: dict) -> tuple[bytes, Agent]:
    agent = Agent(1, 4, 16, 16, strategy, seed=1, params=params)
    _, out = agent.step(Observation(t=0, robot=1, x=5, y=5, walls=N | S, width=16, height=16, n_robots=4), [])
    assert len(out) == 1 and out[0][0] == BROADCAST
    return out[0][1], agent


@pytest.mark.parametrize("strategy", sorted(DECLARING))
def test_message_with_and_without_intent(strategy: str) -> None:
    """The bytes per robot per tick: [x, y, walls] 4 (with the target 7); commrl's record 15 (19)."""
    off, _ = _first(strategy, {"share_intent": False, "share_walls": True})
    on, agent = _first(strategy, {"share_intent": True, "share_walls": True})
    if strategy.startswith("commrl"):
        assert (len(off), len(on)) == (15, 19)
        assert on[2:15] == off[2:15]  # the record as before, then the target
        return
    assert (len(off), len(on)) == (4, 7)
    cell = msgpack.unpackb(off)
    assert cell == [5, 5, N | S]
    msg = msgpack.unpackb(on)
    assert msg[:3] == cell and (msg[3], msg[4]) in ((4, 5), (6, 5)) and msg[5] >= 1
    assert agent.strategy.comm_intent([(BROADCAST, msg)]) == (msg[3], msg[4])


def _claim(strategy: str, cell: tuple[int, int]) -> bytes:
    """Robot 0's broadcast from (3, 3), no walls, claiming ``cell``."""
    if strategy.startswith("commrl"):
        q = np.zeros(4)
        return pack(encode_target(encode(3, 3, q, np.ones(4, dtype=bool)), cell))
    return pack([3, 3, 0, cell[0], cell[1], 2])


# The robot stands at (5, 5) in an east-west corridor; (4, 5) and (6, 5) are unexplored and equally near.
PLANNERS = ["dfs-v2", "dfs-v3", "dfs-tuned-v1", "nearest-v1", "minpos-v1", "memory-greedy-v2", "commrl-v2",
            "commrl-v1"]


@pytest.mark.parametrize("strategy", PLANNERS)
@pytest.mark.parametrize("claimed,expected", [((4, 5), EAST), ((6, 5), WEST)])
def test_a_receiver_avoids_a_target_a_lower_id_claims(strategy: str, claimed, expected) -> None:
    agent = Agent(1, 4, 16, 16, strategy, seed=1, params={"share_intent": True})
    obs = Observation(t=0, robot=1, x=5, y=5, walls=N | S, width=16, height=16, n_robots=4)
    move, out = agent.step(obs, [(0, _claim(strategy, claimed))])
    assert agent.received == 1 and agent.rejected == 0
    assert agent.strategy.targets[0][:2] == claimed
    assert move == expected
    # it announces the other cell
    if strategy.startswith("commrl"):
        assert out[0][1][-4:] == encode_target(b"", (5 + (1 if expected == EAST else -1), 5))
    else:
        assert tuple(msgpack.unpackb(out[0][1])[3:5]) == (5 + (1 if expected == EAST else -1), 5)


@pytest.mark.parametrize("strategy", PLANNERS)
def test_claims_bind_only_higher_ids(strategy: str) -> None:
    """Robot 0 plans as if robot 2 had claimed nothing (claims bind in id order)."""
    def first_move(inbox) -> int:
        agent = Agent(0, 4, 16, 16, strategy, seed=3, params={"share_intent": True})
        obs = Observation(t=0, robot=0, x=5, y=5, walls=N | S, width=16, height=16, n_robots=4)
        return agent.step(obs, inbox)[0]

    alone = first_move([])
    claimed = (5 + (1 if alone == EAST else -1), 5)  # robot 2 claims the cell robot 0 heads for
    msg = _claim(strategy, claimed)
    assert first_move([(2, msg)]) == alone


@pytest.mark.parametrize("strategy", ["dfs-v3", "nearest-v1", "memory-greedy-v2", "commrl-v2", "utility-v1"])
def test_packed_and_one_by_one_merges_agree(strategy: str) -> None:
    """The vectorised merge of a tick's intent messages leaves what receive() one by one leaves."""
    msgs = [(0, _claim(strategy, (4, 5))), (2, _claim(strategy, (9, 9)))]
    if not strategy.startswith("commrl"):
        msgs[1] = (2, pack([12, 1, 0, 9, 9, 5]))
    else:
        msgs[1] = (2, pack(encode_target(encode(12, 1, np.zeros(4), np.ones(4, dtype=bool)), (9, 9))))
    a = Agent(1, 4, 16, 16, strategy, seed=1, params={"share_intent": True}).strategy
    b = Agent(1, 4, 16, 16, strategy, seed=1, params={"share_intent": True}).strategy
    assert a.receive_packed(msgs)
    for src, p in msgs:
        b.receive(src, msgpack.unpackb(p))
    assert a.targets == b.targets and len(a.targets) == 2
    assert (a.map.visited == b.map.visited).all() and (a.map.walls == b.map.walls).all()


@pytest.mark.parametrize("strategy", ["dfs-v3", "nearest-v1", "memory-greedy-v2", "commrl-v2", "frontier-v1",
                                      "utility-v1", "auction-v1"])
def test_a_message_of_the_other_form_is_dropped_and_counted(strategy: str) -> None:
    """A robot accepts only its run's form: with share_intent off a target message is malformed, and on, a
    bare mark (or a record without the target) is."""
    for value in (False, True):
        agent = Agent(1, 4, 16, 16, strategy, seed=1, params={"share_intent": value})
        if strategy.startswith("commrl"):
            rec = encode(3, 3, np.zeros(4), np.ones(4, dtype=bool))
            other = pack(encode_target(rec, (4, 5)) if not value else rec)
        else:
            other = pack([3, 3, 0, 4, 5, 2] if not value else [3, 3, 0])
        obs = Observation(t=0, robot=1, x=5, y=5, walls=N | S, width=16, height=16, n_robots=4)
        agent.step(obs, [(0, other)])
        assert (agent.received, agent.rejected) == (0, 1)


def test_frontier_without_intent_sends_the_mark_and_knows_no_target() -> None:
    res = simulate("2013japan", "frontier", params={"share_intent": False}, max_ticks=60)
    assert all(a.strategy.targets == {} for a in res.agents)
    assert res.summary["comm"]["bytes_tx"] == 4 * res.summary["comm"]["msgs_tx"]


# -- the helper ----------------------------------------------------------------------------------------------

def test_claim_rules_on_a_constructed_map() -> None:
    s = load("nearest-v1")(2, 4, 16, 16, np.random.default_rng(0), {"share_intent": True})
    s.t = 10
    s.map.mark(7, 7)
    targets = {0: (1, 1, 3, 10), 1: (1, 1, 4, 9), 3: (2, 2, 1, 10), 4: (7, 7, 1, 10)}
    targets[5] = (3, 3, 1, 10 - intent.CLAIM_TICKS - 1)  # heard too long ago
    claims = intent.claimed(s, targets)
    # robot 3 has a higher id, robot 4's cell is explored, robot 5's claim lapsed; (1, 1) by the lowest id
    assert claims == {1 * 16 + 1: 0}
    cells = np.array([17, 18, 40])
    assert intent.prefer_unclaimed(cells, claims).tolist() == [18, 40]
    assert intent.prefer_unclaimed(np.array([17]), claims).tolist() == [17]  # all claimed: all of them
    goals = np.zeros(256, dtype=bool)
    goals[17] = True
    assert intent.prefer_unclaimed_mask(goals, claims).tolist() == goals.tolist()
    goals[40] = True
    assert np.flatnonzero(intent.prefer_unclaimed_mask(goals, claims)).tolist() == [40]
    assert intent.yields_to(s, claims, 17) and not intent.yields_to(s, claims, 18)
    assert intent.target_message([1, 2, 3], None, 5) == [1, 2, 3, -1, -1, -1]
    assert intent.target_message([1, 2], (4, 5), 6) == [1, 2, 4, 5, 6]


# -- the strategy table ---------------------------------------------------------------------------------------

def test_the_table_has_an_equal_information_flag_and_a_compute_column(tmp_path, capsys) -> None:
    from experiments.strategy_table import main

    out = tmp_path / "st"
    assert main(["--strategies", "dfs,frontier", "--mazes", "2013japan", "--seeds", "1", "--losses", "0",
                 "--jobs", "1", "--out", str(out), "--information", "both", "--compute-ticks", "30"]) == 0
    text = capsys.readouterr().out
    assert text.count("step us (CPU) |") == 2 and "Equal information:" in text
    rows = {r.split(" | ")[0]: r for r in text.splitlines()
            if r.startswith(("| dfs-v3", "| frontier")) and r.split(" | ")[1] == "0"}
    assert set(rows) == {"| dfs-v3", "| dfs-v3[share_intent=true]", "| frontier-v1"}
    us = float(rows["| dfs-v3"].rstrip(" |").rsplit("| ", 1)[1])
    assert us > 0
    assert "| dfs-v3[share_intent=true] | 0 |" in text and "| 7.00 |" in rows["| dfs-v3[share_intent=true]"]
    assert "| frontier-v1 | frontier-v1 | 1 | 1 | 0 / 0 | same configuration |" in text
    equal = read_table(out / "table_equal.parquet")
    assert {r["strategy"] for r in equal} == {"dfs-v3[share_intent=true]", "frontier-v1"}
    assert {r["strategy"] for r in read_table(out / "table.parquet")} == {"dfs-v3", "frontier-v1"}
    t99 = simulate("2013japan", "dfs", params={"share_intent": True}).summary["ticks_to_99"]
    assert [r["ticks_to_99"] for r in equal if r["strategy_id"] == "dfs-v3"] == [t99]


def test_information_equal_refuses_share_intent_given_as_a_param(tmp_path) -> None:
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "experiments.strategy_table", "--strategies", "dfs", "--mazes",
                        "2013japan", "--information", "equal", "--param", "share_intent=false", "--out",
                        str(tmp_path / "x"), "--list"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "error: --information equal sets share_intent" in p.stderr
    assert len(p.stderr.strip().splitlines()[-1]) < 200
