"""``python -m netem``: the emulated radio between robots (see netem.process).

netem holds no run settings of its own: the radio, the seed, the team and the clock arrive from world with
tick 0 (swarm.config). Radio flags given here (``--loss``, ``--range``, ``--radio FILE`` ...) are netem's
contribution to the run's configuration: world merges them and records the result, and a setting world was
given differently fails the run with one line naming both.
"""

from __future__ import annotations

import sys

from swarm.config import ConfigError
from swarm.run_flags import add_radio_source_flags, radio_from_given, radio_given
from swarm.flag_types import Parser, non_negative, team_size
from swarm.transport.flags import add_run_identity, netem_zenoh_configs
from swarm.transport.runtime import Fatal, die_with_parent, log

PROG = "python -m netem"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="The netem process of one mazeswarm run.")
    add_run_identity(p)
    p.add_argument("--robots", type=team_size, default=None,
                   help="team size: the robots the access list admits (needed with --auth); checked against "
                        "the run's")
    add_radio_source_flags(p)
    p.add_argument("--linger", type=non_negative, default=None,
                   help="seconds to keep serving radio statistics to world after the end (default 10, and 1 "
                        "more per 1,000 robot pairs: world's wait for them)")
    args = p.parse_args(argv)
    try:
        given = radio_given(args)
        radio_from_given(given, 500.0)  # every setting valid before anything starts (the tick comes later)
    except ConfigError as e:
        p.error(str(e))
    conf, robot_conf = netem_zenoh_configs(p, args)
    die_with_parent()
    from netem.process import run

    try:
        return run(args, conf, given, robot_conf)
    except Fatal as e:
        log("netem", f"error: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
