"""The run's files: ``config.json``, ``metrics.csv``, ``trajectories.csv``, ``summary.json``.

Rows are flushed as they are written, so a run that dies keeps every completed tick on disk. JSON files are
written to a temporary name and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import csv
import errno
import json
import os
from pathlib import Path
from typing import IO, Any

from world.metrics import METRIC_COLUMNS

#: The Rerun recording of a run, and its name while world is still writing it: a file cut off by a killed
#: world keeps the partial name, so nobody takes it for a complete recording (the launcher repairs it).
RECORDING = "recording.rrd"
PARTIAL_RECORDING = "recording.partial.rrd"


#: The errors that mean the disk, not the run, failed: full, over quota, file too large, read-only, broken.
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


def disk_error(e: BaseException, where: Path | str | None = None) -> str | None:
    """``cannot write PATH: No space left on device`` for an error of the disk (:data:`DISK_ERRNOS`), naming
    the file the error names or else ``where``; None for any other error."""
    if not isinstance(e, OSError) or e.errno not in DISK_ERRNOS:
        return None
    return f"cannot write {e.filename or where or 'a file'}: {e.strerror or os.strerror(e.errno)}"


def write_failure(e: BaseException, out: Path | str) -> str:
    """One line on a failed write of a run's files into ``out``: the disk's error and the file (a full disk),
    or the error of the writer itself."""
    return disk_error(e, out) or f"writing the run's files in {out} failed: {type(e).__name__}: " + " ".join(
        str(e).split())


def write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all: a temporary name, then a rename. A failed write (a full
    disk) leaves neither the temporary file nor a truncated ``path``, and its error names ``path``."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OSError(e.errno, e.strerror, str(path)) from None


def write_json(path: Path, obj: Any) -> None:
    write_file(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


class RowWriter:
    """A CSV file written row by row and flushed after each row."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        self.path = Path(path)
        self._f: IO[str] = open(path, "w", newline="")
        self._w = csv.writer(self._f, lineterminator="\n")
        self.columns = columns
        self._w.writerow(columns)

    def write(self, row: dict[str, Any]) -> None:
        self._w.writerow([_fmt(row.get(c, 0)) for c in self.columns])
        self._flush()

    def write_many(self, rows: list[list[Any]]) -> None:
        self._w.writerows(rows)
        self._flush()

    def _flush(self) -> None:
        try:
            self._f.flush()
        except OSError as e:  # a full disk fails the flush, whose error names no file: name ours
            raise OSError(e.errno, e.strerror, str(self.path)) from None

    def close(self) -> None:
        if not self._f.closed:
            try:
                self._f.close()
            except OSError as e:
                raise OSError(e.errno, e.strerror, str(self.path)) from None


def _fmt(v: Any) -> str:
    # repr keeps every bit of a float, so two identical runs give byte-identical files.
    return repr(v) if isinstance(v, float) else str(v)


class RunFiles:
    """Writes one run's artifacts into ``out``."""

    def __init__(self, out: Path, columns: tuple[str, ...] = METRIC_COLUMNS) -> None:
        """``columns``: metrics.csv's (world.metrics.metric_columns: ``blocked_speed`` with speed periods)."""
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.metrics = RowWriter(self.out / "metrics.csv", columns)
        self.trajectories = RowWriter(self.out / "trajectories.csv", ("tick", "robot", "x", "y"))

    def config(self, cfg: dict) -> None:
        write_json(self.out / "config.json", cfg)

    def tick(self, row: dict[str, Any], cells: dict[int, tuple[int, int]]) -> None:
        self.metrics.write(row)
        self.trajectories.write_many([[row["tick"], k, x, y] for k, (x, y) in sorted(cells.items())])

    def summary(self, summary: dict) -> None:
        write_json(self.out / "summary.json", summary)

    def close(self) -> None:
        self.metrics.close()
        self.trajectories.close()


def incomplete(out: Path | str, record: bool) -> str | None:
    """Why the episode's files in ``out`` are not complete, or None: ``config.json`` and ``summary.json``
    whole, ``metrics.csv`` with the header and a row for each of the summary's ticks and tick 0, and with
    ``record`` the recording under its final name. (What world checks before it lets a Zenoh session close
    that timed out pass: the run's results are on disk by then, and nothing the session does changes them.)"""
    out = Path(out)
    try:
        for name in ("config.json", "summary.json"):
            if not isinstance(json.loads((out / name).read_text()), dict):
                return f"{name} is not a JSON object"
        summary = json.loads((out / "summary.json").read_text())
        if summary.get("error"):
            return "the episode failed"
        ticks = summary.get("ticks")
        with open(out / "metrics.csv", newline="") as f:
            rows = sum(1 for _ in f) - 1
        if type(ticks) is not int or rows != ticks + 1:
            return f"metrics.csv has {rows} rows, the summary {ticks} ticks"
        if not (out / "trajectories.csv").is_file():
            return "trajectories.csv is missing"
    except (OSError, ValueError) as e:
        return f"{type(e).__name__}: {' '.join(str(e).split())}"
    if record and not (out / RECORDING).is_file():
        return f"{RECORDING} is missing"
    return None
