"""The per-tick metrics of one episode: the columns of ``metrics.csv`` and the row builder.

Pure: the world process and the in-process simulator build their rows with :func:`metrics_row`, so the two
write the same bytes. The names are DESIGN section 6's.
"""

from __future__ import annotations

from world.core import TickResult, World

COMM_KEYS = ("msgs_tx", "bytes_tx", "msgs_sent", "msgs_delivered", "msgs_dropped_range", "msgs_dropped_loss",
             "bytes_sent", "bytes_delivered", "bytes_dropped_range", "bytes_dropped_loss")
METRIC_COLUMNS = ("tick", "coverage", "overlap", "covered", "overlapped", "alive", "moved", "blocked_wall",
                  "blocked_robot", "missed", *COMM_KEYS)
#: The columns of a run whose team has speed periods (swarm.team): also ``blocked_speed``, live robots that
#: asked to move on a tick their period does not allow. Without periods the column would be 0 throughout,
#: and leaving it out keeps a default run's metrics.csv what it was.
SPEED_METRIC_COLUMNS = (*METRIC_COLUMNS[:METRIC_COLUMNS.index("missed")], "blocked_speed",
                        *METRIC_COLUMNS[METRIC_COLUMNS.index("missed"):])


def metric_columns(periods) -> tuple[str, ...]:
    """metrics.csv's columns for a run with these speed periods (RunConfig.periods; None: no periods)."""
    return METRIC_COLUMNS if periods is None else SPEED_METRIC_COLUMNS


def metrics_row(world: World, res: TickResult | None, comm: dict[str, int], missed: int = 0) -> dict:
    """One metrics.csv row for the world's current tick.

    ``res`` is the arbitration that led to this tick (None at tick 0); ``comm`` the radio counters of the
    messages sent at the previous tick (sent, dropped) and of those that arrived at this one (delivered; see
    netem.core.Radio.submit); ``missed`` the live robots whose intent missed the tick's deadline
    (real-time clock only; they stayed).
    """
    row = {"tick": world.t, "coverage": world.coverage, "overlap": world.overlap, "covered": world.covered,
           "overlapped": world.overlapped, "alive": int(world.alive.sum()),
           "moved": res.moved if res else 0, "blocked_wall": res.blocked_wall if res else 0,
           "blocked_robot": res.blocked_robot if res else 0, "blocked_speed": res.blocked_speed if res else 0,
           "missed": missed}
    row.update({k: comm.get(k, 0) for k in COMM_KEYS})
    return row
