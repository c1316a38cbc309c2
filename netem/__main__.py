"""``python -m netem``: the emulated radio between robots (see netem.process)."""

from __future__ import annotations

import sys

from netem.core import PROFILES
from swarm.cli import Parser, add_run_identity, int_range, non_negative, probability, zenoh_config
from swarm.runtime import Fatal, die_with_parent, log


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m netem", description="The netem process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--robots", type=int_range(1, 4096), default=4)
    p.add_argument("--loss", type=probability, default=0.0)
    p.add_argument("--range", type=non_negative, default=1500.0, help="radio range in CORE canvas pixels")
    p.add_argument("--profile", choices=sorted(PROFILES), default="paper")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1)
    p.add_argument("--linger", type=non_negative, default=10.0, help="seconds to serve stats after the end")
    args = p.parse_args(argv)
    conf = zenoh_config(p, args)
    die_with_parent()
    from netem.process import run

    try:
        return run(args, conf)
    except Fatal as e:
        log("netem", f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
