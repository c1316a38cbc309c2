"""Ready-made Arrow columns for :meth:`rerun.RecordingStream.send_columns`: the recorder builds each batch's
component arrays itself (one chunk per entity and batch), which is several times cheaper than Rerun's
per-row archetype path."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr


class Column:
    """A ready-made Arrow list array exposed as a column for ``RecordingStream.send_columns``.

    Row ``i`` of ``array`` holds the component instances of the ``i``-th time value. Building the
    arrays directly (with the SDK's own descriptors and Arrow types) skips the SDK's generic
    conversion, which costs more than the data itself for small per-tick values.
    """

    __slots__ = ("_array", "_descriptor")

    def __init__(self, descriptor: rr.ComponentDescriptor, array: pa.Array) -> None:
        self._descriptor = descriptor
        self._array = array

    def component_descriptor(self) -> rr.ComponentDescriptor:
        """Returns the component descriptor."""
        return self._descriptor

    def as_arrow_array(self) -> pa.Array:
        """Returns the column (a list array, one row per time value)."""
        return self._array


def _unit_offsets(rows: int, per_row: int) -> pa.Array:
    """Returns ``int32`` list offsets ``0, per_row, 2 * per_row, ...`` for ``rows`` rows."""
    return pa.array(np.arange(rows + 1, dtype=np.int32) * np.int32(per_row))


class FastComponents:
    """Descriptors and Arrow types of the components logged per tick, and columns built from numpy."""

    def __init__(self) -> None:
        probe_strips = np.zeros((1, 2, 2), dtype=np.float32)
        self.positions = rr.Points2D.descriptor_positions()
        self.positions_type: pa.DataType = _arrow_type(
            rr.Points2D.from_fields(positions=probe_strips[0]), self.positions
        )
        self.point_colors = rr.Points2D.descriptor_colors()
        self.strips = rr.LineStrips2D.descriptor_strips()
        self.strips_type: pa.DataType = _arrow_type(
            rr.LineStrips2D.from_fields(strips=probe_strips), self.strips
        )
        self.strip_colors = rr.LineStrips2D.descriptor_colors()
        self.buffer = rr.SegmentationImage.descriptor_buffer()
        self.buffer_type: pa.DataType = _arrow_type(
            rr.SegmentationImage.from_fields(buffer=b"\x00"), self.buffer
        )
        self.scalars = rr.Scalars.descriptor_scalars()
        self.color_type: pa.DataType = _arrow_type(
            rr.Points2D.from_fields(colors=np.zeros((1, 4), dtype=np.uint8)), self.point_colors
        )
        self.scalar_type: pa.DataType = _arrow_type(rr.Scalars(0.0), self.scalars)

    def points_column(self, xy: np.ndarray) -> Column:
        """``float32`` ``(T, N, 2)`` points, one row of ``N`` points per time value."""
        rows, n = xy.shape[:2]
        values = pa.array(np.ascontiguousarray(xy, dtype=np.float32).reshape(-1))
        points = pa.FixedSizeListArray.from_arrays(values, type=self.positions_type)
        return Column(self.positions, pa.ListArray.from_arrays(_unit_offsets(rows, n), points))

    def colors_column(
        self, descriptor: rr.ComponentDescriptor, rgba: np.ndarray, counts: np.ndarray | None = None
    ) -> Column:
        """RGBA colours: ``uint8`` ``(T, N, 4)``, one row of ``N`` colours per time value, or
        ``(K, 4)`` with ``counts[i]`` colours in row ``i``."""
        c = np.ascontiguousarray(rgba, dtype=np.uint8).reshape(-1, 4).astype(np.uint32)
        packed = (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3]
        values = pa.array(packed, type=self.color_type)
        if counts is None:
            offsets = _unit_offsets(rgba.shape[0], rgba.shape[1])
        else:
            row_offsets = np.zeros(len(counts) + 1, dtype=np.int32)
            np.cumsum(counts, out=row_offsets[1:])
            offsets = pa.array(row_offsets)
        return Column(descriptor, pa.ListArray.from_arrays(offsets, values))

    def strips_column(
        self, flat: np.ndarray, strip_lengths: np.ndarray, strips_per_row: np.ndarray
    ) -> Column:
        """Line strips, ``strips_per_row[i]`` strips in row ``i``.

        ``flat`` holds the ``float32`` ``(P, 2)`` points of all strips of all rows in order;
        strip ``j`` has ``strip_lengths[j]`` of them.
        """
        values = pa.array(np.ascontiguousarray(flat, dtype=np.float32).reshape(-1))
        points = pa.FixedSizeListArray.from_arrays(values, type=self.strips_type.value_type)
        strip_offsets = np.zeros(len(strip_lengths) + 1, dtype=np.int32)
        np.cumsum(strip_lengths, out=strip_offsets[1:])
        strips = pa.ListArray.from_arrays(pa.array(strip_offsets), points, type=self.strips_type)
        row_offsets = np.zeros(len(strips_per_row) + 1, dtype=np.int32)
        np.cumsum(strips_per_row, out=row_offsets[1:])
        return Column(self.strips, pa.ListArray.from_arrays(pa.array(row_offsets), strips))

    def buffer_column(self, images: list[np.ndarray]) -> Column:
        """Image pixel buffers, one blob per time value (all images of the same byte size)."""
        raw = np.concatenate([np.ascontiguousarray(im).reshape(-1).view(np.uint8) for im in images])
        size = raw.size // max(len(images), 1)
        blobs = pa.ListArray.from_arrays(
            _unit_offsets(len(images), size), pa.array(raw), type=self.buffer_type
        )
        return Column(self.buffer, pa.ListArray.from_arrays(_unit_offsets(len(images), 1), blobs))

    def scalars_column(self, values: list[float] | np.ndarray) -> Column:
        """One scalar per time value."""
        arr = pa.array(np.asarray(values, dtype=np.float64), type=self.scalar_type)
        return Column(self.scalars, pa.ListArray.from_arrays(_unit_offsets(len(arr), 1), arr))


def _arrow_type(archetype: rr.AsComponents, descriptor: rr.ComponentDescriptor) -> pa.DataType:
    """Returns the Arrow type the SDK uses for ``descriptor`` in ``archetype``."""
    for batch in archetype.as_component_batches():
        if batch.component_descriptor() == descriptor:
            return batch.as_arrow_array().type
    raise RuntimeError(f"rerun SDK did not produce component {descriptor}")
