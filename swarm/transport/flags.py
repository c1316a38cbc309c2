"""Command-line flags that connect a process to a run over Zenoh: namespace, endpoints, authentication."""

from __future__ import annotations

import argparse

from swarm.flag_types import input_dir, int_range, non_negative
from swarm.protocol import Keys
from swarm.transport import access
from swarm.transport.session import DEFAULT_LEASE_MS, secure, session_config, set_lease


def auth_source(text: str) -> str:
    """argparse type of ``--auth``: an existing folder of credentials, or ``fd:N`` (the launcher's hand-over)."""
    return text if text.startswith("fd:") else input_dir(text)


def add_run_identity(p: argparse.ArgumentParser) -> None:
    """Flags every process of a run shares: its namespace and how it reaches the others over Zenoh."""
    p.add_argument("--run-id", required=True, help="namespace of the run: every key lives under mazeswarm/RUN_ID/")
    p.add_argument("--mode", choices=("peer", "client"), default="peer",
                   help="peer: direct links (--listen/--connect); client: of the router given by --connect")
    p.add_argument("--listen", action="append", default=[], help="endpoint to listen on, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--connect", action="append", default=[], help="endpoint to connect to (repeatable)")
    p.add_argument("--join-timeout", type=non_negative, default=60.0, help="seconds to wait for the others")
    p.add_argument("--auth", metavar="DIR", default=None, type=auth_source,
                   help="authenticate with Zenoh user-password credentials from DIR (swarm.transport.access; made by "
                        "'python -m swarm.transport.access'); a listening process also enforces the run's access control")
    p.add_argument("--lease-ms", type=int_range(500, 600_000), default=None,
                   help="Zenoh link lease: a silent peer counts as gone after this long (default 2000)")


def zenoh_config(p: argparse.ArgumentParser, args: argparse.Namespace, user: str | None = None,
                 listener: str | None = None, robots: int = 0, password: str | None = None,
                 key_pair: tuple[bytes, bytes] | None = None):
    """The Zenoh config the flags ask for, or a one-line usage error.

    ``user`` is who this process authenticates as with ``--auth``; ``listener`` (world or netem) marks a
    process whose listening endpoints enforce the run's access control for ``robots`` robots (peer mode only:
    with ``--mode client`` the router enforces it). ``password`` and ``key_pair`` (TLS key and certificate)
    override those in ``--auth`` (a robot of ``--id auto`` receives them with its id). ``tls/`` endpoints
    switch on mutual TLS with the run's certificates from ``--auth``.
    """
    if args.mode == "client" and len(args.connect) != 1:
        p.error("--mode client needs exactly one --connect ROUTER_ENDPOINT")
    if args.mode == "peer" and not (args.listen or args.connect):
        p.error("give --listen and/or --connect endpoints")
    try:
        conf = session_config(args.mode, args.listen, args.connect)
    except Exception as e:  # zenoh rejects malformed endpoints here
        p.error(f"bad Zenoh endpoint: {e}")
    set_lease(conf, args.lease_ms or DEFAULT_LEASE_MS)
    tls = any(e.startswith("tls/") for e in [*args.listen, *args.connect])
    if tls and args.auth is None:
        p.error("tls/ endpoints need --auth DIR with the run's certificates (python -m swarm.transport.access DIR --tls)")
    if args.auth is not None:
        enforce = listener is not None and args.mode == "peer" and bool(args.listen)
        try:
            creds = access.open_secrets(args.auth)
            block = access.usrpwd(user, password or creds.password(user), creds.users_file if enforce else None)
            by = "cert_common_names" if tls else "usernames"
            rules = access.acl(Keys(args.run_id).prefix, robots, listener, by=by) if enforce else None
            link = access.tls_link(creds.ca(), *(key_pair or creds.key_pair(user))) if tls else None
            secure(conf, block, rules, link)
        except ValueError as e:
            p.error(f"--auth: {e}")
    return conf


def netem_zenoh_configs(p: argparse.ArgumentParser, args: argparse.Namespace):
    """netem's Zenoh config (used by the netem process and the benchmark floor's netem), and the config of its robot-facing session (None when it has one session).

    ``args``: the run identity flags (swarm.transport.flags.add_run_identity) and ``robots``.
    """
    listens = args.mode == "peer" and bool(args.listen)
    if args.auth is not None and listens and args.robots is None:
        p.error("--auth with --listen needs --robots N (the robots the access list admits)")
    if args.auth is not None and listens and args.connect:
        # Zenoh authenticates the process that opens a link, not the one that accepts it, so netem's link to
        # world (which netem opens) carries no user name on netem's side and a default-deny access list there
        # would shut world out. netem therefore uses two sessions: one that connects to world (trusted by
        # address), one that listens for robots and enforces the run's access control on every robot link.
        conf = zenoh_config(p, argparse.Namespace(**{**vars(args), "listen": []}), user="netem")
        robot_conf = zenoh_config(p, argparse.Namespace(**{**vars(args), "connect": []}), user="netem",
                                  listener="netem", robots=args.robots)
        return conf, robot_conf
    return zenoh_config(p, args, user="netem", listener="netem", robots=args.robots or 0), None
