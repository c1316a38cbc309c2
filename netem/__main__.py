"""``python -m netem``: the emulated radio between robots (see netem.process)."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from netem.config import RadioConfigError, add_radio_flags, profile_from_args
from netem.core import PROFILES
from swarm.cli import Parser, int_range, non_negative, positive, probability
from swarm.transport.flags import add_run_identity, zenoh_config
from swarm.transport.runtime import Fatal, die_with_parent, log


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m netem", description="The netem process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--robots", type=int_range(1, 4096), default=4)
    # loss and range default to None ("not given") so that a --radio file's values stand; without a file the
    # profile's own values apply (paper: loss 0, range 1500 px).
    p.add_argument("--loss", type=probability, default=None, help="per-receiver loss probability (default 0)")
    p.add_argument("--range", type=non_negative, default=None,
                   help="radio range in CORE canvas pixels (default 1500)")
    p.add_argument("--profile", choices=sorted(PROFILES), default="paper")
    add_radio_flags(p)
    p.add_argument("--maze", default=None,
                   help="maze name or path; netem reads its walls for --loss-model walls only")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep",
                   help="realtime: flush a tick when world's deadline passes, with the batches that arrived")
    p.add_argument("--tick-ms", type=positive, default=None,
                   help="tick length in ms: the unit delays are rounded up to (default: the profile's, 500)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1)
    p.add_argument("--linger", type=non_negative, default=10.0, help="seconds to serve stats after the end")
    args = p.parse_args(argv)
    try:
        profile = profile_from_args(args)
    except RadioConfigError as e:
        p.error(str(e))
    if args.tick_ms is not None:
        profile = dataclasses.replace(profile, tick_s=args.tick_ms / 1000.0)
    walls = None
    if profile.loss_model == "walls":
        if args.maze is None:
            p.error("--loss-model walls needs --maze (netem reads the maze's walls)")
        from world.maze import MazeError, load_maze

        try:
            walls = load_maze(args.maze).walls
        except MazeError as e:
            p.error(str(e))
    robot_conf = None
    if args.auth is not None and args.mode == "peer" and args.listen and args.connect:
        # Zenoh authenticates the process that opens a link, not the one that accepts it, so netem's link to
        # world (which netem opens) carries no user name on netem's side and a default-deny access list there
        # would shut world out. netem therefore uses two sessions: one that connects to world (trusted by
        # address), one that listens for robots and enforces the run's access control on every robot link.
        conf = zenoh_config(p, argparse.Namespace(**{**vars(args), "listen": []}), user="netem")
        robot_conf = zenoh_config(p, argparse.Namespace(**{**vars(args), "connect": []}), user="netem",
                                  listener="netem", robots=args.robots)
    else:
        conf = zenoh_config(p, args, user="netem", listener="netem", robots=args.robots)
    die_with_parent()
    from netem.process import run

    try:
        return run(args, conf, profile, walls, robot_conf)
    except Fatal as e:
        log("netem", f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
