"""Rerun recording of a mazeswarm run.

The world process creates one :class:`Recorder` per run and calls :meth:`Recorder.log_tick` once per
lockstep tick. The recording shows, in one 2D view rooted at ``maze``, the maze walls, a coverage
grid (which robot has visited which cell), robots as coloured labelled points, their recent trails
and (optionally) radio links; time series live under ``metrics`` and ``comm``.

Coordinates are in cell units: cell ``(x, y)`` (``x`` = column west to east, ``y`` = row north to
south) occupies ``[x, x + 1] x [y, y + 1]``. Rerun's 2D view has ``y`` pointing down, so north is up.

Entity paths (all logged through an explicitly created :class:`rerun.RecordingStream`, never the
global one):

* ``maze`` (static): ``AnnotationContext`` for the coverage class ids.
* ``maze/walls`` (static): ``LineStrips2D``, collinear wall segments merged.
* ``maze/coverage`` (timeline ``tick``): ``SegmentationImage`` of :func:`coverage_classes`; the
  image format, opacity and draw order are static, only the pixel buffer is logged, on the ticks
  where it changed (see below).
* ``maze/robots`` (``tick``): ``Points2D`` positions at cell centres; labels and radii are static,
  colours are logged when the alive mask changes (dead robots grey).
* ``maze/trails`` (``tick``): ``LineStrips2D``, one strip per robot through its last ``trail``
  positions (not logged when ``trail == 0``).
* ``maze/links`` (``tick``): ``LineStrips2D`` of radio links, see :meth:`Recorder.log_links`.
* ``metrics/coverage``, ``metrics/overlap`` (``tick``): ``Scalars`` (fractions), styled by static
  ``SeriesLines``.
* ``comm/<name>`` (``tick``): ``Scalars`` per communication counter (its static ``SeriesLines``
  style is logged the first time the name appears).

The default blueprint puts a 2D view of ``maze`` on the left and time-series views of ``metrics``
and ``comm`` on the right. Read a file back with :mod:`world.rrd`.

Batching: :meth:`Recorder.log_tick` only buffers the tick (a few numpy copies). Every ``batch_ticks``
ticks (default 32), or on the first tick after ``flush_interval_s`` has passed since the last
emission (default 0.2 s with a gRPC server sink, 0.25 s for a file alone), and always on
:meth:`Recorder.flush` / :meth:`Recorder.close`, the buffered ticks are sent with
:meth:`rerun.RecordingStream.send_columns`: one chunk per entity and batch instead of one row per
entity and tick. Rerun's per-row costs (row ids, the batcher's chunk building, compaction, encoding,
thread wake-ups) dominate otherwise. Pre-built chunks bypass Rerun's micro-batcher (they reach the
sinks within milliseconds, while ``log`` rows wait for its 200 ms flush tick), so a live viewer sees
a tick at most ``flush_interval_s`` (or one tick interval, when ticks are slower) after it was
logged. Columns carry only the ``tick`` timeline (no ``log_time`` / ``log_tick``).

* ``maze/coverage`` gets a row only on ticks where the coverage image changed (always on the first
  tick); :func:`world.rrd.read_segmentation` fills frames forward onto every tick of
  ``metrics/coverage`` (which has a row on every logged tick), like a viewer's latest-at query does.
* ``maze/robots`` colours get a row only when the alive mask changed (as before).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Final

# Rerun logs a warning when a blueprint stream we end holds a message it never sent (harmless: see
# _blueprint_stream); keep it out of world's log, whose last line the launcher quotes on failure.
os.environ.setdefault("RUST_LOG", "warn,re_sdk::log_sink=error")

import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402
import rerun_bindings  # noqa: E402
from rerun.encodings import ChannelDatatype  # noqa: E402
from rerun.recording_stream import RecordingStream  # noqa: E402

from world.rerun_columns import Column, FastComponents  # noqa: E402
from world.scene import (  # noqa: E402
    COMM_COLORS,
    COMM_PREFIX,
    COVERAGE_OPACITY,
    COVERAGE_SERIES_COLOR,
    DEAD_COLOR,
    DRAW_COVERAGE,
    DRAW_LINKS,
    DRAW_ROBOTS,
    DRAW_TRAILS,
    DRAW_WALLS,
    ENT_COVERAGE,
    ENT_COVERAGE_SERIES,
    ENT_LINKS,
    ENT_MAZE,
    ENT_OVERLAP_SERIES,
    ENT_ROBOTS,
    ENT_TRAILS,
    ENT_WALLS,
    LINK_DROP_COLOR,
    LINK_OK_COLOR,
    LINK_RADIUS,
    OVERLAP_COLOR,
    OVERLAP_SERIES_COLOR,
    ROBOT_RADIUS,
    TIMELINE,
    TRAIL_RADIUS,
    UNVISITED_COLOR,
    WALL_COLOR,
    WALL_RADIUS,
    coverage_classes,
    merged_wall_segments,
    robot_color,
    robot_palette,
)

_CLOSE_TIMEOUT_S: Final = 3.0
# Default longest time between emissions: short with a gRPC server sink (a live viewer may watch),
# longer for a file alone (every emission costs ~1-2 ms of CPU on a cold core, whatever its size).
LIVE_FLUSH_INTERVAL_S: Final = 0.2
# 0.25 s, not longer: a world killed with SIGKILL loses what is still buffered (metrics.csv keeps every tick).
FILE_FLUSH_INTERVAL_S: Final = 0.25

__all__ = [
    "COMM_COLORS",
    "DEAD_COLOR",
    "FILE_FLUSH_INTERVAL_S",
    "LIVE_FLUSH_INTERVAL_S",
    "OVERLAP_COLOR",
    "Recorder",
    "coverage_classes",
    "merged_wall_segments",
    "robot_color",
    "robot_palette",
]

def _disconnect(rec: rr.RecordingStream) -> None:
    rec.disconnect()


def _blueprint_stream(application_id: str, blueprint: rrb.Blueprint) -> RecordingStream:
    """The blueprint as a stream of its own, which the caller ends with ``disconnect()`` (what
    ``rerun.blueprint.api.create_in_memory_blueprint`` does, minus the stream nobody can end)."""
    stream = RecordingStream._from_native(rerun_bindings.new_blueprint(
        application_id=application_id, make_default=False, make_thread_default=False, default_enabled=True))
    stream.set_time("blueprint", sequence=0)
    blueprint.to_blueprint()._log_to_stream(stream)
    return stream


class Recorder:
    """Writes a mazeswarm run to a Rerun recording (``.rrd`` file and/or a live gRPC server).

    With neither ``path`` nor ``grpc_port`` the recorder is inactive: every call is accepted and
    does nothing on the Rerun side (a Rerun stream without sinks would buffer without limit).

    Example:
        >>> with Recorder(walls, 4, path="run.rrd", recording_id="run-1") as rec:  # doctest: +SKIP
        ...     rec.log_tick(0, positions, alive, visited, coverage=0.1, overlap=0.0)

    Attributes:
        walls: The maze wall bitmask, shape ``(H, W)``.
        n_robots: Number of robots.
        trail: Trail length in positions.
        path: The ``.rrd`` file path, or ``None``.
        grpc_uri: URI a viewer can connect to (``rerun+http://IP:PORT/proxy``), or ``None``.
        stream: The underlying :class:`rerun.RecordingStream`.
        batch_ticks: Most ticks buffered before they are sent.
        flush_interval_s: Longest time between emissions while ticks keep coming.
    """

    def __init__(
        self,
        walls: np.ndarray,
        n_robots: int,
        *,
        path: str | os.PathLike[str] | None,
        recording_id: str,
        application_id: str = "mazeswarm",
        trail: int = 64,
        grpc_port: int | None = None,
        bind_ip: str = "127.0.0.1",
        maze_name: str = "",
        batch_ticks: int = 32,
        flush_interval_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Creates the recording stream, attaches sinks and logs the static scene.

        Args:
            walls: ``uint8`` wall bitmask of shape ``(H, W)`` (N=1, E=2, S=4, W=8).
            n_robots: Number of robots ``N``.
            path: Where to write the ``.rrd`` file (parent folders are created); ``None`` for no file.
            recording_id: Rerun recording id (always passed explicitly).
            application_id: Rerun application id.
            trail: Number of most recent positions kept per robot trail; ``0`` logs no trails
                (trails dominate the file size with many robots: about 5 MiB per 1000 ticks for
                64 robots at the default 64).
            grpc_port: When given, also host a gRPC server sink on ``bind_ip:grpc_port`` so a
                viewer can connect live (late viewers still get everything, within the server's
                memory limit).
            bind_ip: Interface of the gRPC server.
            maze_name: Optional maze name, used as the recording name.
            batch_ticks: Ticks buffered before they are sent as one columnar chunk per entity
                (``1`` sends every tick at once).
            flush_interval_s: Buffered ticks are also sent by the first :meth:`log_tick` at least
                this long after the previous emission, which bounds what a live viewer lags behind
                (``0`` sends every tick at once). ``None``: :data:`LIVE_FLUSH_INTERVAL_S` (0.2 s)
                with a gRPC server sink, :data:`FILE_FLUSH_INTERVAL_S` (0.25 s) for a file alone.
            clock: Seconds, monotonic: what ``flush_interval_s`` is measured on (tests pass their own).

        Raises:
            ValueError: On bad shapes or arguments.
        """
        w = np.asarray(walls)
        if w.ndim != 2:
            raise ValueError(f"walls must have shape (H, W), got {w.shape}")
        if n_robots < 0:
            raise ValueError(f"n_robots must be >= 0, got {n_robots}")
        if trail < 0:
            raise ValueError(f"trail must be >= 0, got {trail}")
        if batch_ticks < 1:
            raise ValueError(f"batch_ticks must be >= 1, got {batch_ticks}")
        if flush_interval_s is None:
            flush_interval_s = LIVE_FLUSH_INTERVAL_S if grpc_port is not None else FILE_FLUSH_INTERVAL_S
        if not flush_interval_s >= 0:
            raise ValueError(f"flush_interval_s must be >= 0, got {flush_interval_s}")
        self.walls: np.ndarray = w.astype(np.uint8, copy=True)
        self.height, self.width = (int(s) for s in w.shape)
        self.n_robots: int = int(n_robots)
        self.trail: int = int(trail)
        self.path: Path | None = Path(path) if path is not None else None
        self.maze_name: str = maze_name
        self.grpc_uri: str | None = None
        self._closed = False
        self._active = path is not None or grpc_port is not None

        n = self.n_robots
        self._palette = robot_palette(n)
        self._labels = [f"r{k}" for k in range(n)]
        # The trails as of the last emission: cell-centre positions (N, <= trail, 2), oldest first.
        self._trail_state = np.zeros((n, 0, 2), dtype=np.float32)
        self._last_alive: np.ndarray | None = None
        self._comm_styled: set[str] = set()
        self._coverage_dtype = coverage_classes(np.zeros((n, 1, 1), dtype=bool)).dtype
        # coverage_classes with its weights cached: row 0 counts visitors, row 1 sums 1 + k.
        self._coverage_weights = np.ones((2, n), dtype=np.float32)
        self._coverage_weights[1] = np.arange(1, n + 1, dtype=np.float32)
        self._fast = FastComponents()
        self.batch_ticks: int = int(batch_ticks)
        self.flush_interval_s: float = float(flush_interval_s)
        # Ticks buffered since the last emission: log_tick only validates and copies its inputs,
        # everything else (coverage classes, change detection, trails, Arrow columns) is done once
        # per batch in _emit, where the code and data stay hot. log_tick runs on the world's writer
        # thread while flush / close may come from another one: the lock guards the buffers.
        self._lock = threading.Lock()
        self._clock = clock
        self._last_emit = clock()
        self._pending_ticks: list[int] = []
        self._pending_pos: list[np.ndarray] = []
        self._pending_alive: list[np.ndarray] = []
        self._pending_visited: list[np.ndarray] = []
        self._pending_coverage: list[float] = []
        self._pending_overlap: list[float] = []
        self._pending_comm: dict[str, tuple[list[int], list[float]]] = {}
        self._pending_links: list[tuple[int, np.ndarray, np.ndarray]] = []  # (tick, segments, delivered)
        self._last_visited: np.ndarray | None = None
        self._last_image: np.ndarray | None = None

        self.stream: rr.RecordingStream = rr.RecordingStream(application_id, recording_id=recording_id)
        if not self._active:
            return

        sinks: list[rr.FileSink | rr.GrpcServerSink] = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(self.path))
        if grpc_port is not None:
            server = rr.GrpcServerSink(bind_ip=bind_ip, port=int(grpc_port))
            self.grpc_uri = server.uri
            sinks.append(server)
        # Not set_sinks(default_blueprint=...): that makes a blueprint stream nobody can end, and every one
        # keeps two native threads for the process's life (measured: +2 threads per recording), which a
        # persistent swarm's world, recording episode after episode, would pile up. We make the blueprint stream
        # ourselves and end it in close() (rerun 0.41: pyproject pins it below 0.42).
        self._bp_stream = _blueprint_stream(application_id, self._blueprint())
        rerun_bindings.set_sinks(sinks, default_blueprint=self._bp_stream.memory_recording().storage,
                                 recording=self.stream.to_native())
        if maze_name:
            self.stream.send_recording_name(maze_name)
        self._log_static()

    # ----------------------------------------------------------------------------------- setup

    def _blueprint(self) -> rrb.Blueprint:
        """Builds the default viewer layout: maze view left, time series right.

        Returns:
            The blueprint.
        """
        title = f"maze {self.maze_name}".strip() if self.maze_name else "maze"
        margin = 0.5
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial2DView(
                    origin=f"/{ENT_MAZE}",
                    name=title,
                    visual_bounds=rrb.VisualBounds2D(
                        x_range=[-margin, self.width + margin], y_range=[-margin, self.height + margin]
                    ),
                ),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="/metrics", name="coverage / overlap"),
                    rrb.TimeSeriesView(origin=f"/{COMM_PREFIX}", name="radio"),
                ),
                column_shares=[3, 2],
            ),
            collapse_panels=True,
        )

    def _log_static(self) -> None:
        """Logs the static parts of the scene once."""
        n = self.n_robots
        rec = self.stream
        infos = [rr.AnnotationInfo(id=0, label="unvisited", color=UNVISITED_COLOR)]
        infos += [
            rr.AnnotationInfo(id=1 + k, label=self._labels[k], color=tuple(int(c) for c in self._palette[k]))
            for k in range(n)
        ]
        infos.append(rr.AnnotationInfo(id=n + 1, label="overlap", color=OVERLAP_COLOR))
        rec.log(ENT_MAZE, rr.AnnotationContext(infos), static=True)

        segs = merged_wall_segments(self.walls)
        rec.log(
            ENT_WALLS,
            rr.LineStrips2D(segs, radii=WALL_RADIUS, colors=WALL_COLOR, draw_order=DRAW_WALLS),
            static=True,
        )
        # The image format never changes: log it once, then only the pixel buffer per tick.
        coverage_format = rr.components.ImageFormat(
            width=self.width,
            height=self.height,
            channel_datatype=ChannelDatatype.from_np_dtype(self._coverage_dtype),
        )
        rec.log(
            ENT_COVERAGE,
            rr.SegmentationImage.from_fields(
                format=coverage_format, opacity=COVERAGE_OPACITY, draw_order=DRAW_COVERAGE
            ),
            static=True,
        )
        if n:
            rec.log(
                ENT_ROBOTS,
                rr.Points2D.from_fields(
                    labels=self._labels, radii=ROBOT_RADIUS, show_labels=True, draw_order=DRAW_ROBOTS
                ),
                static=True,
            )
        if n and self.trail:
            trail_colors = self._palette.copy()
            trail_colors[:, 3] = 170
            rec.log(
                ENT_TRAILS,
                rr.LineStrips2D.from_fields(
                    radii=TRAIL_RADIUS, colors=trail_colors, show_labels=False, draw_order=DRAW_TRAILS
                ),
                static=True,
            )
        rec.log(
            ENT_LINKS,
            rr.LineStrips2D.from_fields(radii=LINK_RADIUS, draw_order=DRAW_LINKS),
            static=True,
        )
        rec.log(
            ENT_COVERAGE_SERIES,
            rr.SeriesLines(colors=COVERAGE_SERIES_COLOR, names="coverage", widths=2.0),
            static=True,
        )
        rec.log(
            ENT_OVERLAP_SERIES,
            rr.SeriesLines(colors=OVERLAP_SERIES_COLOR, names="overlap", widths=2.0),
            static=True,
        )

    def _style_comm(self, name: str) -> None:
        """Logs the static ``SeriesLines`` style of ``comm/<name>`` once.

        Args:
            name: Counter name.
        """
        if name in self._comm_styled:
            return
        self._comm_styled.add(name)
        color = COMM_COLORS.get(name) or robot_color(len(self._comm_styled) + 3)
        self.stream.log(
            f"{COMM_PREFIX}/{name}", rr.SeriesLines(colors=color, names=name, widths=1.5), static=True
        )

    # ------------------------------------------------------------------------------- per tick

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("Recorder is closed")

    def log_tick(
        self,
        t: int,
        positions: np.ndarray,
        alive: np.ndarray,
        visited: np.ndarray,
        coverage: float,
        overlap: float,
        comm: Mapping[str, int] | None = None,
    ) -> None:
        """Logs the state after tick ``t`` on timeline ``tick``.

        The tick is buffered and sent with the next batch (see the module docstring); the arguments
        are copied, so the caller may reuse its arrays.

        Args:
            t: Tick number (``sequence`` time).
            positions: Integer array ``(N, 2)`` of cell coordinates ``(x, y)``.
            alive: Boolean array ``(N,)``; dead robots are drawn grey.
            visited: Boolean array ``(N, H, W)``, see :func:`coverage_classes`.
            coverage: Fraction of cells visited by anyone, 0..1.
            overlap: Overlap fraction, 0..1.
            comm: Optional counters, each logged as ``comm/<name>``.

        Raises:
            RuntimeError: If the recorder is closed.
            ValueError: On shape mismatches.
        """
        self._check_open()
        n = self.n_robots
        pos = np.asarray(positions)
        if pos.shape != (n, 2):
            raise ValueError(f"positions must have shape ({n}, 2), got {pos.shape}")
        alive_arr = np.asarray(alive, dtype=bool).reshape(-1)
        if alive_arr.shape != (n,):
            raise ValueError(f"alive must have shape ({n},), got {alive_arr.shape}")
        vis = np.asarray(visited)
        if vis.shape != (n, self.height, self.width):
            raise ValueError(f"visited must have shape ({n}, {self.height}, {self.width}), got {vis.shape}")

        with self._lock:
            self._check_open()
            self._pending_ticks.append(int(t))
            self._pending_pos.append(np.array(pos, copy=True))
            if self._active:
                self._pending_alive.append(alive_arr.copy())
                self._pending_visited.append(np.array(vis, dtype=bool, copy=True))
                self._pending_coverage.append(float(coverage))
                self._pending_overlap.append(float(overlap))
                if comm:
                    t = int(t)
                    for name, value in comm.items():
                        series = self._pending_comm.get(name)
                        if series is None:
                            series = self._pending_comm[name] = ([], [])
                        series[0].append(t)
                        series[1].append(float(value))
            now = self._clock()
            if len(self._pending_ticks) >= self.batch_ticks or now - self._last_emit >= self.flush_interval_s:
                self._emit(now)

    def _send(self, entity: str, ticks: list[int] | np.ndarray, *columns: Column) -> None:
        """Sends one chunk: ``columns`` (one row per tick) on the ``tick`` timeline."""
        index = rr.TimeColumn(TIMELINE, sequence=np.asarray(ticks, dtype=np.int64))
        self.stream.send_columns(entity, indexes=[index], columns=columns)

    def _coverage_image(self, vis: np.ndarray) -> np.ndarray:
        """:func:`coverage_classes` of a boolean ``(N, H, W)`` mask, with cached weights."""
        n = self.n_robots
        if n == 0:
            return np.zeros((self.height, self.width), dtype=self._coverage_dtype)
        count, owner = self._coverage_weights @ vis.reshape(n, -1).astype(np.float32)
        out = np.where(count >= 2, np.float32(n + 1), owner)
        return out.reshape(self.height, self.width).astype(self._coverage_dtype)

    def _emit(self, now: float | None = None) -> None:
        """Sends the buffered ticks as one chunk per entity and clears the buffers (lock held).

        Inactive recorders only fold the buffered positions into the trails.
        """
        self._last_emit = self._clock() if now is None else now
        if self._pending_links:
            links, self._pending_links = self._pending_links, []
            self._send_links(links)
        if not self._pending_ticks:
            return
        ticks = np.asarray(self._pending_ticks, dtype=np.int64)
        centres = np.stack(self._pending_pos).astype(np.float32) + np.float32(0.5)  # (T, N, 2)
        visited, alive = self._pending_visited, self._pending_alive
        coverage, overlap, comm = self._pending_coverage, self._pending_overlap, self._pending_comm
        self._pending_ticks, self._pending_pos, self._pending_alive, self._pending_visited = [], [], [], []
        self._pending_coverage, self._pending_overlap, self._pending_comm = [], [], {}
        trails = self._fold_trails(centres)
        if not self._active:
            return
        fast = self._fast
        n = self.n_robots

        # Coverage image: a row only where it changed (it is recomputed only where visited did).
        image_ticks: list[int] = []
        images: list[np.ndarray] = []
        for i, vis in enumerate(visited):
            if self._last_visited is not None and np.array_equal(vis, self._last_visited):
                continue
            self._last_visited = vis
            image = self._coverage_image(vis)
            if self._last_image is None or not np.array_equal(image, self._last_image):
                image_ticks.append(int(ticks[i]))
                images.append(image)
                self._last_image = image
        if images:
            self._send(ENT_COVERAGE, image_ticks, fast.buffer_column(images))

        if n:
            self._send(ENT_ROBOTS, ticks, fast.points_column(centres))
            # Colours: a row only where the alive mask changed (dead robots grey).
            alive_rows = np.stack(alive)  # (T, N)
            prev = np.empty_like(alive_rows)
            prev[1:] = alive_rows[:-1]
            if self._last_alive is None:
                prev[0] = ~alive_rows[0]
            else:
                prev[0] = self._last_alive
            changed = np.flatnonzero((alive_rows != prev).any(axis=1))
            self._last_alive = alive_rows[-1].copy()
            if changed.size:
                colors = np.broadcast_to(self._palette, (changed.size, n, 4)).copy()
                colors[~alive_rows[changed]] = DEAD_COLOR
                self._send(ENT_ROBOTS, ticks[changed], fast.colors_column(fast.point_colors, colors))
            if trails is not None:
                self._send(ENT_TRAILS, ticks, trails)

        self._send(ENT_COVERAGE_SERIES, ticks, fast.scalars_column(coverage))
        self._send(ENT_OVERLAP_SERIES, ticks, fast.scalars_column(overlap))
        for name, (comm_ticks, values) in comm.items():
            if name not in self._comm_styled:
                self._style_comm(name)
            self._send(f"{COMM_PREFIX}/{name}", comm_ticks, fast.scalars_column(values))

    def _fold_trails(self, centres: np.ndarray) -> Column | None:
        """Appends the pending positions to the trails and builds their ``maze/trails`` column.

        Args:
            centres: ``float32`` ``(T, N, 2)`` positions of the pending ticks.

        Returns:
            One row per tick (``N`` strips through each robot's last ``<= trail`` positions), or
            ``None`` when no trails are logged (inactive recorder, ``trail == 0`` or no robots).
        """
        if self.trail == 0:
            return None
        before = self._trail_state
        seq = np.concatenate((before, centres.transpose(1, 0, 2)), axis=1)  # (N, L0 + T, 2)
        self._trail_state = seq[:, -self.trail :].copy()
        rows, n = centres.shape[:2]
        if not self._active or n == 0:
            return None
        ends = before.shape[1] + 1 + np.arange(rows)
        lengths = np.minimum(ends, self.trail)
        starts = ends - lengths
        if lengths[0] == self.trail:
            # Full trails: the (N, trail) window ending at each tick, copied into place.
            flat = np.empty((rows, n, self.trail, 2), dtype=np.float32)
            for i, start in enumerate(starts.tolist()):
                flat[i] = seq[:, start : start + self.trail]
        else:
            flat = np.concatenate([seq[:, s:e].reshape(-1, 2) for s, e in zip(starts, ends, strict=True)])
        return self._fast.strips_column(
            flat.reshape(-1, 2), np.repeat(lengths, n), np.full(rows, n, dtype=np.int64)
        )

    def trails(self) -> np.ndarray:
        """Returns a copy of the current trails.

        Returns:
            ``float32`` array ``(N, L, 2)`` of cell-centre positions, oldest first, ``L <= trail``.
        """
        with self._lock:
            trail = self._trail_state
            if self._pending_pos and self.trail:
                pending = np.stack(self._pending_pos).astype(np.float32) + np.float32(0.5)
                trail = np.concatenate((trail, pending.transpose(1, 0, 2)), axis=1)[:, -self.trail :]
            return np.array(trail, dtype=np.float32, copy=True)

    def log_links(self, t: int, segments: np.ndarray, delivered: np.ndarray) -> None:
        """Logs radio links at tick ``t`` as ``maze/links`` (delivered green, dropped red).

        An empty ``segments`` clears the links shown from ``t`` on. Buffered and sent in batches
        like :meth:`log_tick`.

        Args:
            t: Tick number.
            segments: Float array ``(M, 2, 2)`` of cell-centre endpoints ``(x, y)``.
            delivered: Boolean array ``(M,)``.

        Raises:
            RuntimeError: If the recorder is closed.
            ValueError: On shape mismatches.
        """
        self._check_open()
        seg = np.asarray(segments, dtype=np.float32)
        if seg.size == 0:
            seg = np.zeros((0, 2, 2), dtype=np.float32)
        if seg.ndim != 3 or seg.shape[1:] != (2, 2):
            raise ValueError(f"segments must have shape (M, 2, 2), got {seg.shape}")
        ok = np.asarray(delivered, dtype=bool).reshape(-1)
        if ok.shape != (seg.shape[0],):
            raise ValueError(f"delivered must have shape ({seg.shape[0]},), got {ok.shape}")
        if not self._active:
            return
        with self._lock:
            self._check_open()
            self._pending_links.append((int(t), seg.copy(), ok.copy()))
            now = self._clock()
            if len(self._pending_links) >= self.batch_ticks or now - self._last_emit >= self.flush_interval_s:
                self._emit(now)

    def _send_links(self, links: list[tuple[int, np.ndarray, np.ndarray]]) -> None:
        """Sends buffered :meth:`log_links` rows as one ``maze/links`` chunk."""
        fast = self._fast
        counts = np.array([seg.shape[0] for _, seg, _ in links], dtype=np.int64)
        seg = np.concatenate([seg for _, seg, _ in links]).reshape(-1, 2)
        ok = np.concatenate([ok for _, _, ok in links])
        colors = np.where(ok[:, None], np.array(LINK_OK_COLOR, np.uint8), np.array(LINK_DROP_COLOR, np.uint8))
        self._send(
            ENT_LINKS,
            [t for t, _, _ in links],
            fast.strips_column(seg, np.full(len(ok), 2, dtype=np.int64), counts),
            fast.colors_column(fast.strip_colors, colors, counts),
        )

    # ---------------------------------------------------------------------------- lifecycle

    @property
    def enabled(self) -> bool:
        """Whether anything is sent to Rerun (a file or gRPC sink is attached and not closed)."""
        return self._active and not self._closed

    def flush(self) -> None:
        """Sends the buffered ticks and blocks until logged data has reached the sinks (bounded wait).

        Raises:
            RuntimeError: If the recorder is closed.
        """
        self._check_open()
        if self._active:
            with self._lock:
                self._emit()
            self.stream.flush(timeout_sec=_CLOSE_TIMEOUT_S)

    def close(self) -> None:
        """Flushes and disconnects the sinks so the ``.rrd`` has its footer. Idempotent.

        The file sink is finalized before the gRPC server is shut down, and the shutdown runs in
        a helper thread that is waited on for a few seconds at most, so a gone viewer cannot make
        this block for long.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if not self._active:
                return
            try:
                self._emit()
            except Exception:  # noqa: BLE001 - still finalize the file below
                pass
        rec = self.stream
        try:
            rec.flush(timeout_sec=_CLOSE_TIMEOUT_S)
        except Exception:  # noqa: BLE001 - a dead viewer makes flush raise; the file still gets all
            pass
        try:
            # Writes the footer of file-like sinks now, leaving streaming sinks up
            # (what RecordingStream.__exit__ does).
            import rerun_bindings

            rerun_bindings.finalize_deferred_sinks(recording=rec.to_native())
        except Exception:  # noqa: BLE001 - fall back to disconnect() below
            pass
        # A gone viewer makes disconnect() block for seconds: it runs in a helper thread waited on for a while.
        worker = threading.Thread(target=_disconnect, args=(rec,), name="rerun-disconnect", daemon=True)
        worker.start()
        worker.join(_CLOSE_TIMEOUT_S)
        bp, self._bp_stream = getattr(self, "_bp_stream", None), None
        if bp is not None:
            bp.disconnect()  # frees its threads (see __init__); the files already hold the blueprint
        # Drop our native recording now rather than whenever the garbage collector gets to this recorder:
        # each one holds native threads until rerun sweeps it up as orphaned.
        del rec, worker, bp
        self.stream = None  # type: ignore[assignment]
        rerun_bindings.flush_and_cleanup_orphaned_recordings()

    def __enter__(self) -> Recorder:
        """Returns the recorder itself."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Closes the recorder."""
        self.close()

    def __repr__(self) -> str:
        return (
            f"Recorder({self.width}x{self.height}, n_robots={self.n_robots}, path={self.path!s}, "
            f"grpc_uri={self.grpc_uri}, closed={self._closed})"
        )
