"""``python -m swarm.router --listen tcp/0.0.0.0:7447``: a standalone Zenoh router for mazeswarm runs.

Local runs do not need it (the world process hosts the router). Use it when world, netem and robots run in
separate containers or on several hosts, or when several runs share one router (their keys never collide:
each run has its own ``mazeswarm/<run_id>/`` namespace).
"""

from __future__ import annotations

import sys

import zenoh

from swarm.cli import Parser
from swarm.runtime import install_sigterm, log
from swarm.zconf import router_config


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m swarm.router", description="A Zenoh router for mazeswarm processes.")
    p.add_argument("--listen", action="append", required=True, help="endpoint(s), e.g. tcp/0.0.0.0:7447")
    args = p.parse_args(argv)
    stop = install_sigterm()
    try:
        session = zenoh.open(router_config(args.listen[0], extra_listen=args.listen[1:]))
    except zenoh.ZError as e:
        print(f"python -m swarm.router: error: cannot listen on {', '.join(args.listen)}: {e}", file=sys.stderr)
        return 2
    log("router", f"listening on {', '.join(args.listen)}")
    with session:
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
