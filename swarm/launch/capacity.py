"""Whether this machine can hold a team: checked before a run (or a sweep's episodes) starts any process.

A run is ``robots + 2`` OS processes (world, netem and one per robot). The rule, stated once and used by
``python -m swarm.run`` (``--oversubscribe`` skips it) and meant for the sweeps:

* **processes**: at most :data:`PROCESSES_PER_CPU` (64) per CPU (``os.cpu_count()``), and no more than the
  user's process limit (``RLIMIT_NPROC``). In lockstep every robot costs two Zenoh messages a tick, about
  75 us of CPU on each side (README, Performance), so 64 processes per CPU keep a tick's CPU work near 20 ms
  (the runtime measured 76 ticks/s with 64 robots on 2 CPUs); each process also costs ~0.2 s of CPU to start.
* **memory**: ``robots x`` :data:`ROBOT_BYTES` (32 MiB) ``+ 2 x`` :data:`SERVICE_BYTES` (64 MiB, world and
  netem) ``+`` netem's per-link counters (``64 x robots^2`` bytes) must fit in the memory available
  (``MemAvailable`` in ``/proc/meminfo``). Measured here: a robot process's proportional set size (PSS) is
  25-28 MiB in a 4-robot run (RSS 51 MiB, most of it shared libraries), world's 37 MiB and netem's 35 MiB.

Where the machine does not say (no ``/proc/meminfo``, no CPU count) that part of the check is skipped.
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass

PROCESSES_PER_CPU = 64
ROBOT_BYTES = 32 << 20
SERVICE_BYTES = 64 << 20
SERVICES = 2  # world and netem
LINK_COUNTER_BYTES = 64  # per (src, dst) pair: netem's message and byte counters, 4 int64 each
MEMINFO = "/proc/meminfo"


class CapacityError(ValueError):
    """A team this machine cannot hold; ``str(e)`` is one line."""


@dataclass(frozen=True)
class Machine:
    """What the machine offers; None where it does not say."""

    cpus: int | None
    mem_available: int | None  # bytes
    nproc_limit: int | None  # RLIMIT_NPROC, soft


def _mem_available(path: str = MEMINFO) -> int | None:
    try:
        with open(path, encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    value, unit = line.split()[1:3]
                    return int(value) * (1024 if unit.lower() == "kb" else 1)
    except (OSError, ValueError, IndexError):
        return None
    return None


def machine() -> Machine:
    """This machine, now."""
    soft, _ = resource.getrlimit(resource.RLIMIT_NPROC)
    return Machine(cpus=os.cpu_count(), mem_available=_mem_available(),
                   nproc_limit=None if soft == resource.RLIM_INFINITY else int(soft))


def need(robots: int) -> tuple[int, int]:
    """(processes, bytes of memory) one run of ``robots`` robots needs, by the rule above."""
    memory = robots * ROBOT_BYTES + SERVICES * SERVICE_BYTES + LINK_COUNTER_BYTES * robots ** 2
    return robots + SERVICES, memory


def _gib(n: int) -> str:
    return f"{n / (1 << 30):.1f} GiB"


def check_team(robots: int, concurrent: int = 1, where: Machine | None = None) -> None:
    """Refuse a team (times ``concurrent`` runs at once, for a sweep) the machine cannot hold.

    Raises:
        CapacityError: One line saying what is needed and what the machine has.
    """
    m = where if where is not None else machine()
    procs, mem = need(robots)
    procs, mem = procs * concurrent, mem * concurrent
    runs = f"{concurrent} runs of {robots} robots" if concurrent > 1 else f"{robots} robots"
    problems = []
    if m.cpus is not None and procs > PROCESSES_PER_CPU * m.cpus:
        problems.append(f"{procs} processes on {m.cpus} CPU{'s' if m.cpus != 1 else ''} (at most "
                        f"{PROCESSES_PER_CPU * m.cpus}, {PROCESSES_PER_CPU} per CPU)")
    if m.nproc_limit is not None and procs > m.nproc_limit:
        problems.append(f"{procs} processes but the process limit (ulimit -u) is {m.nproc_limit}")
    if m.mem_available is not None and mem > m.mem_available:
        problems.append(f"~{_gib(mem)} of memory but {_gib(m.mem_available)} is available")
    if problems:
        raise CapacityError(f"{runs} need {'; and '.join(problems)} (swarm.launch.capacity); use fewer "
                            f"robots, or --oversubscribe to start them anyway")
