"""``python -m world``: the world process (see world.process)."""

from __future__ import annotations

import sys

from netem.config import add_radio_flags
from netem.core import PROFILES
from swarm.cli import Parser, int_range, non_negative, positive, probability
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.runtime import Fatal, die_with_parent, log
from world.maze import MazeError, load_maze


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m world", description="The world process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--maze", required=True)
    p.add_argument("--robots", type=int_range(1, 4096), default=4)
    p.add_argument("--strategy", default="dfs", help="recorded in config.json and summary.json")
    p.add_argument("--loss", type=probability, default=0.0)
    p.add_argument("--range", type=non_negative, default=1500.0)
    p.add_argument("--profile", choices=sorted(PROFILES), default="paper")
    add_radio_flags(p)  # recorded, resolved, in config.json (netem.config.profile_from_args)
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1)
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000)
    p.add_argument("--out", required=True)
    p.add_argument("--record", action="store_true", default=True)
    p.add_argument("--no-record", dest="record", action="store_false", help="skip the Rerun recording")
    p.add_argument("--grpc-port", type=int_range(1, 65535), default=None, help="also serve the recording live (gRPC)")
    p.add_argument("--web-port", type=int_range(1, 65535), default=None,
                   help="also serve Rerun's web viewer on this port (needs --grpc-port)")
    p.add_argument("--viewer-bind", default="127.0.0.1",
                   help="address the recording's gRPC server binds to (rerun 0.41's web server always binds 0.0.0.0)")
    p.add_argument("--viewer-host", default="localhost", help="host name in the printed viewer URL")
    p.add_argument("--linger", type=non_negative, default=0.0,
                   help="seconds to keep serving the live viewer after the run ended")
    p.add_argument("--no-stop-on-coverage", dest="stop_on_coverage", action="store_false",
                   help="run to --max-ticks even after 99%% coverage (for tick-rate benchmarks)")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--tick-ms", type=positive, default=500.0, help="tick length (real-time clock; netem's delay unit)")
    p.add_argument("--tick-timeout", type=non_negative, default=30.0)
    args = p.parse_args(argv)
    if args.web_port is not None and args.grpc_port is None:
        p.error("--web-port needs --grpc-port (the web viewer reads the gRPC stream)")
    conf = zenoh_config(p, args, user="world", listener="world", robots=args.robots)
    try:
        maze = load_maze(args.maze)
    except MazeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.robots > maze.width * maze.height:
        print(f"error: {args.robots} robots do not fit in a {maze.width}x{maze.height} maze", file=sys.stderr)
        return 2
    die_with_parent()
    sys.setswitchinterval(1e-4)  # hand the GIL to Zenoh callbacks quickly while the writer thread records
    from world.process import run

    try:
        return run(args, maze, conf)
    except Fatal as e:
        log("world", f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
