"""More golden digests of the built-in ids, recorded before their planners and merges were made faster: 64
robots on a 32x32 maze (dense inboxes, long searches), share_walls off (marks without walls: cells entered but
never planned through), a mixed team (speed periods, corridor sensing), and 400-tick episodes (phase changes,
maps that fill up). Digests as tests.test_hot_paths.play's; an entry never changes.
"""

from __future__ import annotations

import pytest

from tests.conftest import REPO
from tests.test_hot_paths import play

MIXED = str(REPO / "examples" / "teams" / "mixed.toml")
#: (id, maze, loss, seed, robots, variant) -> digest; 64 robots play 80 ticks, 12 robots 400, the rest 150.
GOLDEN = {
    ('dfs-v2', 'japan2016hef', 0.05, 2, 64, ''): '6a64fd466aac4375',
    ('dfs-v2', '2013japan', 0.1, 4, 8, 'share_walls=false'): '0468ac79ba769ab3',
    ('dfs-v2', '2013japan', 0.05, 4, 4, 'team'): '1963a01b48173083',
    ('frontier-v1', 'japan2016hef', 0.05, 2, 64, ''): 'd16e03f104980438',
    ('frontier-v1', '2013japan', 0.1, 4, 8, 'share_walls=false'): '20539dd491100892',
    ('frontier-v1', '2013japan', 0.05, 4, 4, 'team'): '9d869a4d11ca4614',
    ('commrl-v1', 'japan2016hef', 0.05, 2, 64, ''): '02e6b10bf745cd19',
    ('commrl-v1', '2013japan', 0.1, 4, 8, 'share_walls=false'): 'a5c3be4b1f47f58a',
    ('commrl-v1', '2013japan', 0.05, 4, 4, 'team'): '17dd382d2b442682',
    ('commrl-v2', 'japan2016hef', 0.05, 2, 64, ''): '0c0a780c33598ad3',
    ('commrl-v2', '2013japan', 0.1, 4, 8, 'share_walls=false'): '490136ca682bd9ae',
    ('commrl-v2', '2013japan', 0.05, 4, 4, 'team'): 'b1b028cf4cab79d7',
    ('memory-greedy-v1', 'japan2016hef', 0.05, 2, 64, ''): '29c8409e7aebb939',
    ('memory-greedy-v1', '2013japan', 0.1, 4, 8, 'share_walls=false'): 'cdd8bb81cac97e2a',
    ('memory-greedy-v1', '2013japan', 0.05, 4, 4, 'team'): 'be1aa85b839a9017',
    ('memory-greedy-v2', 'japan2016hef', 0.05, 2, 64, ''): '82a02d5d9ce1cba1',
    ('memory-greedy-v2', '2013japan', 0.1, 4, 8, 'share_walls=false'): 'fde791fc27014cf4',
    ('memory-greedy-v2', '2013japan', 0.05, 4, 4, 'team'): '9d9aa0fdca621133',
    ('dfs-v1', '2015apec', 0.05, 6, 12, ''): '7ecfaf5210733aad',
    ('frontier-v1', '2015apec', 0.05, 6, 12, ''): '672b5974180ac638',
    ('commrl-v1', '2015apec', 0.05, 6, 12, ''): '90871fe3a0df6ba5',
    ('commrl-v2', '2015apec', 0.05, 6, 12, ''): '4fa12d74aa01ad0f',
    ('memory-greedy-v1', '2015apec', 0.05, 6, 12, ''): '19a0a6aceb9fbd61',
    ('memory-greedy-v2', '2015apec', 0.05, 6, 12, ''): '2e10e4b802efde60',
}


def _ticks(robots: int) -> int:
    return {64: 80, 12: 400}.get(robots, 150)


@pytest.mark.parametrize("case", sorted(GOLDEN), ids=lambda c: "-".join(map(str, c)).rstrip("-"))
def test_faster_planners_keep_the_recorded_bits(case):
    sid, maze, loss, seed, robots, variant = case
    settings = dict(maze=maze, strategy=sid, robots=robots, loss=loss, seed=seed)
    if variant == "team":
        settings["team"] = MIXED
    elif variant:
        key, value = variant.split("=")
        settings["params"] = {key: value}
    assert play(settings, _ticks(robots)) == GOLDEN[case]
