"""The planners' early-stopping searches with ``share_intent`` on: a kept target a teammate claims must be
given up exactly as the full search would (the early stop is only a speed-up, never a rule of its own)."""

from __future__ import annotations

import pytest

from swarm.robot.intent import prefer_unclaimed
from swarm.robot.strategies.minpos import MinPos
from tests.test_fast_planners import _full_searches, _old_minpos_choose
from tests.test_hot_paths import play


def _old_minpos_choose_with_claims(self, dist, frontier, current):
    """minpos-v1's first rule (a search from every teammate) on the unclaimed frontier, as share_intent says."""
    return _old_minpos_choose(self, dist, prefer_unclaimed(frontier, self.claims()), current)

#: (maze, robots, loss, seed, ticks): crowded (claims collide often) and the paper's size.
EPISODES = [("japan2016hef", 16, 0.05, 2, 80), ("2013japan", 4, 0.1, 3, 150)]


@pytest.mark.parametrize("episode", EPISODES, ids=lambda e: "-".join(map(str, e)))
@pytest.mark.parametrize("sid", ["minpos-v1", "dfs-v3", "frontier-v1", "nearest-v1", "utility-v1"])
def test_with_share_intent_an_episode_plays_the_same_as_with_the_full_searches(sid, episode, monkeypatch):
    maze, robots, loss, seed, ticks = episode
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed,
                    params={"share_intent": "true"})
    fast = play(settings, ticks)
    _full_searches(monkeypatch, sid)
    if sid == "minpos-v1":
        monkeypatch.setattr(MinPos, "choose", _old_minpos_choose_with_claims)
    assert play(settings, ticks) == fast
