"""World's watch (its main thread) reads a tick's wait under the lock (world.process.WorldLoop.fail_if_stalled).

The callback that arbitrates a tick advances the tick, publishes the next and only then stamps its progress.
Read outside the lock, a tick 0 that took longer than any later tick may (a large team on 2 cores builds every
agent then: 128 robots, ~40 s) looked, while tick 1 went out, like a tick 1 stalled past the 30 s tick
timeout: the run failed at once, and the robots, taking the 'done' before their tick-1 observation, dropped
that observation as stale (found with 128 and 256 robots)."""

from __future__ import annotations

import argparse
import threading
import uuid

import zenoh

from swarm import protocol as P
from swarm.config import load_config_maze, resolve_run
from swarm.transport.session import endpoint, free_port, peer_config
from world.artifacts import RunFiles
from world.metrics import metric_columns
from world.process import WorldLoop, WorldNode

ARGS = argparse.Namespace(tick_timeout=30.0, join_timeout=200.0)


class WatchedWhilePublishing:
    """A publisher whose put runs world's watch from another thread (the main thread's, mid-tick)."""

    def __init__(self, loop_ref: list) -> None:
        self.loop_ref, self.results, self.threads = loop_ref, [], []

    def put(self, payload) -> None:
        loop = self.loop_ref[0]
        if loop.world.t != 1:
            return
        started = threading.Event()

        def watch():
            started.set()
            self.results.append(loop.fail_if_stalled(ARGS))

        self.threads.append(threading.Thread(target=watch))
        self.threads[-1].start()
        started.wait(5)
        self.threads[-1].join(0.3)  # the watch's chance to run mid-tick (it waits for the lock: it cannot)


def test_a_long_tick_0_is_not_taken_for_a_stalled_tick_1(tmp_path):
    cfg = resolve_run("2013japan", "dfs", robots=2, max_ticks=5)
    maze = load_config_maze(cfg)
    with zenoh.open(peer_config(listen=[endpoint("127.0.0.1", free_port())])) as session:
        node = WorldNode(session, P.Keys(uuid.uuid4().hex[:12]), 2)
        loop_ref: list = []
        spy = WatchedWhilePublishing(loop_ref)
        node.pub_obs[1] = spy
        loop = WorldLoop(node, 0, maze, cfg, RunFiles(tmp_path, metric_columns(cfg.periods)), None)
        loop_ref.append(loop)
        with node.lock:
            node.episode, node.started = loop, True
        try:
            loop.start()
            loop.last_progress -= 100.0  # tick 0 took 100 s: within its limit, 30 s + the join timeout
            assert not loop.fail_if_stalled(ARGS)
            with node.lock:  # netem's flush of tick 0, as WorldNode._on_flush hands it over
                loop.on_flush(P.Flush(e=0, t=0, stats={}, intents={0: 0, 1: 0}, deliveries={}, links=b""))
            for th in spy.threads:
                th.join(10)
            assert spy.results == [False]
            assert loop.error is None and not loop.finished.is_set() and loop.world.t == 1
            loop.last_progress -= ARGS.tick_timeout + 1  # and a tick 1 that does stall is still caught
            assert loop.fail_if_stalled(ARGS)
            assert loop.error == "tick 1 stalled for 30 s waiting for netem's flush (it waits for every live " \
                                 "robot's batch)"
        finally:
            loop.writer.put(None)
            loop.writer_thread.join(10)
            for sub in node.subs:
                sub.undeclare()
            node.queryable.undeclare()
