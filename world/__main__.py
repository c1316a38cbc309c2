"""``python -m world``: the world process (see world.process).

Its run configuration comes from ``--config FILE`` (what ``python -m swarm.run`` writes) or from the run flags
(``--maze``, ``--strategy``, ``--loss`` ...: compose and hand-assembled runs); netem's radio flags, if any,
are merged in once netem has joined (swarm.config). With ``--serve`` world plays episode after episode through
the same netem and robot processes (a persistent swarm, swarm.launch.Swarm): it reads one JSON line per
episode on stdin, ``{"config": CONFIG, "out": DIR, "record": BOOL}``, and answers on stdout with one JSON line
per episode, ``{"episode": E, "ok": BOOL, "error": ...}`` (after ``{"ready": true}`` once everyone joined);
the end of stdin ends the swarm.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path

from swarm.config import RADIO_FIELDS, ConfigError, RunConfig, load_config_maze, read_config
from swarm.run_flags import add_run_flags, config_from_args, radio_given
from swarm.flag_types import Parser, add_record, input_file, int_range, non_negative, output_dir
from swarm.paths import MAX_CONFIG_BYTES, check_output_dir
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.runtime import Fatal, die_with_parent, log
from world.artifacts import disk_error
from world.process import Order, run

PROG = "python -m world"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="The world process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--config", default=None, metavar="FILE", type=input_file(MAX_CONFIG_BYTES),
                   help="the run's configuration (a config.json written by python -m swarm.run); "
                        "instead of the run flags below")
    add_run_flags(p)
    p.add_argument("--out", default=None, type=output_dir,
                   help="output folder of the run's files, new or writable (not with --serve)")
    add_record(p, True)
    p.add_argument("--grpc-port", type=int_range(1, 65535), default=None, help="also serve the recording live (gRPC)")
    p.add_argument("--web-port", type=int_range(1, 65535), default=None,
                   help="also serve Rerun's web viewer on this port (needs --grpc-port)")
    p.add_argument("--viewer-bind", default="127.0.0.1",
                   help="address the recording's gRPC server binds to (rerun 0.41's web server always binds 0.0.0.0)")
    p.add_argument("--viewer-host", default="localhost", help="host name in the printed viewer URL")
    p.add_argument("--linger", type=non_negative, default=0.0,
                   help="seconds to keep serving the live viewer after the run ended")
    p.add_argument("--tick-timeout", type=non_negative, default=30.0,
                   help="lockstep: fail the run when a tick waits this long (seconds) for a live robot")
    p.add_argument("--tolerate-robot-failures", action="store_true",
                   help="a robot that dies or hangs leaves the run (recorded in summary.json) instead of failing "
                        "it at once")
    p.add_argument("--serve", action="store_true",
                   help="play episodes read as JSON lines from stdin through the same processes (a persistent "
                        "swarm of --robots robots; see the module docstring)")
    # --maze is required unless --config gives it: the shared run flags declare it required, so relax it here.
    for action in p._actions:
        if action.dest == "maze":
            action.required = False
    args = p.parse_args(argv)
    if args.web_port is not None and args.grpc_port is None:
        p.error("--web-port needs --grpc-port (the web viewer reads the gRPC stream)")
    if args.serve:
        if args.config is not None or args.maze is not None:
            p.error("--serve takes its episodes from stdin, not --config or --maze")
        if args.grpc_port is not None or args.linger:
            p.error("--serve records to files only (no --grpc-port, no --linger)")
        robots, orders = args.robots, episodes_from(sys.stdin)
    else:
        if args.out is None:
            p.error("give --out DIR (the run's files)")
        try:
            if args.config is not None:
                if args.maze is not None:
                    p.error("give --config or the run flags (--maze ...), not both")
                cfg = read_config(args.config)
                world_radio = {k: v for k, v in cfg.radio.to_dict().items() if k in RADIO_FIELDS}
            else:
                if args.maze is None:
                    p.error("give --maze (or --config FILE)")
                cfg = config_from_args(args)
                world_radio = radio_given(args)
            load_config_maze(cfg)  # readable and the configuration's before anything starts
        except ConfigError as e:
            p.error(str(e))
        robots, orders = cfg.robots, iter([Order(cfg, world_radio, Path(args.out), args.record)])
    conf = zenoh_config(p, args, user="world", listener="world", robots=robots)
    die_with_parent()
    sys.setswitchinterval(1e-4)  # hand the GIL to Zenoh callbacks quickly while the writer thread records
    try:
        return run(args, orders, robots, conf, report_line if args.serve else None)
    except Fatal as e:
        log("world", f"error: {e}")
        return 1
    except OSError as e:  # the disk (full, read-only) under the run's files: one line, not a traceback
        if (why := disk_error(e, args.out)) is None:
            raise
        try:
            log("world", f"error: {why}")
        except OSError:  # the log is on the same full disk: the launcher checks the disk itself
            pass
        return 1


def report_line(obj: dict) -> None:
    """One JSON line on stdout, the persistent swarm's answer channel."""
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def episodes_from(lines) -> Iterator[Order]:
    """The orders of ``--serve``, one JSON line each; a malformed line ends the swarm with one line (Fatal)."""
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            msg = json.loads(line)
            cfg = RunConfig.from_json(msg["config"], where=f"stdin line {n}")
            out = Path(check_output_dir(str(msg["out"])))
            record = msg.get("record", False)
            if not isinstance(record, bool):  # "false" is a string, and a string is not a boolean
                raise ValueError(f"record must be true or false, got {record!r}")
        except (ValueError, KeyError, TypeError) as e:
            raise Fatal(f"stdin line {n}: not an episode order: {' '.join(str(e).split())}") from None
        yield Order(cfg, {k: v for k, v in cfg.radio.to_dict().items() if k in RADIO_FIELDS}, out, record)


if __name__ == "__main__":
    sys.exit(main())
