"""Golden digests of every built-in strategy id: the trajectories, metrics, radio and message bytes of each id
on three mazes and losses, recorded before any strategy was refactored or made faster.

A new version of a strategy gets a new id (and new entries here); an existing id's entry never changes. The
digest is tests.test_hot_paths.play's: every metrics row, observation, batch, pos, flush and delivery byte.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from swarm.robot.strategies import names
from tests.test_hot_paths import play

TICKS = 150
#: (strategy id, maze, loss, seed, robots) -> digest of TICKS ticks without stopping at coverage.
GOLDEN = {
    ("auction-v1", "2013japan", 0.0, 1, 4): "ef4beee2e541f938",
    ("auction-v1", "2015apec", 0.1, 7, 4): "65f6debc07ec15ea",
    ("auction-v1", "japan2016hef", 0.05, 3, 16): "45cfc9ba7dfd528e",
    ("auction-tuned-v1", "2013japan", 0.0, 1, 4): "38147e75e0be8d5d",
    ("auction-tuned-v1", "2015apec", 0.1, 7, 4): "f166ea2597878b90",
    ("auction-tuned-v1", "japan2016hef", 0.05, 3, 16): "0275136cac67286c",
    ("commrl-v1", "2013japan", 0.0, 1, 4): "4b0d3543a357eb93",
    ("commrl-v1", "2015apec", 0.1, 7, 4): "ca46a5a2acfbc3f7",
    ("commrl-v1", "japan2016hef", 0.05, 3, 16): "48513afe0b5dcbbe",
    ("commrl-v2", "2013japan", 0.0, 1, 4): "e37b86b7b86d4fa2",
    ("commrl-v2", "2015apec", 0.1, 7, 4): "a2acf51af777bf4b",
    ("commrl-v2", "japan2016hef", 0.05, 3, 16): "bde305493d2bbaae",
    ("dfs-v1", "2013japan", 0.0, 1, 4): "55176a695200fe3d",
    ("dfs-v1", "2015apec", 0.1, 7, 4): "a69f0cbb93ad59ce",
    ("dfs-v1", "japan2016hef", 0.05, 3, 16): "ec0cde8d05680a70",
    ("dfs-v2", "2013japan", 0.0, 1, 4): "119b761f35d085b7",
    ("dfs-v2", "2015apec", 0.1, 7, 4): "002f0e9ffbce7c0c",
    ("dfs-v2", "japan2016hef", 0.05, 3, 16): "7c6ea050240fa07d",
    ("dfs-v3", "2013japan", 0.0, 1, 4): "7fcc4c464d05822b",
    ("dfs-v3", "2015apec", 0.1, 7, 4): "fd742849d85943cf",
    ("dfs-v3", "japan2016hef", 0.05, 3, 16): "e15a8d6d83eb6760",
    ("dfs-tuned-v1", "2013japan", 0.0, 1, 4): "8f6652bbb7dec280",
    ("dfs-tuned-v1", "2015apec", 0.1, 7, 4): "1c99e4c86fcac8e1",
    ("dfs-tuned-v1", "japan2016hef", 0.05, 3, 16): "c53c397472debeaa",
    ("frontier-v1", "2013japan", 0.0, 1, 4): "4255db94f50fc2a8",
    ("frontier-v1", "2015apec", 0.1, 7, 4): "17d31766e2bdd0f9",
    ("frontier-v1", "japan2016hef", 0.05, 3, 16): "ef1f4e45b9b98b93",
    ("frontier-tuned-v1", "2013japan", 0.0, 1, 4): "f406922a6d09af23",
    ("frontier-tuned-v1", "2015apec", 0.1, 7, 4): "380f67f687393fa0",
    ("frontier-tuned-v1", "japan2016hef", 0.05, 3, 16): "4a42fb394e440322",
    ("idle-v1", "2013japan", 0.0, 1, 4): "9a460fc37afb3e45",
    ("idle-v1", "2015apec", 0.1, 7, 4): "5cc32ea8d34a0cc3",
    ("idle-v1", "japan2016hef", 0.05, 3, 16): "c8b67ae70bcbba06",
    ("memory-greedy-v1", "2013japan", 0.0, 1, 4): "ed64805aa2937b3f",
    ("memory-greedy-v1", "2015apec", 0.1, 7, 4): "1378fb5c3cb4acc5",
    ("memory-greedy-v1", "japan2016hef", 0.05, 3, 16): "8588b845f0bc5e8d",
    ("memory-greedy-v2", "2013japan", 0.0, 1, 4): "2b8acc3738a5933c",
    ("memory-greedy-v2", "2015apec", 0.1, 7, 4): "2116e5af9a84c548",
    ("memory-greedy-v2", "japan2016hef", 0.05, 3, 16): "f5d05de101a92390",
    ("memory-greedy-tuned-v1", "2013japan", 0.0, 1, 4): "0983a6a5063545a5",
    ("memory-greedy-tuned-v1", "2015apec", 0.1, 7, 4): "235c7f4aead7fdf8",
    ("memory-greedy-tuned-v1", "japan2016hef", 0.05, 3, 16): "7261054035c8dba7",
    ("minpos-v1", "2013japan", 0.0, 1, 4): "7f6e859a111d13b8",
    ("minpos-v1", "2015apec", 0.1, 7, 4): "63edd6a1ff184df7",
    ("minpos-v1", "japan2016hef", 0.05, 3, 16): "bdaa54af8dae0324",
    ("minpos-tuned-v1", "2013japan", 0.0, 1, 4): "9723e45c2af23a0f",
    ("minpos-tuned-v1", "2015apec", 0.1, 7, 4): "b9d2d95357d0e1c5",
    ("minpos-tuned-v1", "japan2016hef", 0.05, 3, 16): "c02ec2dfc130ad7d",
    ("nearest-v1", "2013japan", 0.0, 1, 4): "28212de17feaeed7",
    ("nearest-v1", "2015apec", 0.1, 7, 4): "45adb22ad10f6489",
    ("nearest-v1", "japan2016hef", 0.05, 3, 16): "368ffbee82669bbb",
    ("nearest-tuned-v1", "2013japan", 0.0, 1, 4): "bc39ee7a4e1de839",
    ("nearest-tuned-v1", "2015apec", 0.1, 7, 4): "0c215732e7aaec15",
    ("nearest-tuned-v1", "japan2016hef", 0.05, 3, 16): "4924a0c220e115c8",
    ("utility-v1", "2013japan", 0.0, 1, 4): "f576488385f399a7",
    ("utility-v1", "2015apec", 0.1, 7, 4): "83673f87c845aa76",
    ("utility-v1", "japan2016hef", 0.05, 3, 16): "30854a4379e1de49",
}


@pytest.mark.parametrize("case", sorted(GOLDEN), ids=lambda c: "-".join(map(str, c)))
def test_every_builtin_id_keeps_its_recorded_bits(case):
    sid, maze, loss, seed, robots = case
    assert play(dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed), TICKS) == GOLDEN[case]


#: Built-in ids pinned elsewhere, with why: they need a file that the test must make first.
EXEMPT = {"reference-v1": "replays a plan file; tests/test_reference.py makes one and pins its digest"}

#: marl-v1 with the shipped policy (it needs PyTorch, the [marl] extra), as GOLDEN. The policy's path travels
#: in every robot's setup (and so in the digest): the file is copied to a fixed folder under the system's
#: temporary directory first.
MARL_POLICY = Path(__file__).resolve().parents[1] / "experiments" / "policies" / "marl-v1.npz"
GOLDEN_MARL = {
    ("marl-v1", "2013japan", 0.0, 1, 4): "6c09876b63ef3ee7",
    ("marl-v1", "2015apec", 0.1, 7, 4): "255878fd69de87b4",
    ("marl-v1", "2011minos", 0.05, 3, 8): "5b1d1e7dfe9be2e5",  # a 16x16 maze: the policy is for 16x16 mazes
}


@pytest.mark.parametrize("case", sorted(GOLDEN_MARL), ids=lambda c: "-".join(map(str, c)))
def test_marl_v1_with_the_shipped_policy_keeps_its_recorded_bits(case):
    pytest.importorskip("torch", reason="marl-v1 needs PyTorch (pip install torch==2.13.0, then -e '.[marl]')")
    sid, maze, loss, seed, robots = case
    folder = Path(tempfile.gettempdir()) / "mazeswarm-test-marl-golden"
    folder.mkdir(exist_ok=True)
    policy = folder / MARL_POLICY.name
    if not policy.is_file() or policy.read_bytes() != MARL_POLICY.read_bytes():
        part = folder / f".{policy.name}.{os.getpid()}"  # whole or not at all, for a concurrent reader
        shutil.copyfile(MARL_POLICY, part)
        os.replace(part, policy)
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed, params={"policy": str(policy)})
    assert play(settings, TICKS) == GOLDEN_MARL[case]


def test_every_builtin_id_has_golden_digests():
    """A new built-in id must be pinned here when it lands."""
    pinned = {sid for sid, *_ in GOLDEN} | {sid for sid, *_ in GOLDEN_MARL} | set(EXEMPT)
    missing = sorted(set(names()) - pinned)
    assert not missing, f"built-in ids without golden digests: {missing}"
