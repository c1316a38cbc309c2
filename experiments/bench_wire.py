"""A robot's decode and merge, warm and on evicted caches: the deliveries as a list or left packed.

    python -m experiments.bench_wire              # 64 robots, 32x32, dfs, 300 ticks
    python -m experiments.bench_wire --robots 16 --strategy nearest

One robot (id 0) of a team of ``--robots`` plays ``--ticks`` ticks on an open ``--size`` x ``--size`` map (its
border walled), each tick receiving a mark ``[x, y, walls]`` from every teammate (random cells, walls that
agree), as a dfs team's robot does. Each tick's ``obs/K`` message is world's (``encode_obs_fields``, netem's
blob inside); the robot decodes it and senses (``Agent.sense``: its cell, the merge of every message), both
timed with the thread's CPU clock. Two ways, in turns, on the same messages:

* **list**: ``swarm.protocol.decode_obs`` (the deliveries unpacked into ``(src, payload)`` tuples and
  checked), then the agent's steps on the list (the sources' checks, the look for wrapped payloads, the merge's join);
* **inbox**: ``swarm.robot.wire.decode_obs`` (one compiled read of the message, the deliveries' framing
  scanned where they lie), then the merge from the blob (``Strategy.receive_inbox``, one compiled call).

**warm**: tick after tick in a loop. **cold**: before each robot-tick 48 MB are written, which evicts the
caches, as the other 63 robot processes do between two of a robot's ticks on 2 cores (docs/performance.md,
"The observation's inbox, read where it is merged"). Medians, microseconds.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from swarm import protocol as P
from swarm.flag_types import Parser, int_range
from swarm.robot import kernels, wire
from swarm.robot.agent import Agent

PROG = "python -m experiments.bench_wire"


def _walls(x: int, y: int, size: int) -> int:
    return int((y == 0) * 1 | (x == size - 1) * 2 | (y == size - 1) * 4 | (x == 0) * 8)


def messages(robots: int, size: int, ticks: int, seed: int = 1) -> list[bytes]:
    """World's ``obs/0`` of each tick 1..ticks: robot 0 at (0, 0), a mark from every teammate."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(1, ticks + 1):
        cells = rng.integers(size, size=(robots, 2)).tolist()
        packed = [P.pack_delivery(j, P.pack([x, y, _walls(x, y, size)]))
                  for j, (x, y) in enumerate(cells) if j]
        out.append(P.encode_obs_fields(t, 0, 0, 0, _walls(0, 0, size), size, size, robots, 0,
                                       P.join_deliveries(packed)))
    return out


def play(decode, msgs: list[bytes], robots: int, size: int, strategy: str, evict: np.ndarray | None
         ) -> tuple[float, float, int]:
    """(median decode us, median sense us, messages received) of one robot over ``msgs``."""
    agent = Agent(0, robots, size, size, strategy, seed=1)
    dec, sense = [], []
    clock = time.thread_time_ns
    for data in msgs:
        if evict is not None:
            evict[::64] += 1
        t0 = clock()
        obs, inbox = decode(data)
        t1 = clock()
        agent.sense(obs, inbox)
        t2 = clock()
        dec.append(t1 - t0)
        sense.append(t2 - t1)
    return statistics.median(dec) / 1e3, statistics.median(sense) / 1e3, agent.received


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="A robot's decode and merge, warm and on evicted caches: the "
                                      "deliveries as a list or left packed (swarm.robot.wire).")
    p.add_argument("--robots", type=int_range(2, P.MAX_TEAM), default=64, help="team size (default 64)")
    p.add_argument("--size", type=int_range(2, 128), default=32, help="map side (default 32)")
    p.add_argument("--ticks", type=int_range(1, 100000), default=300, help="ticks (default 300)")
    p.add_argument("--strategy", default="dfs", help="the robot's strategy (default dfs)")
    p.add_argument("--repeat", type=int_range(1, 20), default=2, help="turns of each way (default 2)")
    args = p.parse_args(argv)
    if kernels.load() is None:
        p.error(f"the compiled kernels are off ({kernels.reason}): the inbox is the list")
    msgs = messages(args.robots, args.size, args.ticks)
    evict = np.ones(48 << 20, dtype=np.uint8)
    with open("/proc/loadavg") as f:
        load = f.read().split()[0]
    print(f"a robot's decode_obs and Agent.sense, thread CPU us (median of {args.ticks} ticks), "
          f"{args.strategy}, {args.robots} robots, {args.size}x{args.size}; load average {load}")
    print(f"{'way':6s} {'caches':6s} {'decode':>8s} {'sense':>8s} {'sum':>8s} {'received':>9s}")
    for _ in range(args.repeat):
        for cold in (False, True):
            for name, decode in (("list", P.decode_obs), ("inbox", wire.decode_obs)):
                d, s, got = play(decode, msgs, args.robots, args.size, args.strategy, evict if cold else None)
                print(f"{name:6s} {'cold' if cold else 'warm':6s} {d:8.1f} {s:8.1f} {d + s:8.1f} {got:9d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
