"""``python -m world``: the world process (see world.process).

Its run configuration comes from ``--config FILE`` (what ``python -m swarm.run`` writes) or from the run flags
(``--maze``, ``--strategy``, ``--loss`` ...: compose and hand-assembled runs); netem's radio flags, if any,
are merged in once netem has joined (swarm.config).
"""

from __future__ import annotations

import sys

from swarm.cli import MAX_CONFIG_BYTES, Parser, add_record, input_file, int_range, non_negative, output_dir
from swarm.config import (
    RADIO_FIELDS,
    ConfigError,
    add_run_flags,
    config_from_args,
    load_config_maze,
    radio_given,
    read_config,
)
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.runtime import Fatal, die_with_parent, log

PROG = "python -m world"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="The world process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--config", default=None, metavar="FILE", type=input_file(MAX_CONFIG_BYTES),
                   help="the run's configuration (a config.json written by python -m swarm.run); "
                        "instead of the run flags below")
    add_run_flags(p)
    p.add_argument("--out", required=True, type=output_dir,
                   help="output folder of the run's files (new or writable)")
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
    # --maze is required unless --config gives it: the shared run flags declare it required, so relax it here.
    for action in p._actions:
        if action.dest == "maze":
            action.required = False
    args = p.parse_args(argv)
    if args.web_port is not None and args.grpc_port is None:
        p.error("--web-port needs --grpc-port (the web viewer reads the gRPC stream)")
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
        maze = load_config_maze(cfg)
    except ConfigError as e:
        p.error(str(e))
    conf = zenoh_config(p, args, user="world", listener="world", robots=cfg.robots)
    die_with_parent()
    sys.setswitchinterval(1e-4)  # hand the GIL to Zenoh callbacks quickly while the writer thread records
    from world.process import run

    try:
        return run(args, cfg, world_radio, maze, conf)
    except Fatal as e:
        log("world", f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
