"""Start, supervise and stop the processes of one run (world, netem, one per robot).

Every child is started by pid and ended by pid: SIGTERM, then SIGKILL after a grace period. Children also get
PR_SET_PDEATHSIG, so even a SIGKILLed launcher leaves no orphans behind. A child that exits early or with an
error ends the whole run with a message naming it and the last line of its log.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from swarm.config import RunConfig, resolve_run
from swarm.transport.session import endpoint, free_port
from world.artifacts import write_json


class RunFailed(RuntimeError):
    """One run did not complete; the message names the process and why."""


@dataclass(frozen=True)
class RunSpec:
    """One run: its configuration (what decides the results, swarm.config) and how to run it here."""

    config: RunConfig
    out: str = "runs/latest"
    record: bool = True
    run_id: str = field(default_factory=lambda: uuid.uuid4().hex[:12])
    host: str = "127.0.0.1"
    router: str | None = None  # connect every process to this router instead of direct links
    timeout: float = 600.0  # whole-run bound, seconds
    tick_timeout: float = 30.0
    tolerate_robot_failures: bool = False  # a dying robot leaves the run instead of failing it
    # Zenoh authentication + access control (swarm.transport.access): fresh random credentials per run, in a
    # private temporary directory removed afterwards. ``auth_dir`` uses an existing one instead (needed with
    # ``router``, whose users file must hold the same credentials); with a router and no auth_dir, no
    # authentication.
    auth: bool = True
    auth_dir: str | None = None
    tls: bool = False  # direct links over mutual TLS (swarm.transport.certs; needs auth)
    lease_ms: int | None = None  # Zenoh link lease (swarm.transport.session.DEFAULT_LEASE_MS when None)


#: RunSpec.of's names for the run's settings, as resolve_run spells them (the old flat names of RunSpec).
_SETTINGS = {"maze": "maze", "strategy": "strategy", "params": "params", "robots": "robots", "seed": "seed",
             "max_ticks": "max_ticks", "stop_on_coverage": "stop_on_coverage", "clock": "clock",
             "tick_ms": "tick_ms", "starts": "starts", "profile": "profile", "radio": "radio_file",
             "loss": "loss", "range": "range_px", "loss_model": "loss_model", "loss_range": "loss_range_px",
             "loss_factor": "loss_factor", "burst_len": "burst_len", "wall_loss": "wall_loss"}


def spec_of(out: str | Path, **kw) -> RunSpec:
    """A RunSpec from the run's settings and the process options in one call (tests, benchmarks, notebooks):
    ``spec_of("runs/x", maze="2013japan", loss=0.05, seed=3, record=False)``.

    Raises:
        swarm.config.ConfigError: Settings that do not make a run.
    """
    settings = {_SETTINGS[k]: kw.pop(k) for k in list(kw) if k in _SETTINGS}
    return RunSpec(config=resolve_run(**settings), out=str(out), **kw)


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: Path

    def last_line(self) -> str:
        try:
            lines = [ln for ln in self.log_path.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return ""
        return lines[-1].strip() if lines else ""


def _spawn(name: str, args: list[str], log_dir: Path, env: dict[str, str], control: bool = False) -> Child:
    """Start ``python ARGS`` with its output in ``log_dir/NAME.log``. ``control``: keep its stdin and stdout as
    pipes (world ``--serve``: episode orders in, outcomes out; its log is then stderr alone)."""
    log_path = log_dir / f"{name.replace(' ', '-')}.log"
    log = open(log_path, "wb")
    try:
        pipe = subprocess.PIPE
        proc = subprocess.Popen([sys.executable, *args], stdout=pipe if control else log,
                                stderr=log if control else subprocess.STDOUT,
                                stdin=pipe if control else subprocess.DEVNULL, env=env, text=control or None,
                                bufsize=1 if control else -1)
    finally:
        log.close()  # the child holds its own copy of the descriptor
    return Child(name, proc, log_path)


def stop_children(children: list[Child], grace: float = 3.0) -> None:
    """End the children we started, by pid: SIGTERM, then SIGKILL after ``grace`` seconds."""
    for c in children:
        if c.proc.poll() is None:
            c.proc.terminate()
            try:  # a hung (SIGSTOPped) child acts on SIGTERM only once continued
                os.kill(c.proc.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
    end = time.monotonic() + grace
    for c in children:
        try:
            c.proc.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.proc.kill()
            c.proc.wait(timeout=5)


def run(spec: RunSpec) -> dict:
    """Run one episode as real processes; return its summary (also in ``spec.out``/summary.json).

    The configuration goes to world as ``OUT/config.json``; netem and the robots get only where to connect
    (world sends them their parts with tick 0).

    Raises:
        RunFailed: a process failed or the run exceeded ``spec.timeout``.
    """
    cfg = spec.config
    out = Path(spec.out)
    log_dir = out / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("summary.json", "metrics.csv", "trajectories.csv", "config.json", "recording.rrd"):
        (out / stale).unlink(missing_ok=True)
    # world rewrites it once everyone has joined (the same content: netem gets no radio flags from us).
    write_json(out / "config.json", {**cfg.to_json(), "run_id": spec.run_id, "record": spec.record})
    world_port, netem_port = free_port(spec.host), free_port(spec.host)
    proto = "tls" if spec.tls else "tcp"
    world_ep, netem_ep = endpoint(spec.host, world_port, proto), endpoint(spec.host, netem_port, proto)
    if spec.router:  # every process a client of one router
        where = {r: ["--mode", "client", "--connect", spec.router] for r in ("world", "netem", "robot")}
    else:  # direct links: world <- netem, robots -> world and netem
        where = {"world": ["--listen", world_ep], "netem": ["--listen", netem_ep, "--connect", world_ep],
                 "robot": ["--connect", world_ep, "--connect", netem_ep]}
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.pop("RERUN_RECORDING_ID", None)
    if spec.tls and not (spec.auth or spec.auth_dir):
        raise ValueError("tls needs authentication: its certificates live with the run's credentials")
    common = ["--run-id", spec.run_id]
    if spec.lease_ms is not None:
        common += ["--lease-ms", str(spec.lease_ms)]
    made_secrets = None
    if spec.auth_dir is not None:
        common += ["--auth", spec.auth_dir]
    elif spec.auth and not spec.router:
        from swarm.transport.access import write_secrets

        made_secrets = Path(tempfile.mkdtemp(prefix="mazeswarm-auth-"))
        write_secrets(made_secrets, cfg.robots, tls=spec.tls)
        common += ["--auth", str(made_secrets)]
    children: list[Child] = []
    try:
        world_args = ["-m", "world", *common, *where["world"], "--config", str(out / "config.json"),
                      "--out", str(out), "--tick-timeout", repr(spec.tick_timeout)]
        if not spec.record:
            world_args.append("--no-record")
        children.append(_spawn("world", world_args, log_dir, env))
        if not spec.router:
            _wait_listening(children[0], spec.host, world_port)
        children.append(_spawn("netem", ["-m", "netem", *common, *where["netem"], "--robots", str(cfg.robots)],
                               log_dir, env))
        if not spec.router:
            _wait_listening(children[1], spec.host, netem_port)
        for k in range(cfg.robots):
            children.append(_spawn(f"robot {k}", ["-m", "swarm.robot", *common, "--id", str(k), *where["robot"]],
                                   log_dir, env))
        _supervise(children, spec.timeout, spec.tolerate_robot_failures)
    except RunFailed:
        stop_children(children)
        if children and children[0].proc.returncode not in (0, None):
            repair_recording(out / "recording.rrd")
        raise
    finally:
        stop_children(children)
        if made_secrets is not None:
            shutil.rmtree(made_secrets, ignore_errors=True)
    return json.loads((out / "summary.json").read_text())


def repair_recording(path: Path, timeout: float = 120.0) -> bool:
    """Give a recording cut off by a killed world its footer (``rerun rrd optimize``), so viewers and
    ``rerun rrd verify`` accept it. The cut file is kept as ``recording.partial.rrd`` if repair fails."""
    if not path.exists() or path.stat().st_size == 0:
        return False
    rerun = Path(sys.executable).parent / "rerun"
    cli = str(rerun) if rerun.exists() else shutil.which("rerun")
    if cli is None:
        return False
    fixed = path.with_suffix(".repaired.rrd")
    try:
        with open(fixed, "wb") as f:
            done = subprocess.run([cli, "rrd", "optimize", str(path)], stdout=f, stderr=subprocess.DEVNULL,
                                  stdin=subprocess.DEVNULL, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired):
        fixed.unlink(missing_ok=True)
        return False
    if done.returncode != 0 or fixed.stat().st_size == 0:
        fixed.unlink(missing_ok=True)
        return False
    os.replace(path, path.with_suffix(".partial.rrd"))
    os.replace(fixed, path)
    return True


def _wait_listening(world: Child, host: str, port: int, timeout: float = 30.0) -> None:
    """Wait until a process accepts connections: one that connects earlier retries only after ~1 s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if world.proc.poll() is not None:
            raise RunFailed(f"world (pid {world.proc.pid}) exited with status {world.proc.returncode}: "
                            f"{world.last_line() or 'no output'} (log: {world.log_path})")
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.01)
    raise RunFailed(f"{world.name} did not listen on {host}:{port} within {timeout:g} s")


def _supervise(children: list[Child], timeout: float, tolerate_robots: bool = False) -> None:
    world = children[0]
    deadline = time.monotonic() + timeout
    tolerated: set[str] = set()
    while True:
        for c in children:
            code = c.proc.poll()
            if code is None or c.name in tolerated:
                continue
            if c is world and code == 0:
                # A robot world dropped as failed (hung, so its link lease ran out) is not waited for.
                failed = _failed_robots(world.log_path.parent.parent / "summary.json")
                if failed - tolerated and not tolerate_robots:
                    raise RunFailed(f"{', '.join(sorted(failed - tolerated))} stopped answering (its Zenoh link "
                                    f"lease ran out) and world dropped it; use --tolerate-robot-failures to accept "
                                    f"that (summary: {world.log_path.parent.parent / 'summary.json'})")
                _reap_after_world([o for o in children[1:] if o.name not in tolerated and o.name not in failed])
                return
            if code != 0 and tolerate_robots and c.name.startswith("robot"):
                # World sees the robot's liveliness token vanish and the run goes on without it.
                tolerated.add(c.name)
                continue
            if code != 0 or c is world:
                # Name the cause, not a victim: robots and netem exit because world (or netem) went first.
                for cause in children[:2]:
                    if cause.proc.poll() not in (None, 0):
                        c, code = cause, cause.proc.returncode
                        break
                raise RunFailed(f"{c.name} (pid {c.proc.pid}) exited with status {code}: "
                                f"{c.last_line() or 'no output'} (log: {c.log_path})")
            if c is not world and world.proc.poll() is None and code == 0:
                # A robot or netem ended cleanly while world still runs: world saw 'done' first or will fail.
                continue
        if time.monotonic() > deadline:
            raise RunFailed(f"run exceeded {timeout:g} s; world log: {world.log_path}")
        time.sleep(0.02)


def _failed_robots(summary: Path) -> set[str]:
    try:
        return {f"robot {k}" for k in json.loads(summary.read_text()).get("failed", {})}
    except (OSError, ValueError, AttributeError):
        return set()


def _reap_after_world(others: list[Child], grace: float = 15.0) -> None:
    """After world finished cleanly, the others exit on 'done'; a failure among them still fails the run."""
    end = time.monotonic() + grace
    for c in others:
        try:
            code = c.proc.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            continue  # stop_children ends it; the episode itself completed
        if code != 0:
            raise RunFailed(f"{c.name} (pid {c.proc.pid}) exited with status {code}: {c.last_line() or 'no output'}")
