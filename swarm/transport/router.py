"""``python -m swarm.transport.router --listen tcp/0.0.0.0:7447``: a standalone Zenoh router for mazeswarm runs.

Local runs do not need it (the world process hosts the router). Use it when world, netem and robots run in
separate containers or on several hosts, or when several runs share one router (their keys never collide:
each run has its own ``mazeswarm/<run_id>/`` namespace).
"""

from __future__ import annotations

import sys

import zenoh

from swarm import protocol as P
from swarm.flag_types import Parser, int_range, team_size
from swarm.paths import PathError, check_input_dir
from swarm.transport import access
from swarm.transport.runtime import install_sigterm, log
from swarm.transport.session import DEFAULT_LEASE_MS, router_config, secure, set_lease


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m swarm.transport.router", description="A Zenoh router for mazeswarm processes.")
    p.add_argument("--listen", action="append", required=True, help="endpoint(s), e.g. tcp/0.0.0.0:7447")
    p.add_argument("--auth", metavar="DIR", default=None,
                   help="accept only the users in DIR/users.txt (python -m swarm.transport.access) and enforce every run's "
                        "access control (swarm.transport.access) on the keys mazeswarm/*/...")
    p.add_argument("--robots", type=team_size, default=None,
                   help="with --auth: robot ids 0..N-1 get rights (required with --auth)")
    p.add_argument("--lease-ms", type=int_range(500, 600_000), default=DEFAULT_LEASE_MS,
                   help=f"Zenoh link lease: a silent process counts as gone after this long (default {DEFAULT_LEASE_MS})")
    args = p.parse_args(argv)
    if args.auth is not None and args.robots is None:
        p.error("--auth needs --robots N")
    if args.auth is not None and not args.auth.startswith("fd:"):
        try:
            check_input_dir(args.auth)
        except PathError as e:
            p.error(f"--auth: {e}")
    conf = set_lease(router_config(args.listen[0], extra_listen=args.listen[1:]), args.lease_ms)
    if args.auth is not None:
        try:
            creds = access.open_secrets(args.auth)
            users = creds.users_file
        except ValueError as e:
            p.error(f"--auth: {e}")
        # Only the router accepts links here, so it sees every process's user name and enforces the list.
        tls = any(e.startswith("tls/") for e in args.listen)
        try:
            link = access.tls_link(creds.ca(), *creds.key_pair(access.ROUTER)) if tls else None
        except ValueError as e:
            p.error(f"--auth: {e}")
        secure(conf, {"dictionary_file": str(users)},
               access.acl(f"{P.ROOT}/*", args.robots, "router", by="cert_common_names" if tls else "usernames"), link)
    stop = install_sigterm()
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as e:
        print(f"python -m swarm.transport.router: error: cannot listen on {', '.join(args.listen)}: {e}", file=sys.stderr)
        return 2
    log("router", f"listening on {', '.join(args.listen)}")
    with session:
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
