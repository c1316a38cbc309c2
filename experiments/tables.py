"""The tidy table of a sweep: its columns, one row per episode, curves per tick, Parquet and CSV.

Rows are built from what an episode's folder holds (``summary.json``, ``metrics.csv``, the sweep's
``episode.json``), never from memory, so a table rebuilt after an interrupted, resumed, sharded or clustered
sweep is the same. Column names are DESIGN section 6's; docs/experiments.md describes each.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

from experiments.episodes import EPISODE_JSON, Episode, episode_dir, is_finished, read_json

# summary.json's comm (netem's totals): sent = delivered + dropped_loss + dropped_range + in_flight per
# (message, receiver); in flight = sent and not lost, not yet arrived when the episode ended.
COMM_COLUMNS = ("msgs_tx", "bytes_tx", "msgs_sent", "msgs_delivered", "msgs_dropped_loss",
                "msgs_dropped_range", "msgs_in_flight", "bytes_sent", "bytes_delivered", "bytes_dropped_loss",
                "bytes_dropped_range", "bytes_in_flight")
# (column, type) of the tidy table, in order. "i" int, "f" float, "s" string; ticks_to_* may be null.
TABLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("sweep", "s"), ("episode", "s"),
    ("maze", "s"), ("maze_id", "s"),
    ("maze_size", "s"),    # WxH, e.g. 16x16
    ("strategy", "s"),     # the label: versioned id and non-default parameters, e.g. commrl-v1[share_q=false]
    ("strategy_id", "s"),  # the versioned id alone
    ("params", "s"),       # JSON of the non-default parameters ("{}" for none)
    ("loss", "f"), ("range", "f"), ("seed", "i"), ("robots", "i"), ("max_ticks", "i"),
    ("team", "s"),         # the team's id (swarm.config.RunConfig.team_id); null without --team
    ("horizon", "s"),      # "coverage" (the episode ends at 99%) or "fixed" (always max_ticks ticks)
    ("ticks", "i"), ("end", "s"), ("reachable", "i"), ("covered", "i"),
    ("ticks_to_33", "i"), ("ticks_to_66", "i"), ("ticks_to_99", "i"),
    ("coverage_at_100", "f"), ("coverage_at_400", "f"), ("overlap_at_100", "f"), ("overlap_at_400", "f"),
    ("coverage", "f"), ("overlap", "f"),
    # coverage(t) and overlap(t) averaged over ticks 0..max_ticks, the final state carried past the episode's
    # end: one reading of the paper's "average coverage percentage" (docs/experiments.md)
    ("coverage_avg", "f"), ("overlap_avg", "f"),
    *((c, "i") for c in COMM_COLUMNS),
    # what robots put on the air in ticks 0..ticks_to_99-1 (metrics.csv); null if 99% was never reached
    ("bytes_to_99", "i"), ("msgs_to_99", "i"),
    ("failed_robots", "i"),
    # moves asked on ticks a robot's speed period does not allow, summed over ticks (metrics.csv; 0 without
    # speed periods, where the column is absent)
    ("blocked_speed", "i"),
    ("wall_s", "f"),     # world's tick loop, tick 0 to the end (summary.json)
    ("episode_s", "f"),  # the whole episode as the sweep saw it: process start-up, join, ticks, shutdown
)
#: The only columns that differ between two runs of one sweep, or between the engines (everything else is
#: deterministic: the same configuration and seed give the same bits).
TIMING_COLUMNS = ("wall_s", "episode_s")
CURVE_COLUMNS: tuple[tuple[str, str], ...] = (("episode", "s"), ("strategy", "s"), ("tick", "i"),
                                             ("coverage", "f"), ("overlap", "f"), ("bytes_tx", "i"),
                                             ("msgs_tx", "i"))
#: Columns an older table may lack: a reader fills them with nulls.
NEWER_COLUMNS = frozenset({"maze_size", "team", "msgs_in_flight", "bytes_in_flight", "blocked_speed"})
_SUMMARY_COLUMNS = ("ticks", "end", "reachable", "covered", "ticks_to_33", "ticks_to_66", "ticks_to_99",
                    "coverage_at_100", "coverage_at_400", "overlap_at_100", "overlap_at_400", "coverage",
                    "overlap", "wall_s")


def time_average(curve: list[dict], max_ticks: int, metric: str) -> float | None:
    """Mean of ``metric`` over ticks 0..max_ticks, each tick's value carried until the next row (and past the
    episode's end)."""
    pts = sorted((c["tick"], c[metric]) for c in curve if c["tick"] <= max_ticks)
    if not pts:
        return None
    total = 0.0
    for (t, v), (t_next, _) in zip(pts, pts[1:] + [(max_ticks + 1, None)]):
        total += v * (t_next - t)
    return total / (max_ticks + 1 - pts[0][0])


def sent_until(curve: list[dict], ticks: int | None, metric: str) -> int | None:
    """What robots sent at ticks 0..ticks-1: metrics.csv's row of tick t counts the messages sent at t - 1, so
    the rows of ticks 1..ticks. None when ``ticks`` is None (the level was never reached)."""
    if ticks is None:
        return None
    return sum(int(c[metric]) for c in curve if c["tick"] <= ticks)


def table_row(sweep: str, ep: Episode, summary: dict, record: dict | None, curve: list[dict]) -> dict:
    """One row of the table. ``record``: the sweep's episode.json (its timing); ``curve``: the episode's
    curve rows (:func:`episode_curve`)."""
    c = ep.config
    comm = summary.get("comm", {})
    row: dict[str, Any] = {"sweep": sweep, "episode": ep.key, "maze": summary.get("maze", c.maze),
                           "maze_id": c.maze_id, "strategy": c.strategy, "strategy_id": c.strategy_id,
                           "maze_size": f"{c.maze_size[0]}x{c.maze_size[1]}",
                           "params": json.dumps(ep.params, sort_keys=True), "loss": c.loss, "range": c.range,
                           "seed": c.seed, "robots": c.robots, "max_ticks": c.max_ticks, "team": c.team_id,
                           "horizon": ep.horizon}
    for k in _SUMMARY_COLUMNS:
        row[k] = summary.get(k)
    for k in COMM_COLUMNS:
        row[k] = comm.get(k)
    for k in ("coverage", "overlap"):
        row[f"{k}_avg"] = time_average(curve, c.max_ticks, k) if curve else None
    if curve:
        row["bytes_to_99"] = sent_until(curve, summary.get("ticks_to_99"), "bytes_tx")
        row["msgs_to_99"] = sent_until(curve, summary.get("ticks_to_99"), "msgs_tx")
        row["blocked_speed"] = sum(int(r.get("blocked_speed", 0)) for r in curve)
    row["failed_robots"] = len(summary.get("failed") or {})
    row["episode_s"] = (record or {}).get("episode_s")
    return typed(row, TABLE_COLUMNS)


def typed(row: dict, columns) -> dict:
    """``row`` with exactly ``columns``, each value of its column's type (or None)."""
    out = {}
    for c, t in columns:
        v = row.get(c)
        if v is not None:
            v = int(v) if t == "i" else float(v) if t == "f" else str(v)
        out[c] = v
    return out


def curve_rows(key: str, strategy: str, metrics_csv: Path) -> list[dict]:
    """The curve rows of one episode from its metrics.csv (:data:`CURVE_COLUMNS`, plus ``blocked_speed``
    for the table's sum: 0 where the file has no such column, a run without speed periods)."""
    rows = []
    with open(metrics_csv, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({"episode": key, "strategy": strategy, "tick": int(r["tick"]),
                         "coverage": float(r["coverage"]), "overlap": float(r["overlap"]),
                         "bytes_tx": int(r["bytes_tx"]), "msgs_tx": int(r["msgs_tx"]),
                         "blocked_speed": int(r.get("blocked_speed") or 0)})
    return rows


def episode_curve(out: Path, ep: Episode) -> list[dict]:
    try:
        return curve_rows(ep.key, ep.config.strategy, episode_dir(out, ep) / "metrics.csv")
    except (OSError, KeyError, ValueError):
        return []


def gather(out: Path, sweep: str, episodes: list[Episode], engine: str) -> tuple[list[dict], list[dict]]:
    """Table and curve rows of the episodes among ``episodes`` that ``engine`` finished (sorted by key)."""
    rows, curves = [], []
    for ep in sorted(episodes, key=lambda e: e.key):
        if not is_finished(out, ep, engine):
            continue
        d = episode_dir(out, ep)
        curve = episode_curve(out, ep)
        summary = read_json(d / "summary.json") or {}
        rows.append(table_row(sweep, ep, summary, read_json(d / EPISODE_JSON), curve))
        curves += curve
    return rows, curves


def _arrow_schema(columns):
    import pyarrow as pa

    kinds = {"i": pa.int64(), "f": pa.float64(), "s": pa.string()}
    return pa.schema([(c, kinds[t]) for c, t in columns])


def write_parquet(path: Path, rows: list[dict], columns=TABLE_COLUMNS) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _arrow_schema(columns)
    table = pa.Table.from_pylist([{c: r.get(c) for c, _ in columns} for r in rows], schema=schema)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def write_csv(path: Path, rows: list[dict], columns=TABLE_COLUMNS) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([c for c, _ in columns])
        for r in rows:
            w.writerow(["" if r.get(c) is None else repr(r[c]) if t == "f" else r[c] for c, t in columns])
    os.replace(tmp, path)


def read_table(path: str | Path) -> list[dict]:
    """The rows of a table written by a sweep or merge (``.parquet`` or ``.csv``), typed.

    Raises:
        ValueError: Not a sweep table (a column is missing).
    """
    path = Path(path)
    if path.suffix == ".csv":
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            _check_columns(path, reader.fieldnames or [])
            return [typed({c: (r.get(c) if r.get(c) != "" else None) for c, _ in TABLE_COLUMNS},
                          TABLE_COLUMNS) for r in reader]
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    _check_columns(path, table.column_names)
    return [typed(r, TABLE_COLUMNS) for r in table.to_pylist()]


def _check_columns(path: Path, names) -> None:
    missing = [c for c, _ in TABLE_COLUMNS if c not in names and c not in NEWER_COLUMNS]
    if missing:
        raise ValueError(f"{path}: not a sweep table (missing columns {', '.join(missing)})")


def read_curves(path: Path) -> list[dict] | None:
    """The rows of a curves.parquet, or None if there is none."""
    if not Path(path).exists():
        return None
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()
