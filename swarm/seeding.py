"""One seed, independent streams (numpy ``SeedSequence`` spawn keys).

Each consumer gets its own stream from ``SeedSequence(seed, spawn_key=...)``, so changing the loss rate (netem's
stream) never shifts a strategy's own random choices, and robot k's stream does not depend on the team size.
"""

from __future__ import annotations

import numpy as np

NETEM, WORLD, ROBOT = 0, 1, 2


def stream(seed: int, role: int, *index: int) -> np.random.Generator:
    """The generator of one role (NETEM, WORLD, ROBOT) and index (robot id) for a run seed."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(role, *index)))
