"""``python -m swarm.run``: one run of the swarm as real processes (DESIGN section 7).

    python -m swarm.run --maze 2012japan-ef --strategy dfs --robots 4 --loss 0.05 --range 1500 \
        --seed 1 --max-ticks 1000 --out runs/demo

starts world, netem and one process per robot, supervises them, writes DIR (config.json, metrics.csv,
trajectories.csv, summary.json, recording.rrd, logs/) and prints the summary.
"""

from __future__ import annotations

import signal
import sys
import time

from swarm.config import ConfigError
from swarm.run_flags import add_run_flags, config_from_args
from swarm.flag_types import Parser, add_record, int_range, non_negative, output_dir, positive
from swarm.launch.capacity import CapacityError, check_team
from swarm.launch.supervisor import RunFailed, RunSpec, run
from swarm.paths import PathError, check_output_dir

PROG = "python -m swarm.run"


def format_summary(s: dict) -> str:
    def pct(v):
        return "-" if v is None else f"{100 * v:.1f}%"

    comm = s.get("comm", {})
    lines = [
        f"maze {s['maze']} ({s['maze_id']}), strategy {s['strategy']}, {s['robots']} robots, "
        f"loss {s['loss']:g}, range {s['range']:g} px, seed {s['seed']}",
        f"ticks {s['ticks']} (end: {s['end']}), coverage {pct(s['coverage'])} of {s['reachable']} reachable cells, "
        f"overlap {pct(s['overlap'])}",
        "ticks to 33/66/99%: " + " / ".join("-" if s[k] is None else str(s[k])
                                            for k in ("ticks_to_33", "ticks_to_66", "ticks_to_99")),
        f"coverage at 100/400: {pct(s['coverage_at_100'])} / {pct(s['coverage_at_400'])}; "
        f"overlap at 100/400: {pct(s['overlap_at_100'])} / {pct(s['overlap_at_400'])}",
        f"radio: {comm.get('msgs_tx', 0)} messages ({comm.get('bytes_tx', 0)} bytes) sent; deliveries "
        f"{comm.get('msgs_delivered', 0)} of {comm.get('msgs_sent', 0)}, dropped by range "
        f"{comm.get('msgs_dropped_range', 0)}, by loss {comm.get('msgs_dropped_loss', 0)}, still in flight "
        f"{comm.get('msgs_in_flight', 0)}",
        f"wall {s['wall_s']} s ({s['ticks_per_s']} ticks/s), clock {s.get('clock', 'lockstep')}, tick latency "
        f"p50 {s.get('tick_latency_ms', {}).get('p50', '-')} ms, p95 {s.get('tick_latency_ms', {}).get('p95', '-')} ms",
    ]
    if s.get("missed_deadlines"):
        lines.append(f"missed deadlines: {s['missed_deadlines']} (robot: count {s['missed_by_robot']}); robots stayed")
    if not s.get("deterministic", True):
        lines.append("real-time clock: results are not reproducible")
    if s.get("failed"):
        lines.append("failed robots (robot: tick): " + ", ".join(f"{k}: {v}" for k, v in s["failed"].items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="Run one mazeswarm episode as real processes.")
    add_run_flags(p)
    p.add_argument("--out", default=None, type=output_dir,
                   help="output folder, new or writable (default runs/<time>-<maze>-<strategy>)")
    add_record(p, True)
    p.add_argument("--run-timeout", type=non_negative, default=600.0,
                   help="bound on the whole run, seconds (default 600)")
    p.add_argument("--tolerate-robot-failures", action="store_true",
                   help="a robot that dies leaves the run (recorded in summary.json) instead of failing it")
    p.add_argument("--tick-timeout", type=positive, default=30.0,
                   help="lockstep: fail the run when a tick waits this long (seconds) for a live robot")
    p.add_argument("--lease-ms", type=int_range(500, 600_000), default=None,
                   help="Zenoh link lease: a hung process counts as gone after this long (default: 2000, "
                        "more for large teams, swarm.launch.timeouts)")
    p.add_argument("--join-timeout", type=positive, default=None,
                   help="seconds the processes may take to find each other (default: 60, more for large "
                        "teams, swarm.launch.timeouts)")
    p.add_argument("--no-auth", dest="auth", action="store_false",
                   help="skip Zenoh authentication and access control (on by default: fresh credentials per run)")
    p.add_argument("--tls", action="store_true",
                   help="carry every link over mutual TLS with per-run certificates (encrypted; see README Security)")
    p.add_argument("--oversubscribe", action="store_true",
                   help="start the team even if it needs more processes or memory than this machine has "
                        "(swarm.launch.capacity: at most 64 processes per CPU, ~32 MiB per robot)")
    p.add_argument("--accept-suspect", action="store_true",
                   help="exit 0 even when the results are suspect (messages from outside the run were dropped "
                        "and counted; README Security): the summary still says so")
    args = p.parse_args(argv)
    if args.tls and not args.auth:
        p.error("--tls needs authentication (drop --no-auth)")
    try:
        cfg = config_from_args(args)  # everything checked before anything starts
    except ConfigError as e:
        p.error(str(e))
    if not args.oversubscribe:
        try:
            check_team(cfg.robots)
        except CapacityError as e:
            p.error(str(e))
    out = args.out or f"runs/{time.strftime('%Y%m%d-%H%M%S')}-{cfg.maze}-{cfg.strategy_id}"
    try:
        check_output_dir(out)
    except PathError as e:
        p.error(f"--out: {e}")
    spec = RunSpec(config=cfg, out=out, record=args.record, timeout=args.run_timeout,
                   tolerate_robot_failures=args.tolerate_robot_failures, tick_timeout=args.tick_timeout,
                   lease_ms=args.lease_ms, join_timeout=args.join_timeout, auth=args.auth, tls=args.tls)
    # SIGTERM ends the run like Ctrl-C: every child is stopped by pid and a cut recording repaired (finally).
    signal.signal(signal.SIGTERM, _terminated)
    try:
        summary = run(spec)
    except RunFailed as e:
        print(f"{PROG}: run failed: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; processes stopped", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{PROG}: terminated (SIGTERM); processes stopped", file=sys.stderr)
        return 143
    print(format_summary(summary))
    print(f"wrote {out}/ (config.json, metrics.csv, trajectories.csv, summary.json"
          f"{', recording.rrd' if args.record else ''})")
    if summary.get("suspect"):
        print(f"{PROG}: results are suspect: {summary['suspect']}", file=sys.stderr)
        return 0 if args.accept_suspect else EXIT_SUSPECT
    return 0


#: Exit status of a run that completed but whose results are suspect (summary.json "suspect").
EXIT_SUSPECT = 3


class Terminated(BaseException):
    """The launcher got SIGTERM (not an Exception: nothing may swallow it on the way out)."""


def _terminated(signum, frame) -> None:  # noqa: ARG001
    raise Terminated()


if __name__ == "__main__":
    sys.exit(main())
