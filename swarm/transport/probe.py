"""A process's own CPU and wall time over a window of ticks, measured when a benchmark asks for it.

A benchmark sets ``MAZESWARM_PROBE=T0:T1`` in the environment of the processes it starts (the runtime's world,
netem and robots, and the floor's: experiments.floor). Each process calls :meth:`Probe.tick` as it handles
tick t (world as it publishes t, netem as it flushes t, a robot as it answers t); at T0 and at T1 it reads
``getrusage(RUSAGE_SELF)`` (user and system CPU of all its threads, Zenoh's included, to the microsecond;
``os.times()`` counts in 10 ms clock ticks) and the wall clock, and after T1 it logs one line on stderr::

    [world] probe {"role": "world", "t0": 100, "t1": 2100, "wall_s": 3.2, "user_s": 1.9, "system_s": 0.4}

:func:`read_probes` collects those lines from a run's logs. The window's ends are the same ticks in every
process, so the figures of one run are over (nearly) the same wall-clock interval: lockstep keeps the
processes within one tick of each other. Without the variable :meth:`Probe.tick` does one integer comparison.
"""

from __future__ import annotations

import json
import os
import re
import resource
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from swarm.transport.runtime import Fatal

ENV = "MAZESWARM_PROBE"
_LINE = re.compile(r"\bprobe (\{.*\})\s*$")


class ProbeError(Fatal):
    """A malformed ``MAZESWARM_PROBE`` value (a process that reads it ends with this one line, exit 1)."""


def parse_window(text: str) -> tuple[int, int]:
    """``"T0:T1"`` -> (T0, T1), with 0 <= T0 < T1.

    Raises:
        ProbeError: Anything else.
    """
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise ProbeError(f"{ENV} must be T0:T1 (two tick numbers), got {text!r}") from None
    if not 0 <= a < b:
        raise ProbeError(f"{ENV}: need 0 <= T0 < T1, got {text!r}")
    return a, b


def window_env(t0: int, t1: int) -> dict[str, str]:
    """The environment entry that asks the processes of a run to measure ticks t0..t1."""
    parse_window(f"{t0}:{t1}")
    return {ENV: f"{t0}:{t1}"}


class Probe:
    """Measures this process between two ticks (disabled: ``window`` None)."""

    __slots__ = ("role", "t0", "t1", "_start", "_log", "measuring", "_phases")

    def __init__(self, role: str, window: tuple[int, int] | None, log=None) -> None:
        self.role = role
        self.t0, self.t1 = window if window is not None else (-1, -1)
        self._start: tuple[float, resource.struct_rusage] | None = None
        self._log = log or _stderr
        #: Inside the window: a process that splits its tick (:meth:`phase`) times its steps now.
        self.measuring = False
        self._phases: dict[str, list] = {}  # step -> [CPU seconds, times timed]

    def tick(self, t: int) -> None:
        """The process handles tick ``t`` now (call it once per tick, on the tick's path)."""
        if t == self.t0:
            self._start = (time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF))
            self.measuring, self._phases = True, {}
        elif t == self.t1 and self._start is not None:
            wall0, cpu0 = self._start
            wall1, cpu1 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
            self._start, self.measuring = None, False
            body = {"role": self.role, "t0": self.t0, "t1": self.t1, "wall_s": round(wall1 - wall0, 6),
                    "user_s": round(cpu1.ru_utime - cpu0.ru_utime, 6),
                    "system_s": round(cpu1.ru_stime - cpu0.ru_stime, 6)}
            if self._phases:
                body["phases"] = {k: [round(v, 6), n] for k, (v, n) in self._phases.items()}
            self._log(f"[{self.role}] probe {json.dumps(body)}")

    def phase(self, name: str, seconds: float) -> None:
        """Add ``seconds`` (a thread's CPU time, ``time.thread_time``) to step ``name`` of the window's ticks,
        and count it (a step timed on the window's first or last tick may fall outside it: the report is
        CPU per time timed). Callers time their steps only while :attr:`measuring`, so an unmeasured run
        pays one attribute read."""
        if self.measuring:
            got = self._phases.setdefault(name, [0.0, 0])
            got[0] += seconds
            got[1] += 1


def _stderr(line: str) -> None:
    import sys

    print(line, file=sys.stderr, flush=True)


def from_env(role: str) -> Probe:
    """The probe ``MAZESWARM_PROBE`` asks for (disabled when unset; a malformed value raises ProbeError)."""
    text = os.environ.get(ENV)
    return Probe(role, parse_window(text) if text else None)


@dataclass(frozen=True)
class Sample:
    """One process's measured window."""

    role: str
    t0: int
    t1: int
    wall_s: float
    user_s: float
    system_s: float
    #: CPU seconds per time of each step the process timed over the window (``Probe.phase``; {} when none).
    phases: dict[str, float] = field(default_factory=dict)

    @property
    def ticks(self) -> int:
        return self.t1 - self.t0

    @property
    def cpu_s(self) -> float:
        return self.user_s + self.system_s


def parse_lines(lines: Iterable[str]) -> list[Sample]:
    """Every probe line among ``lines`` (other lines are ignored)."""
    out = []
    for line in lines:
        m = _LINE.search(line)
        if m:
            b = json.loads(m.group(1))
            phases = b.get("phases") or {}
            out.append(Sample(str(b["role"]), int(b["t0"]), int(b["t1"]), float(b["wall_s"]),
                              float(b["user_s"]), float(b["system_s"]),
                              {str(k): float(v) / max(1, int(n)) for k, (v, n) in phases.items()}))
    return out


def read_probes(log_dir: Path) -> list[Sample]:
    """The probe lines of every ``*.log`` in a run's log folder."""
    out: list[Sample] = []
    for log in sorted(Path(log_dir).glob("*.log")):
        out.extend(parse_lines(log.read_text(errors="replace").splitlines()))
    return out
