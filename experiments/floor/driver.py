"""Start a floor's processes, measure a window of ticks, reap them; and the same measurement of a real run.

:func:`run_floor` starts the processes of one floor (experiments.floor) the way the launcher starts a run's
(swarm.launch.supervisor: same spawning, endpoints, credentials handed over in memory, supervision and reaping
by pid), with ``MAZESWARM_PROBE`` set so that every process reports its CPU over ticks ``warmup`` to
``warmup + ticks`` (swarm.transport.probe). :func:`measure_runtime` does the same for a real run.
:class:`Measured` holds either: the rate (world's measured ticks over its window) and every process's sample.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from swarm.launch import run, spec_of, timeouts
from swarm.launch.supervisor import (
    Child,
    RunFailed,
    _spawn,
    _supervise,
    _wait_listening,
    credentials_for,
    stop_children,
)
from swarm.transport import probe
from swarm.transport.session import endpoint, free_port

KINDS = ("direct", "relay")
HOST = "127.0.0.1"
ROLES_MODULE = "experiments.floor.roles"


@dataclass(frozen=True)
class Measured:
    """One measured run: world's rate over the window and each process's CPU sample over it."""

    what: str  # "runtime", "direct" (the same-topology floor) or "relay"
    robots: int
    samples: tuple[probe.Sample, ...]

    @property
    def world(self) -> probe.Sample:
        return next(s for s in self.samples if s.role == "world")

    @property
    def ticks_per_s(self) -> float:
        w = self.world
        return w.ticks / w.wall_s if w.wall_s > 0 else 0.0

    def role(self, name: str) -> list[probe.Sample]:
        """The samples of ``world``, ``netem`` or ``robot`` (every robot)."""
        robots = name == "robot"
        return [s for s in self.samples if s.role == name or (robots and s.role.startswith("robot "))]

    def cpu(self, name: str) -> tuple[float, float]:
        """(CPU seconds per tick, share of wall time) of a role, robots summed; 1.0 = one core busy."""
        got = self.role(name)
        if not got:
            return 0.0, 0.0
        return sum(s.cpu_s / s.ticks for s in got), sum(s.cpu_s / s.wall_s for s in got if s.wall_s > 0)

    def check(self) -> None:
        """Every process reported, over the same ticks.

        Raises:
            RuntimeError: A process's sample is missing or covers other ticks.
        """
        want = {"world", "netem"} | {f"robot {k}" for k in range(self.robots)}
        have = {s.role for s in self.samples}
        if have != want or len(self.samples) != len(want):
            raise RuntimeError(f"{self.what}: probe samples of {sorted(have)}, expected {sorted(want)}")
        if len({(s.t0, s.t1) for s in self.samples}) != 1:
            raise RuntimeError(f"{self.what}: processes measured different windows")


def _env(warmup: int, ticks: int) -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1", **probe.window_env(warmup, warmup + ticks))


def run_floor(kind: str, robots: int, *, warmup: int = 100, ticks: int = 1000, timeout: float | None = None,
              maze: str = "2013japan", loss: float = 0.05, auth: bool = True) -> Measured:
    """Play one floor for ticks 0..warmup + ticks and measure the last ``ticks``; every process reaped.

    Args:
        kind: ``direct`` (the runtime's topology) or ``relay`` (the router-and-relay floor).
        robots: Team size.
        warmup: Ticks before the window.
        ticks: Ticks measured.
        timeout: Bound on the whole floor, start-up included (seconds; None: the team's join timeout,
            swarm.launch.timeouts, plus 120 s and 0.1 s a tick).
        maze, loss: What the same-topology floor's messages are shaped after.
        auth: The same-topology floor with the runtime's authentication and access control (the relay floor
            never has them).

    Raises:
        swarm.launch.RunFailed: A process failed, or the floor took longer than ``timeout``.
        RuntimeError: The processes did not all report their window.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if robots < 1 or warmup < 1 or ticks < 1:
        raise ValueError("robots, warmup and ticks must be >= 1")
    if timeout is None:
        timeout = timeouts.join_timeout(robots) + 120.0 + 0.1 * (warmup + ticks)
    run_id = uuid.uuid4().hex[:12]
    tmp = Path(tempfile.mkdtemp(prefix=f"floor-{kind}-"))
    logs = tmp / "logs"  # as a run's: the supervisor looks for a summary.json beside it (there is none)
    logs.mkdir()
    env = _env(warmup, ticks)
    last = ["--last-tick", str(warmup + ticks), "--robots", str(robots)]
    common = ["-m", ROLES_MODULE]
    # The runtime's bounds for this team (swarm.launch.timeouts): the same config, and large floors start too.
    ident = ["--run-id", run_id, "--lease-ms", str(timeouts.lease_ms(robots)),
             "--join-timeout", repr(timeouts.join_timeout(robots))]
    children: list[Child] = []
    try:
        if kind == "direct":
            secrets = None
            if auth:
                from swarm.transport.access import make_secrets

                secrets = make_secrets(robots)
            wport, nport = free_port(HOST), free_port(HOST)
            wep, nep = endpoint(HOST, wport), endpoint(HOST, nport)
            def start(name: str, args: list[str]) -> Child:
                child = _spawn(name, [*common, *args], logs, env, credentials=credentials_for(secrets, name))
                children.append(child)
                return child

            _wait_listening(start("world", ["world", *ident, "--listen", wep, *last, "--maze", maze,
                                            "--loss", repr(loss)]), HOST, wport)
            netem = start("netem", ["netem", *ident, "--listen", nep, "--connect", wep, *last])
            _wait_listening(netem, HOST, nport)
            for k in range(robots):
                start(f"robot {k}", ["robot", *ident, "--id", str(k), "--connect", wep, "--connect", nep])
        else:
            port = free_port(HOST)
            router = endpoint(HOST, port)
            children.append(_spawn("world", [*common, "relay-world", *ident, "--listen", router, *last], logs,
                                   env))
            _wait_listening(children[0], HOST, port)
            children.append(_spawn("netem", [*common, "relay", *ident, "--connect", router, *last], logs,
                                   env))
            for k in range(robots):
                children.append(_spawn(f"robot {k}", [*common, "relay-robot", *ident, "--id", str(k),
                                                      "--connect", router], logs, env))
        try:
            _supervise(children, timeout)
        except RunFailed as e:  # a robot that exits names world's fate only; say what world and netem said
            last = "; ".join(f"{c.name}: {c.last_line() or 'no output'}" for c in children[:2])
            raise RunFailed(f"{kind} floor, {robots} robots: {e} ({last})") from None
        got = Measured(kind, robots, tuple(probe.read_probes(logs)))
        got.check()
        return got
    finally:
        stop_children(children)
        shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def _probing(warmup: int, ticks: int) -> Iterator[None]:
    """``MAZESWARM_PROBE`` in this process's environment while a run starts its children (they inherit it)."""
    before = os.environ.get(probe.ENV)
    os.environ.update(probe.window_env(warmup, warmup + ticks))
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(probe.ENV, None)
        else:
            os.environ[probe.ENV] = before


def measure_runtime(robots: int, *, warmup: int = 100, ticks: int = 1000, maze: str = "2013japan",
                    strategy: str = "dfs", loss: float = 0.05, record: bool = True, auth: bool = True,
                    tls: bool = False, timeout: float = 600.0) -> tuple[Measured, dict]:
    """One real episode (swarm.launch.run) to tick warmup + ticks, the coverage stop off; its last ``ticks``
    measured. Returns the measurement and the run's summary.

    Raises:
        swarm.launch.RunFailed: The run failed.
        RuntimeError: Its processes did not all report their window.
    """
    with tempfile.TemporaryDirectory(prefix="mazeswarm-bench-") as out, _probing(warmup, ticks):
        summary = run(spec_of(out, maze=maze, strategy=strategy, robots=robots, loss=loss, seed=1,
                              max_ticks=warmup + ticks + 1, record=record, stop_on_coverage=False,
                              timeout=timeout, auth=auth, tls=tls))
        got = Measured("runtime", robots, tuple(probe.read_probes(Path(out) / "logs")))
    got.check()
    return got, summary

