"""Where a real run's time goes, per process and per thread, measured on the running processes.

    python -m experiments.profile_tick --robots 4
    python -m experiments.profile_tick --robots 64 --no-record --py-spy

Starts a real run (swarm.launch.run: world, netem, N robots; dfs, 5% loss, authentication on, recording on
unless ``--no-record``), waits for ``--warmup`` ticks (world's metrics.csv rows: each row is flushed as the
tick is recorded), then measures for ``--ticks`` ticks:

1. **per thread CPU**: every thread's run time from the kernel (``/proc/PID/task/TID/schedstat``, nanoseconds)
   before and after the window, divided by the ticks played: Zenoh's own threads (``rx-0``, ``tx-0``,
   ``net-0``, ``acc-0``), each Python thread (the subscriber callback threads zenoh-python starts, world's
   writer), Rerun's threads;
2. with ``--py-spy`` (``pip install py-spy``, the ``profile`` extra), after that window: a sampling profile
   (``py-spy record --native``, every Python thread) of world, netem and robot 0 for ``--seconds``; each
   on-CPU sample is charged to the innermost function of this project on its stack and the library it was in
   (zenoh, msgpack, numpy, rerun, ...); samples of threads waiting (channel, queue, lock, GIL) are counted
   apart.
   ``CPU ms/tick`` of a row is its share of the thread's samples times the thread's measured CPU per tick.

Sampling with native stacks pauses a process for each sample (milliseconds on a loaded machine), so the
profile is taken after the CPU window and only its shares are used. With ``--py-spy`` the run is made long
enough to outlast the profile and is then ended by SIGTERM to its world (started here, ended by pid).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

from swarm.flag_types import Parser, add_record, int_range, positive
from swarm.launch import run, spec_of

PROG = "python -m experiments.profile_tick"
# A sample whose stack holds one of these is a thread waiting, not working.
WAITING = ("9functions4park", "SimpleQueue_get", "Condition.wait", "Event.wait", "time_sleep", "epoll_wait",
           "clock_nanosleep", "select (")
GIL_WAIT = ("SuspendGIL", "take_gil", "PyEval_RestoreThread", "PyGILState_Ensure", "acquire_gil")
PROJECT = re.compile(r"\((?:swarm|world|netem|experiments)/[^)]*\)")
LIBRARIES = (("zenoh", "zenoh"), ("msgpack", "msgpack"), ("numpy", "numpy"), ("rerun", "rerun"),
             ("pyarrow", "pyarrow"), ("csv", "csv"), ("_io", "io"), ("json", "json"))


# ------------------------------------------------------------------------------------- processes, threads

def children(pid: int) -> dict[int, str]:
    """This process's children that are a run's processes: pid -> role (``world``, ``netem``, ``robot K``)."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) != pid:
                continue
            argv = (stat.parent / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except (OSError, IndexError, ValueError):
            continue
        if "-m" not in argv:
            continue
        module = argv[argv.index("-m") + 1]
        if module in ("world", "netem"):
            out[int(stat.parent.name)] = module
        elif module == "swarm.robot" and "--id" in argv:
            out[int(stat.parent.name)] = f"robot {argv[argv.index('--id') + 1]}"
    return out


def thread_times(pid: int) -> dict[int, tuple[str, int]]:
    """tid -> (thread name, CPU run time in ns so far) of every thread of ``pid`` (the kernel's schedstat)."""
    out = {}
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return out
    for task in tasks:
        try:
            out[int(task.name)] = ((task / "comm").read_text().strip(),
                                   int((task / "schedstat").read_text().split()[0]))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _rows(path: Path) -> int:
    try:
        with open(path, "rb") as f:
            return max(0, sum(1 for _ in f) - 1)
    except OSError:
        return 0


# ------------------------------------------------------------------------------------------ py-spy samples

@dataclass
class Profile:
    """One process's samples, by thread: on-CPU (function, library) counts and waiting samples."""

    working: dict[int, Counter]
    waiting: Counter  # tid -> waiting samples
    gil: Counter  # tid -> samples waiting for the GIL
    names: dict[int, str]  # tid -> a name saying what the thread runs


def library(frames: list[str]) -> str:
    """The library a sample was in: the innermost frame that is neither libc nor the interpreter."""
    for frame in reversed(frames):
        if "(libc.so" in frame or "(libpython" in frame or frame.startswith("0x"):
            continue
        if PROJECT.search(frame):
            return "python"
        for needle, name in LIBRARIES:
            if needle in frame:
                return name
        return "python"
    return "python"


def parse_raw(text: str) -> Profile:
    """py-spy's raw output with ``--threads`` (``thread (TID): NAME;frame;...;frame COUNT`` per line)."""
    working: dict[int, Counter] = defaultdict(Counter)
    waiting, gil = Counter(), Counter()
    roots: dict[int, Counter] = defaultdict(Counter)
    for line in text.splitlines():
        stack, _, count = line.rpartition(" ")
        m = re.match(r"thread \((\d+)\): [^;]*;?(.*)", stack)
        if not m or not count.isdigit():
            continue
        tid, frames, n = int(m.group(1)), m.group(2).split(";"), int(count)
        ours = [f for f in frames if PROJECT.search(f)]
        if ours:
            roots[tid][ours[0].split(" (")[0]] += n
        if any(w in f for f in frames for w in WAITING):
            waiting[tid] += n
        elif any(g in f for f in frames for g in GIL_WAIT):
            gil[tid] += n
        else:
            working[tid][(ours[-1].split(" (")[0] if ours else "(no project frame)", library(frames))] += n
    names = {tid: c.most_common(1)[0][0] for tid, c in roots.items()}
    return Profile(dict(working), waiting, gil, names)


def py_spy(pids: dict[str, int], seconds: int, rate: int, where: Path) -> dict[str, Profile]:
    """Sample every process in ``pids`` at once; their profiles by role."""
    exe = Path(sys.executable).parent / "py-spy"
    cli = str(exe) if exe.exists() else shutil.which("py-spy")
    if cli is None:
        raise SystemExit(f"{PROG}: error: --py-spy needs py-spy (pip install py-spy)")
    procs = {}
    for role, pid in pids.items():
        out = where / f"{role.replace(' ', '-')}.txt"
        procs[role] = (out, subprocess.Popen(
            [cli, "record", "--native", "--threads", "-r", str(rate), "-d", str(seconds),
             "-p", str(pid), "-f", "raw", "-o", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL))
    got = {}
    for role, (out, p) in procs.items():
        try:
            _, err = p.communicate(timeout=seconds + 60)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            continue
        if out.exists():
            got[role] = parse_raw(out.read_text(errors="replace"))
        else:
            print(f"py-spy on {role}: {err.decode(errors='replace').strip()[-300:]}", file=sys.stderr)
    return got


# ------------------------------------------------------------------------------------------ the command

def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=int_range(1, 256), default=4, help="team size (default 4)")
    p.add_argument("--warmup", type=int_range(1, 100_000), default=200,
                   help="ticks before measuring (default 200)")
    p.add_argument("--ticks", type=int_range(10, 10_000_000), default=None,
                   help="ticks of the CPU window (default: max(300, 12000 / robots))")
    p.add_argument("--seconds", type=int_range(1, 3600), default=15,
                   help="py-spy's sampling time (default 15)")
    p.add_argument("--rate", type=int_range(1, 1000), default=100,
                   help="py-spy samples per second (default 100)")
    p.add_argument("--py-spy", dest="spy", action="store_true", help="also sample world, netem and robot 0")
    p.add_argument("--maze", default="2013japan", help="maze (default 2013japan)")
    p.add_argument("--strategy", default="dfs", help="strategy (default dfs)")
    p.add_argument("--run-timeout", type=positive, default=600.0, help="bound on the whole run, seconds")
    p.add_argument("--save", default=None, metavar="DIR",
                   help="keep py-spy's raw profiles (flamegraph.pl input) in DIR")
    add_record(p, True)
    args = p.parse_args(argv)
    ticks = args.ticks or max(300, 12000 // args.robots)
    out = Path(tempfile.mkdtemp(prefix="mazeswarm-profile-"))
    total = args.warmup + ticks + (1_000_000 if args.spy else 50)
    result: dict = {}

    def play() -> None:
        try:
            result["summary"] = run(spec_of(out, maze=args.maze, strategy=args.strategy, robots=args.robots,
                                            loss=0.05, seed=1, max_ticks=total, stop_on_coverage=False,
                                            record=args.record, timeout=args.run_timeout))
        except Exception as e:  # reported below; the run's own processes are reaped by run()
            result["error"] = f"{type(e).__name__}: {e}"

    runner = threading.Thread(target=play, name="run", daemon=True)
    runner.start()
    deadline = time.monotonic() + args.run_timeout
    metrics = out / "metrics.csv"

    def wait_rows(n: int) -> bool:
        while _rows(metrics) < n:
            if not runner.is_alive() or time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    try:
        if not wait_rows(args.warmup):
            raise SystemExit(f"{PROG}: the run ended before tick {args.warmup}: {result.get('error', '')}")
        procs = children(os.getpid())
        before = {pid: thread_times(pid) for pid in procs}
        r0, w0 = _rows(metrics), time.monotonic()
        if not wait_rows(r0 + ticks):
            raise SystemExit(f"{PROG}: the run ended inside the window: {result.get('error', '')}")
        after = {pid: thread_times(pid) for pid in procs}
        r1, w1 = _rows(metrics), time.monotonic()
        played = r1 - r0
        rate = played / (w1 - w0)
        profiles: dict[str, Profile] = {}
        if args.spy:
            by_role = {role: pid for pid, role in procs.items() if role in ("world", "netem", "robot 0")}
            profiles = py_spy(by_role, args.seconds, args.rate, out)
            if args.save:
                Path(args.save).mkdir(parents=True, exist_ok=True)
                for raw in out.glob("*.txt"):
                    shutil.copy(raw, Path(args.save) / f"{args.robots}-{raw.name}")
            world = next(pid for pid, role in procs.items() if role == "world")
            if runner.is_alive():
                result["stopped"] = True
                os.kill(world, signal.SIGTERM)  # ends the run (world fails it "interrupted"; all reaped)
        runner.join(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        if not runner.is_alive():
            shutil.rmtree(out, ignore_errors=True)
    rec = "on" if args.record else "off"
    print(f"{args.robots} robots, {args.strategy}, maze {args.maze}, recording {rec}: "
          f"{played} ticks at {rate:,.0f} ticks/s (CPU window); per thread CPU from "
          f"/proc/PID/task/TID/schedstat")
    report_threads(procs, before, after, played, profiles)
    if profiles:
        report_profiles(procs, before, after, played, profiles)
    if "error" in result and not result.get("stopped"):
        print(f"the run failed: {result['error']}", file=sys.stderr)
        return 1
    return 0


def _per_thread(procs, before, after, played) -> dict[int, dict[int, tuple[str, float]]]:
    """pid -> tid -> (name, CPU us per tick) over the window."""
    out: dict[int, dict[int, tuple[str, float]]] = {}
    for pid in procs:
        out[pid] = {tid: (name, (ns - before[pid][tid][1]) / 1e3 / played)
                    for tid, (name, ns) in after[pid].items() if tid in before[pid]}
    return out


def report_threads(procs, before, after, played, profiles) -> None:
    cpu = _per_thread(procs, before, after, played)
    robots = [pid for pid, role in procs.items() if role.startswith("robot ")]
    shown = [pid for pid, role in procs.items() if role in ("world", "netem")] + robots[:1]
    for pid in shown:
        role = procs[pid]
        names = profiles[role].names if role in profiles else {}
        total = sum(us for _, us in cpu[pid].values())
        print(f"\n{role} (pid {pid}): {total:,.1f} us CPU per tick")
        for tid, (name, us) in sorted(cpu[pid].items(), key=lambda kv: -kv[1][1]):
            if us >= 0.5:
                print(f"  {us:>9,.1f} us  {name:<16} {names.get(tid, '')}")
    if len(robots) > 1:
        totals = [sum(us for _, us in cpu[pid].values()) for pid in robots]
        print(f"\nrobots: {sum(totals):,.1f} us CPU per tick in all ({len(robots)}; "
              f"{min(totals):,.1f} to {max(totals):,.1f} each)")


def report_profiles(procs, before, after, played, profiles: dict[str, Profile]) -> None:
    cpu = _per_thread(procs, before, after, played)
    pids = {role: pid for pid, role in procs.items()}
    for role, prof in profiles.items():
        threads = cpu[pids[role]]
        rows: Counter = Counter()
        for tid, counts in prof.working.items():
            n = sum(counts.values())
            us = threads.get(tid, ("", 0.0))[1]
            for key, c in counts.items():
                rows[key] += us * c / n
        shown = sum(rows.values())
        work = sum(sum(c.values()) for c in prof.working.values())
        print(f"\n{role}: py-spy, {work} on-CPU samples ({sum(prof.waiting.values())} waiting, "
              f"{sum(prof.gil.values())} waiting for the GIL) over the Python threads; "
              f"{shown:,.1f} us per tick of their measured CPU")
        print(f"  {'us/tick':>9}  {'share':>5}  {'in':<8} innermost function of this project")
        for (fn, lib), us in rows.most_common(16):
            print(f"  {us:>9,.1f}  {us / shown:>5.0%}  {lib:<8} {fn}")


if __name__ == "__main__":
    sys.exit(main())
