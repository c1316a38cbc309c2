"""``python -m netem``: the emulated radio between robots (see netem.process).

netem holds no run settings of its own: the radio, the seed, the team and the clock arrive from world with
tick 0 (swarm.config). Radio flags given here (``--loss``, ``--range``, ``--radio FILE`` ...) are netem's
contribution to the run's configuration: world merges them and records the result, and a setting world was
given differently fails the run with one line naming both.
"""

from __future__ import annotations

import argparse
import sys

from swarm.cli import Parser, int_range, non_negative
from swarm.config import ConfigError, add_radio_source_flags, radio_from_given, radio_given
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.runtime import Fatal, die_with_parent, log

PROG = "python -m netem"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="The netem process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--robots", type=int_range(1, 4096), default=None,
                   help="team size: the robots the access list admits (needed with --auth); checked against "
                        "the run's")
    add_radio_source_flags(p)
    p.add_argument("--linger", type=non_negative, default=10.0,
                   help="seconds to keep serving radio statistics to world after the end (default 10)")
    args = p.parse_args(argv)
    try:
        given = radio_given(args)
        radio_from_given(given, 500.0)  # every setting valid before anything starts (the tick comes later)
    except ConfigError as e:
        p.error(str(e))
    conf, robot_conf = zenoh_configs(p, args)
    die_with_parent()
    from netem.process import run

    try:
        return run(args, conf, given, robot_conf)
    except Fatal as e:
        log("netem", f"error: {e}")
        return 1


def zenoh_configs(p: argparse.ArgumentParser, args: argparse.Namespace):
    """netem's Zenoh config, and the config of its robot-facing session (None when it has one session).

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


if __name__ == "__main__":
    sys.exit(main())
