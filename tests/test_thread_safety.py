"""Episodes played at once in threads of one process (a Dask worker with several threads runs simulator
episodes so) give exactly the bits of the same episodes played alone. The compiled kernels keep
process-wide scratch buffers and run without the GIL: without swarm.robot.agent's one half-tick at a time,
dfs, commrl and memory-greedy episodes differed (measured: 1 to 4 of 4 threads)."""

from __future__ import annotations

import threading

import pytest

from tests.test_hot_paths import play


@pytest.mark.parametrize("strategy", ["dfs", "commrl", "memory-greedy"])
def test_episodes_played_in_threads_at_once_are_the_episodes_played_alone(strategy, compiled):
    settings = dict(maze="japan2016hef", strategy=strategy, robots=16, loss=0.05, seed=3)
    alone = play(settings, 120)
    got: list[str | None] = [None] * 4
    errors: list[BaseException] = []

    def run(i: int) -> None:
        try:
            got[i] = play(settings, 120)
        except BaseException as e:  # noqa: BLE001 - reported below, not lost in the thread
            errors.append(e)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    assert not any(t.is_alive() for t in threads), "a thread did not finish within 300 s"
    assert not errors, errors
    assert got == [alone] * 4
