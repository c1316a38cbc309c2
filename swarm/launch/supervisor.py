"""Start, supervise and stop the processes of one run (world, netem, one per robot).

Every child is started by pid and ended by pid: SIGTERM, then SIGKILL after a grace period. Children also get
PR_SET_PDEATHSIG, so even a SIGKILLed launcher leaves no orphans behind. A child that exits early or with an
error ends the whole run with a message naming it and the last line of its log.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from swarm.config import RunConfig, resolve_run
from swarm.launch import timeouts
from swarm.transport.runtime import LAUNCHER_PID
from swarm.transport.session import endpoint, free_port
from world.artifacts import PARTIAL_RECORDING, RECORDING, write_json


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
    lease_ms: int | None = None  # Zenoh link lease (None: swarm.launch.timeouts.lease_ms of the team)
    join_timeout: float | None = None  # processes finding each other (None: swarm.launch.timeouts.join_timeout)


#: spec_of's names for the run's settings, as resolve_run spells them (the old flat names of RunSpec).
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
        """The last line the process itself wrote: lines of the Rust libraries' logging (Rerun, Zenoh: an
        ISO timestamp first) that follow it on the way out say nothing about why it ended."""
        try:
            lines = [ln for ln in self.log_path.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return ""
        own = [ln for ln in lines if not _LIBRARY_LOG.match(ln)]
        return (own or lines)[-1].strip() if lines else ""


#: A line of tracing output from a Rust library (optionally ANSI-coloured): ``2026-12-20T16:57:41.09Z ERROR ...``.
_LIBRARY_LOG = re.compile(r"^(?:\x1b\[[0-9;]*m)?\d{4}-\d\d-\d\dT\d\d:\d\d")


def _spawn(name: str, args: list[str], log_dir: Path, env: dict[str, str], control: bool = False,
           credentials: dict[str, str] | None = None) -> Child:
    """Start ``python ARGS`` with its output in ``log_dir/NAME.log``. ``control``: keep its stdin and stdout as
    pipes (world ``--serve``: episode orders in, outcomes out; its log is then stderr alone). ``credentials``:
    the files of its Zenoh credentials, handed over on an inherited anonymous memory file (``--auth fd:N``), so
    that no secret touches the disk (swarm.transport.access.handover)."""
    log_path = log_dir / f"{name.replace(' ', '-')}.log"
    env = {**env, LAUNCHER_PID: str(os.getpid())}  # a child that outlives us while starting exits at once
    fds: tuple[int, ...] = ()
    if credentials is not None:
        from swarm.transport.access import handover

        fd = handover(credentials)
        fds = (fd,)
        args = [*args, "--auth", f"fd:{fd}"]
    log = open(log_path, "wb")
    try:
        pipe = subprocess.PIPE
        proc = subprocess.Popen([sys.executable, *args], stdout=pipe if control else log,
                                stderr=log if control else subprocess.STDOUT,
                                stdin=pipe if control else subprocess.DEVNULL, env=env, text=control or None,
                                bufsize=1 if control else -1, pass_fds=fds)
    finally:
        log.close()  # the child holds its own copy of the descriptor
        for fd in fds:
            os.close(fd)
    return Child(name, proc, log_path)


def credentials_for(secrets, name: str) -> dict[str, str] | None:
    """What one process of a run needs of its credentials (None without authentication): its own password
    (and key and certificate with TLS); world and netem, which accept links, also the users file."""
    if secrets is None:
        return None
    from swarm.transport.access import USERS_FILE

    user = name.replace(" ", "-")  # "robot 3" -> "robot-3"
    files = secrets.subset([user])
    if name in ("world", "netem"):
        files[USERS_FILE] = secrets._read(USERS_FILE)
    return files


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


def run(spec: RunSpec, started: list[Child] | None = None) -> dict:
    """Run one episode as real processes; return its summary (also in ``spec.out``/summary.json).

    The configuration goes to world as ``OUT/config.json``; netem and the robots get only where to connect
    (world sends them their parts with tick 0). ``started``: a list this fills with the processes as they
    start, so another thread can end the run by their pids (a sweep that got SIGTERM).

    Raises:
        RunFailed: a process failed or the run exceeded ``spec.timeout``.
    """
    cfg = spec.config
    out = Path(spec.out)
    log_dir = out / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("summary.json", "metrics.csv", "trajectories.csv", "config.json", RECORDING, PARTIAL_RECORDING):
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
    # Large teams start and run slower (more processes per CPU): bounds that grow with the team.
    lease = spec.lease_ms if spec.lease_ms is not None else timeouts.lease_ms(cfg.robots,
                                                                              tick_timeout=spec.tick_timeout)
    join = spec.join_timeout if spec.join_timeout is not None else timeouts.join_timeout(cfg.robots)
    common = ["--run-id", spec.run_id, "--lease-ms", str(lease), "--join-timeout", repr(join)]
    secrets = None  # fresh credentials, in memory only: each child gets its own on a descriptor
    if spec.auth_dir is not None:
        common += ["--auth", spec.auth_dir]
    elif spec.auth and not spec.router:
        from swarm.transport.access import make_secrets

        secrets = make_secrets(cfg.robots, tls=spec.tls)
    children: list[Child] = started if started is not None else []
    try:
        world_args = ["-m", "world", *common, *where["world"], "--config", str(out / "config.json"),
                      "--out", str(out), "--tick-timeout", repr(spec.tick_timeout)]
        if spec.tolerate_robot_failures:
            world_args.append("--tolerate-robot-failures")
        if not spec.record:
            world_args.append("--no-record")
        children.append(_spawn("world", world_args, log_dir, env, credentials=credentials_for(secrets, "world")))
        if not spec.router:
            _wait_listening(children[0], spec.host, world_port)
        children.append(_spawn("netem", ["-m", "netem", *common, *where["netem"], "--robots", str(cfg.robots)],
                               log_dir, env, credentials=credentials_for(secrets, "netem")))
        if not spec.router:
            _wait_listening(children[1], spec.host, netem_port)
        for k in range(cfg.robots):
            # --strategy: each robot imports its strategy as it starts, before it joins, not inside tick 0
            # (with 128 robots on 2 cores those imports kept tick 0's callbacks busy past the link lease).
            robot_args = ["-m", "swarm.robot", *common, "--id", str(k), *where["robot"],
                          "--step-timeout", repr(spec.tick_timeout),  # a hung strategy names itself
                          "--strategy", cfg.strategy_spec]
            children.append(_spawn(f"robot {k}", robot_args,
                                   log_dir, env, credentials=credentials_for(secrets, f"robot {k}")))
        _supervise(children, spec.timeout, spec.tolerate_robot_failures)
    finally:
        stop_children(children)
        repair_recording(out)  # a recording world could not close (it died or was ended) is repaired
    return json.loads((out / "summary.json").read_text())


def repair_recording(out: Path, timeout: float = 120.0) -> bool:
    """Repair the recording of a run that world could not close (killed, or ended by a signal).

    world records to ``recording.partial.rrd`` and renames it ``recording.rrd`` only once the file is complete
    (world.process), so a cut-off recording is always marked by its name. This writes a repaired copy as
    ``recording.rrd`` (``rerun rrd optimize`` adds what viewers and ``rerun rrd verify`` need) and keeps the
    cut file beside it. Returns whether a repair was made.
    """
    cut, path = out / PARTIAL_RECORDING, out / RECORDING
    if path.exists() or not cut.exists() or cut.stat().st_size == 0:
        return False
    rerun = Path(sys.executable).parent / "rerun"
    cli = str(rerun) if rerun.exists() else shutil.which("rerun")
    if cli is None:
        return False
    fixed = out / "recording.repaired.rrd"
    try:
        with open(fixed, "wb") as f:
            done = subprocess.run([cli, "rrd", "optimize", str(cut)], stdout=f, stderr=subprocess.DEVNULL,
                                  stdin=subprocess.DEVNULL, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired):
        fixed.unlink(missing_ok=True)
        return False
    if done.returncode != 0 or fixed.stat().st_size == 0:
        fixed.unlink(missing_ok=True)
        return False
    os.replace(fixed, path)
    return True


def _wait_listening(world: Child, host: str, port: int, timeout: float = 30.0) -> None:
    """Wait until a process accepts connections: one that connects earlier retries only after ~1 s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if world.proc.poll() is not None:
            raise RunFailed(describe(world))
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.01)
    raise RunFailed(f"{world.name} did not listen on {host}:{port} within {timeout:g} s")


def describe(c: Child) -> str:
    """One line on what became of a child: killed by which signal, or its exit status and last log line, or
    the state of a process that is still there (a hung one: stopped, or running but silent)."""
    code = c.proc.poll()
    if code is not None and code < 0:
        try:
            sig = signal.Signals(-code).name
        except ValueError:
            sig = f"signal {-code}"
        return f"{c.name} (pid {c.proc.pid}) was killed by {sig} (log: {c.log_path})"
    if code is not None:
        said = c.last_line() or "no output" + _full_disk(c.log_path)
        return f"{c.name} (pid {c.proc.pid}) exited with status {code}: {said} (log: {c.log_path})"
    state = process_state(c.proc.pid)
    what = {"T": "stopped by a signal (SIGSTOP?)", "t": "stopped by a debugger", "D": "stuck in the kernel",
            "Z": "a zombie"}.get(state, "running but silent")
    return f"{c.name} (pid {c.proc.pid}) is hung: {what} (log: {c.log_path})"


def _full_disk(log_path: Path) -> str:
    """Why a process may have said nothing: its log's disk is full (so was what it tried to write)."""
    try:
        st = os.statvfs(log_path.parent)
    except OSError:
        return ""
    if st.f_bavail == 0:
        return f" (its log could not be written: no space left on device holding {log_path.parent})"
    return ""


def process_state(pid: int) -> str:
    """The one-letter state of a process (Linux /proc: R running, S sleeping, T stopped, ...), '' if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""


_ROBOT_GONE = re.compile(r"robot (\d+) stopped answering")


def _world_failure(children: list[Child]) -> str:
    """Why a run failed when world exited with an error: the process world blames (netem, or a robot that
    stopped answering) named with its own fate; world's own fate (a signal, its last line) otherwise."""
    world = children[0]
    last = world.last_line()
    if world.proc.poll() is not None and world.proc.poll() < 0:
        return describe(world)  # killed: whatever it last logged says nothing about why
    if "netem left the run" in last and len(children) > 1:
        return f"{describe(children[1])}; world: {last}"
    if _STALLED in last:
        # Stalled waiting for a robot's batch: a robot whose strategy hangs fails itself as world gives up
        # (swarm.robot's --step-timeout is the run's tick timeout); name it rather than world, if it does.
        robot = _first_failed_robot(children, time.monotonic() + STALL_GRACE)
        if robot is not None:
            return f"{describe(robot)}; world: {last}"
    m = _ROBOT_GONE.search(last)
    if m:
        robot = next((c for c in children if c.name == f"robot {m.group(1)}"), None)
        if robot is not None:
            # Its link closes as it exits: a robot that failed (its strategy raised, say) may still be ending
            # when world reports it, so give it a moment to exit and say why before calling it hung.
            try:
                robot.proc.wait(timeout=EXIT_GRACE)
            except subprocess.TimeoutExpired:
                pass
            return f"{describe(robot)}; world: {world.last_line()}"
    return describe(world)


_STALLED = "stalled for"  # world's words for a tick that timed out (world.process.play)
STALL_GRACE = 5.0  # seconds to wait, after world gave up on a tick, for the robot that hung to say so
EXIT_GRACE = 5.0  # seconds to wait for a robot whose link closed to exit, before it is called hung


def _first_failed_robot(children: list[Child], deadline: float) -> Child | None:
    """The first robot that exits with an error before ``deadline`` (None if none does)."""
    robots = [c for c in children if c.name.startswith("robot")]
    while True:
        for c in robots:
            code = c.proc.poll()
            if code is not None and code != 0:
                return c
        if time.monotonic() > deadline:
            return None
        time.sleep(0.02)


def _supervise(children: list[Child], timeout: float, tolerate_robots: bool = False) -> None:
    world = children[0]
    deadline = time.monotonic() + timeout
    tolerated: set[str] = set()
    while True:
        for c in children:
            code = c.proc.poll()
            if code is None or c.name in tolerated:
                continue
            if c is world:
                if code != 0:
                    raise RunFailed(_world_failure(children))
                # A robot world dropped as failed (tolerated: hung, so its link lease ran out) is not waited for.
                failed = _failed_robots(world.log_path.parent.parent / "summary.json")
                _reap_after_world([o for o in children[1:] if o.name not in tolerated and o.name not in failed])
                return
            if code != 0 and tolerate_robots and c.name.startswith("robot"):
                # World sees the robot's liveliness token vanish and the run goes on without it.
                tolerated.add(c.name)
                continue
            if code != 0:
                # Name the cause, not a victim: robots exit because netem or world went first (a world that
                # failed, e.g. on a full disk, may still be closing its sessions when its robots have gone).
                try:
                    world_code = world.proc.wait(timeout=WORLD_GRACE_S)
                except subprocess.TimeoutExpired:
                    world_code = None
                if world_code not in (None, 0):  # world names netem itself when netem left first
                    raise RunFailed(_world_failure(children))
                netem = children[1]
                raise RunFailed(describe(netem if netem.proc.poll() not in (None, 0) else c))
            # A robot or netem ended cleanly while world still runs: world saw 'done' first or will fail.
        if time.monotonic() > deadline:
            raise RunFailed(f"run exceeded {timeout:g} s; world log: {world.log_path}")
        time.sleep(0.02)


#: How long a robot or netem that failed waits for world to be found the cause (world exiting too).
WORLD_GRACE_S = 2.0


def _failed_robots(summary: Path) -> set[str]:
    try:
        return {f"robot {k}" for k in json.loads(summary.read_text()).get("failed", {})}
    except (OSError, ValueError, AttributeError):
        return set()


def _reap_after_world(others: list[Child], grace: float = 15.0) -> None:
    """After world finished cleanly, the others exit on 'done'; a failure among them still fails the run,
    except one that only saw world go (its liveliness token can overtake 'done' on a loaded machine: world
    had finished and written everything, so the episode is complete)."""
    end = time.monotonic() + grace
    for c in others:
        try:
            code = c.proc.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            continue  # stop_children ends it; the episode itself completed
        if code != 0 and not (code == 1 and c.last_line().endswith(LOST_WORLD_TAIL)):
            raise RunFailed(describe(c))


#: How a robot's or netem's last log line ends when it saw world's token vanish (swarm.robot.process).
LOST_WORLD_TAIL = "longer than the link lease)"
