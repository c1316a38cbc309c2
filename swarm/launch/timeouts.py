"""Timeouts that grow with the team: how long the processes of a run may take to find each other, and how
long a silent Zenoh link lives, for N robots on this machine's CPUs.

A run is ``N + 2`` processes (world, netem, one per robot) and all of them start at once. Each costs about
half a second of CPU to start (Python, numpy, Zenoh, its session and authentication), so on 2 CPUs 130
processes need about half a minute of CPU before the last one has joined, and more when other work shares the
cores. While they start, and later while 130 processes take turns on 2 cores, a process's Zenoh threads may
wait long for a core: a link lease fixed at 2 s, fine for a handful of processes, then runs out between two
keep-alives and a healthy process counts as gone (netem "lost world's liveliness token"). So both bounds
scale with the processes per CPU, from fixed floors that keep small runs as they were:

* **join**: ``max(60 s, 6 s x processes per CPU)``: 60 s up to 18 robots on 2 CPUs, 198 s at 64, 390 s at
  128. A process that fails at start exits and ends the run at once; this bounds only a process that never
  comes, so it can be generous. (3 s a process was not enough at a load average of 55-77: 64 floor robots,
  all starting at once on the two loaded cores, all joined too late.)
* **lease**: ``max(2 s, 0.4 s x processes per CPU)``: 2 s up to 8 robots on 2 CPUs, 6.8 s at 32, 13.2 s at
  64, but at most half the run's tick timeout (15 s of the default 30), so that a hung robot's link still
  closes (and the robot leaves, with ``--tolerate-robot-failures``) before world gives up on the tick. (6.6 s
  at 64 robots was not enough at a load average of 60: netem lost world's link in the floor.)

The launcher (``swarm.run``, ``swarm.launch.Swarm``) and the benchmark floor (experiments.floor) set them from
the team size unless told otherwise (``--lease-ms``; ``join_timeout``).
"""

from __future__ import annotations

import os

from swarm.transport.session import DEFAULT_LEASE_MS

MIN_JOIN_S = 60.0
JOIN_S_PER_PROCESS_PER_CPU = 6.0
LEASE_MS_PER_PROCESS_PER_CPU = 400.0
SERVICES = 2  # world and netem


def _per_cpu(robots: int, cpus: int | None) -> float:
    if robots < 0:
        raise ValueError(f"robots must be >= 0, got {robots}")
    c = cpus if cpus is not None else (os.cpu_count() or 1)
    if c < 1:
        raise ValueError(f"cpus must be >= 1, got {c}")
    return (robots + SERVICES) / c


def join_timeout(robots: int, cpus: int | None = None) -> float:
    """Seconds the processes of a run of ``robots`` robots may take to find each other (``--join-timeout``)."""
    return max(MIN_JOIN_S, round(JOIN_S_PER_PROCESS_PER_CPU * _per_cpu(robots, cpus), 1))


def lease_ms(robots: int, cpus: int | None = None, tick_timeout: float = 30.0) -> int:
    """The Zenoh link lease (``--lease-ms``) for a run of ``robots`` robots: never below the default, never
    above half the tick timeout (nor 600 s, the flag's bound)."""
    want = max(DEFAULT_LEASE_MS, round(LEASE_MS_PER_PROCESS_PER_CPU * _per_cpu(robots, cpus)))
    cap = max(DEFAULT_LEASE_MS, min(600_000, int(tick_timeout * 1000 / 2)))
    return int(min(want, cap))
