"""Read-back helpers for ``.rrd`` recordings written by :mod:`world.recording`.

They read the first recording store of the file with :class:`rerun.chunk.RrdReader`, keep only the
temporal chunks of one entity, concatenate them (chunk boundaries vary between runs) and index the
rows by the ``tick`` timeline. When a tick was logged more than once, the last row wins.

:func:`read_segmentation` fills the coverage image forward onto every logged tick, since the
recorder logs it only on ticks where it changed.

Entity paths are given and returned without the leading ``/`` (as they are logged); a leading
``/`` in an argument is accepted too.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.encodings import ChannelDatatype

__all__ = [
    "entity_paths",
    "read_component_rows",
    "read_points",
    "read_scalar_series",
    "read_segmentation",
    "read_static_component",
]

PathLike = str | os.PathLike[str]

TIMELINE = "tick"


def _entity_expr(entity: str) -> str:
    """Returns the exact-match entity path filter expression for ``entity``."""
    return "/" + entity.strip("/")


def _column(batch: pa.RecordBatch, component: str) -> pa.Array | None:
    """Finds a component column by its ``Archetype:field`` name.

    Args:
        batch: A chunk's record batch.
        component: Component identifier, e.g. ``"Scalars:scalars"``.

    Returns:
        The column, or ``None`` when the batch has no such column.
    """
    for i, field in enumerate(batch.schema):
        meta = field.metadata or {}
        if field.name == component or meta.get(b"rerun:component") == component.encode():
            return batch.column(i)
    return None


def read_component_rows(path: PathLike, entity: str, component: str) -> dict[int, Any]:
    """Reads the per-tick values of one component of one entity.

    Args:
        path: The ``.rrd`` file.
        entity: Entity path, e.g. ``"metrics/coverage"``.
        component: Component identifier, e.g. ``"Scalars:scalars"``.

    Returns:
        ``{tick: value}`` sorted by tick, ``value`` being the row's Python list (``to_pylist``) of
        component instances. Rows where the component is null are skipped.
    """
    stream = (
        rr.chunk.RrdReader(os.fspath(path))
        .stream()
        .filter(content=_entity_expr(entity), is_static=False, components=component)
    )
    ticks: list[int] = []
    values: list[Any] = []
    for chunk in stream:
        batch = chunk.to_record_batch()
        if TIMELINE not in batch.schema.names:
            continue
        col = _column(batch, component)
        if col is None:
            continue
        tick_col = batch.column(batch.schema.get_field_index(TIMELINE)).to_pylist()
        for tick, value in zip(tick_col, col.to_pylist(), strict=True):
            if tick is None or value is None:
                continue
            ticks.append(int(tick))
            values.append(value)
    order = np.argsort(np.asarray(ticks, dtype=np.int64), kind="stable")
    return {ticks[i]: values[i] for i in order}


def read_static_component(path: PathLike, entity: str, component: str) -> Any | None:
    """Reads the static value of one component of one entity.

    Args:
        path: The ``.rrd`` file.
        entity: Entity path, e.g. ``"maze/walls"``.
        component: Component identifier, e.g. ``"LineStrips2D:strips"``.

    Returns:
        The last static value (``to_pylist`` of the component's instances), or ``None``.
    """
    stream = (
        rr.chunk.RrdReader(os.fspath(path))
        .stream()
        .filter(content=_entity_expr(entity), is_static=True, components=component)
    )
    found: Any | None = None
    for chunk in stream:
        col = _column(chunk.to_record_batch(), component)
        if col is None:
            continue
        for value in col.to_pylist():
            if value is not None:
                found = value
    return found


def read_scalar_series(path: PathLike, entity: str) -> dict[int, float]:
    """Reads a ``Scalars`` time series.

    Args:
        path: The ``.rrd`` file.
        entity: Entity path, e.g. ``"metrics/coverage"``.

    Returns:
        ``{tick: value}`` sorted by tick (the first scalar of each row).
    """
    rows = read_component_rows(path, entity, "Scalars:scalars")
    return {t: float(v[0]) for t, v in rows.items() if len(v) > 0}


def read_points(path: PathLike, entity: str = "maze/robots") -> dict[int, np.ndarray]:
    """Reads ``Points2D`` positions.

    Args:
        path: The ``.rrd`` file.
        entity: Entity path.

    Returns:
        ``{tick: positions}`` sorted by tick, positions ``float32`` of shape ``(N, 2)``.
    """
    rows = read_component_rows(path, entity, "Points2D:positions")
    return {t: np.asarray(v, dtype=np.float32).reshape(-1, 2) for t, v in rows.items()}


def _channel_dtype(code: int | None) -> np.dtype[Any] | None:
    """Maps a Rerun ``ChannelDatatype`` discriminant to a numpy dtype (``None`` if unknown)."""
    if code is None:
        return None
    try:
        return np.dtype(ChannelDatatype(int(code)).to_np_dtype())
    except (ValueError, KeyError):
        return None


def read_segmentation(
    path: PathLike, entity: str = "maze/coverage", *, fill_ticks_from: str | None = "metrics/coverage"
) -> dict[int, np.ndarray]:
    """Reads ``SegmentationImage`` frames, filled forward onto every logged tick.

    :class:`world.recording.Recorder` logs the coverage image only on ticks where it changed; the
    image of every other tick is the last one logged before it (what a viewer's latest-at query
    shows). So, by default, each tick that has a row in ``fill_ticks_from`` (``metrics/coverage``:
    one row per logged tick) and no frame of its own gets a copy of the latest earlier frame.
    Recordings that logged the image on every tick read back the same either way.

    Args:
        path: The ``.rrd`` file.
        entity: Entity path.
        fill_ticks_from: Entity whose ``Scalars`` ticks are filled forward onto; ``None`` returns
            only the ticks where a frame was logged.

    Returns:
        ``{tick: classes}`` sorted by tick, ``classes`` of shape ``(H, W)`` in the logged dtype
        (each a separate array). Ticks before the first frame have no entry.

    Raises:
        ValueError: If a frame has a buffer without a format or an unknown channel datatype.
    """
    buffers = read_component_rows(path, entity, "SegmentationImage:buffer")
    formats = read_component_rows(path, entity, "SegmentationImage:format")
    out: dict[int, np.ndarray] = {}
    # world.recording logs the (constant) format statically and only the buffer per tick.
    static_format = read_static_component(path, entity, "SegmentationImage:format")
    last_format: dict[str, Any] | None = static_format[0] if static_format else None
    for t in sorted(set(buffers) | set(formats)):
        if static_format:
            pass  # static data shadows temporal data of the same component
        elif t in formats and formats[t]:
            last_format = formats[t][0]
        if t not in buffers or not buffers[t]:
            continue
        if last_format is None:
            raise ValueError(f"{entity}: tick {t} has an image buffer but no format")
        code = last_format.get("channel_datatype")
        dtype = _channel_dtype(code)
        if dtype is None:
            raise ValueError(f"{entity}: unsupported channel datatype {code!r}")
        raw = bytes(buffers[t][0])
        h, w = int(last_format["height"]), int(last_format["width"])
        out[t] = np.frombuffer(raw, dtype=dtype).reshape(h, w).copy()
    if fill_ticks_from is None or not out:
        return out
    frame_ticks = np.asarray(sorted(out), dtype=np.int64)
    wanted = set(read_component_rows(path, fill_ticks_from, "Scalars:scalars"))
    wanted.difference_update(out)
    for t in wanted:
        i = int(np.searchsorted(frame_ticks, t, side="right")) - 1
        if i >= 0:
            out[t] = out[int(frame_ticks[i])].copy()
    return dict(sorted(out.items()))


def entity_paths(path: PathLike) -> set[str]:
    """Lists the entity paths present in the first recording of a ``.rrd`` file.

    Args:
        path: The ``.rrd`` file.

    Returns:
        Entity paths without the leading ``/`` (including Rerun's own, e.g. ``__properties``).
    """
    return {chunk.entity_path.lstrip("/") for chunk in rr.chunk.RrdReader(os.fspath(path)).stream()}
