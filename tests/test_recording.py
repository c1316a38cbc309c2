"""Tests for world.recording (Rerun recorder) and world.rrd (read-back helpers)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from world import rrd
from world.recording import (
    DEAD_COLOR,
    FILE_FLUSH_INTERVAL_S,
    LIVE_FLUSH_INTERVAL_S,
    Recorder,
    coverage_classes,
    merged_wall_segments,
    robot_palette,
)

W, H, N, TICKS = 5, 4, 3, 20


def _walls() -> np.ndarray:
    """A 5x4 grid: closed border plus an interior wall column and a wall row piece."""
    walls = np.zeros((H, W), dtype=np.uint8)
    walls[0, :] |= 1  # north border
    walls[H - 1, :] |= 4  # south border
    walls[:, 0] |= 8  # west border
    walls[:, W - 1] |= 2  # east border
    # Wall between columns 1 and 2 on rows 0..2, reported from the east side only.
    walls[0:3, 2] |= 8
    # Wall between rows 1 and 2 on columns 3..4, reported from both sides.
    walls[1, 3:5] |= 4
    walls[2, 3:5] |= 1
    return walls


def _run() -> list[dict[str, object]]:
    """A deterministic synthetic run: per tick positions, alive, visited, coverage, overlap, comm."""
    paths = [
        [(t % W, 0) for t in range(TICKS)],  # robot 0 sweeps row 0
        [(0, t % H) for t in range(TICKS)],  # robot 1 sweeps column 0
        [(2 + (t // 5) % 3, 3 - (t // 7) % 4) for t in range(TICKS)],  # robot 2 wanders
    ]
    visited = np.zeros((N, H, W), dtype=bool)
    frames: list[dict[str, object]] = []
    for t in range(TICKS):
        pos = np.array([paths[k][t] for k in range(N)], dtype=np.int64)
        visited[np.arange(N), pos[:, 1], pos[:, 0]] = True
        alive = np.array([True, t < 12, True])
        any_v = visited.any(axis=0)
        frames.append(
            {
                "t": t,
                "positions": pos,
                "alive": alive,
                "visited": visited.copy(),
                "coverage": float(any_v.mean()),
                "overlap": float((visited.sum(axis=0) >= 2).mean()),
                "comm": {"sent": 3 * t, "delivered": 2 * t, "dropped_range": t // 3, "dropped_loss": t % 2},
            }
        )
    return frames


def _record(path: Path | None, frames: list[dict[str, object]], **kwargs: object) -> Recorder:
    rec = Recorder(_walls(), N, path=path, recording_id="test-run", trail=4, maze_name="tiny", **kwargs)
    for f in frames:
        rec.log_tick(
            f["t"],  # type: ignore[arg-type]
            f["positions"],  # type: ignore[arg-type]
            f["alive"],  # type: ignore[arg-type]
            f["visited"],  # type: ignore[arg-type]
            f["coverage"],  # type: ignore[arg-type]
            f["overlap"],  # type: ignore[arg-type]
            comm=f["comm"],  # type: ignore[arg-type]
        )
    return rec


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict[str, object]]]:
    frames = _run()
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    rec = _record(path, frames)
    rec.log_links(
        TICKS - 1,
        np.array([[[0.5, 0.5], [1.5, 0.5]], [[0.5, 1.5], [2.5, 3.5]]], dtype=np.float32),
        np.array([True, False]),
    )
    rec.close()
    return path, frames


def _rerun_cli() -> Path:
    return Path(sys.executable).parent / "rerun"


# ---------------------------------------------------------------------------- coverage_classes


def test_coverage_classes_unvisited() -> None:
    out = coverage_classes(np.zeros((3, 2, 4), dtype=bool))
    assert out.shape == (2, 4)
    assert out.dtype == np.uint8
    assert not out.any()


def test_coverage_classes_single_owner_and_overlap() -> None:
    v = np.zeros((3, 2, 3), dtype=bool)
    v[0, 0, 0] = True  # robot 0 only
    v[2, 1, 2] = True  # robot 2 only
    v[1, 0, 1] = True  # robot 1 only
    v[0, 1, 0] = v[1, 1, 0] = True  # overlap of two
    v[:, 1, 1] = True  # overlap of three
    out = coverage_classes(v)
    expected = np.array([[1, 2, 0], [4, 4, 3]], dtype=np.uint8)
    np.testing.assert_array_equal(out, expected)


def test_coverage_classes_matches_reference_on_random_input() -> None:
    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 64):
        v = rng.random((n, 6, 7)) < 0.2
        count = v.sum(axis=0)
        ref = np.where(count == 0, 0, np.where(count == 1, v.argmax(axis=0) + 1, n + 1))
        np.testing.assert_array_equal(coverage_classes(v), ref)


def test_coverage_classes_wide_dtype_for_many_robots() -> None:
    n = 300
    v = np.zeros((n, 1, 3), dtype=bool)
    v[299, 0, 0] = True
    v[[3, 4], 0, 1] = True
    out = coverage_classes(v)
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, [[300, n + 1, 0]])


def test_coverage_classes_rejects_bad_shape() -> None:
    with pytest.raises(ValueError):
        coverage_classes(np.zeros((2, 2), dtype=bool))


# ------------------------------------------------------------------------------------- walls


def test_merged_wall_segments() -> None:
    segs = merged_wall_segments(_walls())
    got = {tuple(map(tuple, s.tolist())) for s in segs}
    expected = {
        ((0.0, 0.0), (5.0, 0.0)),  # north border
        ((3.0, 2.0), (5.0, 2.0)),  # interior row piece, both sides reported -> one segment
        ((0.0, 4.0), (5.0, 4.0)),  # south border
        ((0.0, 0.0), (0.0, 4.0)),  # west border
        ((2.0, 0.0), (2.0, 3.0)),  # interior column, merged over three cells
        ((5.0, 0.0), (5.0, 4.0)),  # east border
    }
    assert got == expected
    assert len(segs) == len(expected)


def test_merged_wall_segments_full_maze_is_compact() -> None:
    walls = np.full((16, 16), 15, dtype=np.uint8)  # every wall present
    segs = merged_wall_segments(walls)
    assert len(segs) == 2 * 17  # one segment per grid line


# ----------------------------------------------------------------------------- read-back


def test_entity_paths(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, _ = recorded
    paths = rrd.entity_paths(path)
    expected = {
        "maze",
        "maze/walls",
        "maze/coverage",
        "maze/robots",
        "maze/trails",
        "maze/links",
        "metrics/coverage",
        "metrics/overlap",
        "comm/sent",
        "comm/delivered",
        "comm/dropped_range",
        "comm/dropped_loss",
    }
    assert expected <= paths


def test_static_walls(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, _ = recorded
    strips = rrd.read_static_component(path, "maze/walls", "LineStrips2D:strips")
    assert strips is not None
    got = np.asarray(strips, dtype=np.float32)
    np.testing.assert_array_equal(got, merged_wall_segments(_walls()))
    context = rrd.read_static_component(path, "maze", "AnnotationContext:context")
    assert context is not None
    (classes,) = context  # one AnnotationContext instance: the list of class descriptions
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in classes}
    assert labels == {0: "unvisited", 1: "r0", 2: "r1", 3: "r2", 4: "overlap"}
    alpha = {c["class_id"]: c["class_description"]["info"]["color"] & 255 for c in classes}
    assert alpha[0] == 0  # unvisited is transparent
    assert all(alpha[k] == 255 for k in range(1, N + 2))


def test_positions_tick_by_tick(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, frames = recorded
    points = rrd.read_points(path)
    assert sorted(points) == list(range(TICKS))
    for f in frames:
        expected = np.asarray(f["positions"], dtype=np.float32) + 0.5
        np.testing.assert_array_equal(points[f["t"]], expected)  # type: ignore[index]


def test_coverage_tick_by_tick(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, frames = recorded
    seg = rrd.read_segmentation(path)
    assert sorted(seg) == list(range(TICKS))
    for f in frames:
        got = seg[f["t"]]  # type: ignore[index]
        assert got.shape == (H, W)
        np.testing.assert_array_equal(got, coverage_classes(f["visited"]))  # type: ignore[arg-type]
    # The synthetic run produces every kind of class: unvisited, each single owner, overlap.
    assert set(np.unique(seg[TICKS - 1]).tolist()) == {0, 1, 2, 3, N + 1}


def test_scalar_series_tick_by_tick(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, frames = recorded
    cov = rrd.read_scalar_series(path, "metrics/coverage")
    ov = rrd.read_scalar_series(path, "/metrics/overlap")  # leading slash accepted
    assert cov == {f["t"]: f["coverage"] for f in frames}
    assert ov == {f["t"]: f["overlap"] for f in frames}
    for name in ("sent", "delivered", "dropped_range", "dropped_loss"):
        series = rrd.read_scalar_series(path, f"comm/{name}")
        assert series == {f["t"]: float(f["comm"][name]) for f in frames}  # type: ignore[index]


def test_trails_and_dead_colours(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, frames = recorded
    trails = rrd.read_component_rows(path, "maze/trails", "LineStrips2D:strips")
    assert sorted(trails) == list(range(TICKS))
    for t in (0, 2, TICKS - 1):
        lo = max(0, t - 3)
        for k in range(N):
            expected = [
                (float(frames[s]["positions"][k][0]) + 0.5, float(frames[s]["positions"][k][1]) + 0.5)  # type: ignore[index]
                for s in range(lo, t + 1)
            ]
            assert [tuple(p) for p in trails[t][k]] == expected
    colors = rrd.read_component_rows(path, "maze/robots", "Points2D:colors")
    # Colours are logged at the first tick and whenever the alive mask changes (robot 1 dies at 12).
    assert sorted(colors) == [0, 12]
    palette = robot_palette(N)

    def rgba(c: int) -> tuple[int, int, int, int]:
        return ((c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255, c & 255)

    assert [rgba(c) for c in colors[0]] == [tuple(int(x) for x in p) for p in palette]
    assert rgba(colors[12][1]) == DEAD_COLOR
    assert rgba(colors[12][0]) == tuple(int(x) for x in palette[0])


def test_links(recorded: tuple[Path, list[dict[str, object]]]) -> None:
    path, _ = recorded
    links = rrd.read_component_rows(path, "maze/links", "LineStrips2D:strips")
    assert list(links) == [TICKS - 1]
    assert links[TICKS - 1] == [[[0.5, 0.5], [1.5, 0.5]], [[0.5, 1.5], [2.5, 3.5]]]
    colors = rrd.read_component_rows(path, "maze/links", "LineStrips2D:colors")[TICKS - 1]
    (r0, g0), (r1, g1) = (((c >> 24) & 255, (c >> 16) & 255) for c in colors)
    assert g0 > r0  # delivered: green
    assert r1 > g1  # dropped: red


@pytest.mark.e2e
def test_rrd_verify(recorded: tuple[Path, list[dict[str, object]]], tmp_path: Path) -> None:
    cli = _rerun_cli()
    if not cli.exists():
        pytest.skip(f"rerun CLI not found at {cli}")
    path, _ = recorded
    env = dict(os.environ, HOME=str(tmp_path))
    proc = subprocess.run(
        [str(cli), "rrd", "verify", str(path)], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


# ------------------------------------------------------------------------------- lifecycle


def test_close_twice_and_context_manager(tmp_path: Path) -> None:
    frames = _run()[:3]
    path = tmp_path / "sub" / "twice.rrd"
    with _record(path, frames) as rec:
        assert rec.enabled
    assert not rec.enabled
    rec.close()
    rec.close()
    assert sorted(rrd.read_points(path)) == [0, 1, 2]
    with pytest.raises(RuntimeError):
        rec.log_tick(3, frames[0]["positions"], frames[0]["alive"], frames[0]["visited"], 0.0, 0.0)  # type: ignore[arg-type]


def test_no_sink_is_a_no_op() -> None:
    frames = _run()
    rec = _record(None, frames)
    assert not rec.enabled
    rec.log_links(0, np.zeros((0, 2, 2)), np.zeros(0, dtype=bool))
    rec.flush()
    # The trail history is still kept.
    np.testing.assert_array_equal(
        rec.trails()[0, -1], np.asarray(frames[-1]["positions"][0], dtype=np.float32) + 0.5  # type: ignore[index]
    )
    rec.close()
    rec.close()


def test_shape_errors(tmp_path: Path) -> None:
    rec = Recorder(_walls(), N, path=tmp_path / "e.rrd", recording_id="err")
    with pytest.raises(ValueError):
        rec.log_tick(0, np.zeros((N + 1, 2), int), np.ones(N, bool), np.zeros((N, H, W), bool), 0.0, 0.0)
    with pytest.raises(ValueError):
        rec.log_tick(0, np.zeros((N, 2), int), np.ones(N, bool), np.zeros((N, W, H), bool), 0.0, 0.0)
    with pytest.raises(ValueError):
        rec.log_links(0, np.zeros((2, 2, 2)), np.ones(3, bool))
    rec.close()


def test_trail_zero_logs_no_trails(tmp_path: Path) -> None:
    frames = _run()[:5]
    path = tmp_path / "notrail.rrd"
    rec = Recorder(_walls(), N, path=path, recording_id="nt", trail=0)
    for f in frames:
        rec.log_tick(f["t"], f["positions"], f["alive"], f["visited"], 0.0, 0.0)  # type: ignore[arg-type]
    rec.close()
    assert "maze/trails" not in rrd.entity_paths(path)
    assert sorted(rrd.read_points(path)) == list(range(5))


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.e2e
def test_grpc_server_sink_still_writes_complete_file(tmp_path: Path) -> None:
    frames = _run()
    path = tmp_path / "grpc.rrd"
    port = _free_port()
    rec = _record(path, frames, grpc_port=port, bind_ip="127.0.0.1")
    assert rec.grpc_uri is not None and f"127.0.0.1:{port}" in rec.grpc_uri
    assert rec.flush_interval_s == LIVE_FLUSH_INTERVAL_S  # a live viewer may watch: short batches
    # The server listens while the recorder is open.
    with socket.create_connection(("127.0.0.1", port), timeout=5):
        pass
    t0 = time.perf_counter()
    rec.close()
    assert time.perf_counter() - t0 < 5.0
    assert sorted(rrd.read_points(path)) == list(range(TICKS))
    assert rrd.read_scalar_series(path, "metrics/coverage") == {f["t"]: f["coverage"] for f in frames}
    cli = _rerun_cli()
    if cli.exists():
        env = dict(os.environ, HOME=str(tmp_path))
        proc = subprocess.run(
            [str(cli), "rrd", "verify", str(path)], env=env, capture_output=True, text=True, timeout=120
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr


# ---------------------------------------------------------------------------------- batching


def _log_frame(rec: Recorder, f: dict[str, object]) -> None:
    """Logs one frame of ``_run()``."""
    args = (f["t"], f["positions"], f["alive"], f["visited"], f["coverage"], f["overlap"], f["comm"])
    rec.log_tick(*args)  # type: ignore[arg-type]


def _centre(f: dict[str, object], k: int) -> tuple[float, float]:
    """Robot ``k``'s logged cell centre in frame ``f``."""
    x, y = f["positions"][k]  # type: ignore[index]
    return (float(x) + 0.5, float(y) + 0.5)


def _read_all(path: Path) -> dict[str, object]:
    """Everything the read-back helpers return for a recording of ``_run()``-like frames."""
    out: dict[str, object] = {
        "points": rrd.read_points(path),
        "seg": rrd.read_segmentation(path),
        "coverage": rrd.read_scalar_series(path, "metrics/coverage"),
        "overlap": rrd.read_scalar_series(path, "metrics/overlap"),
        "trails": rrd.read_component_rows(path, "maze/trails", "LineStrips2D:strips"),
        "colors": rrd.read_component_rows(path, "maze/robots", "Points2D:colors"),
        "entities": rrd.entity_paths(path),
    }
    for name in ("sent", "delivered", "dropped_range", "dropped_loss"):
        out[name] = rrd.read_scalar_series(path, f"comm/{name}")
    return out


def _assert_matches_frames(got: dict[str, object], frames: list[dict[str, object]], trail: int = 4) -> None:
    """The read-back of a recording equals the per-tick inputs, tick by tick."""
    ticks = [int(f["t"]) for f in frames]  # type: ignore[call-overload]
    points, seg, trails = got["points"], got["seg"], got["trails"]
    assert sorted(points) == ticks  # type: ignore[call-overload]
    assert sorted(seg) == ticks  # type: ignore[call-overload]
    assert sorted(trails) == ticks  # type: ignore[call-overload]
    for i, f in enumerate(frames):
        t = int(f["t"])  # type: ignore[call-overload]
        centres = np.asarray(f["positions"], dtype=np.float32) + 0.5
        np.testing.assert_array_equal(points[t], centres)  # type: ignore[index]
        expected_seg = coverage_classes(f["visited"])  # type: ignore[arg-type]
        assert seg[t].dtype == expected_seg.dtype  # type: ignore[index]
        np.testing.assert_array_equal(seg[t], expected_seg)  # type: ignore[index]
        lo = max(0, i - trail + 1)
        for k in range(N):
            expected = [_centre(frames[s], k) for s in range(lo, i + 1)]
            assert [tuple(p) for p in trails[t][k]] == expected, (t, k)  # type: ignore[index]
    assert got["coverage"] == {f["t"]: f["coverage"] for f in frames}
    assert got["overlap"] == {f["t"]: f["overlap"] for f in frames}
    for name in ("sent", "delivered", "dropped_range", "dropped_loss"):
        assert got[name] == {f["t"]: float(f["comm"][name]) for f in frames}  # type: ignore[index]


def test_batched_recording_equals_inputs_for_partial_last_batch(tmp_path: Path) -> None:
    frames = _run()
    batch = 6
    assert len(frames) % batch != 0  # the last batch is partial and only sent by close()
    batched = tmp_path / "batched.rrd"
    _record(batched, frames, batch_ticks=batch, flush_interval_s=1e9).close()
    got = _read_all(batched)
    _assert_matches_frames(got, frames)
    # Colours only where the alive mask changed (robot 1 dies at tick 12).
    assert sorted(got["colors"]) == [0, 12]  # type: ignore[call-overload]
    # Identical read-back to sending every tick at once.
    per_tick = tmp_path / "per_tick.rrd"
    _record(per_tick, frames, batch_ticks=1).close()
    ref = _read_all(per_tick)
    assert sorted(got) == sorted(ref)
    for key, value in ref.items():
        if key in ("points", "seg"):
            assert sorted(value) == sorted(got[key])  # type: ignore[call-overload]
            for t in value:  # type: ignore[attr-defined]
                np.testing.assert_array_equal(got[key][t], value[t])  # type: ignore[index]
        else:
            assert got[key] == value, key


def test_batched_recording_with_long_trail_and_many_batches(tmp_path: Path) -> None:
    # Trails longer than a batch and batches longer than the trail both cross batch boundaries.
    frames = _run()
    for trail, batch in ((7, 3), (3, 7)):
        path = tmp_path / f"trail{trail}-batch{batch}.rrd"
        rec = Recorder(
            _walls(), N, path=path, recording_id="tb", trail=trail, batch_ticks=batch, flush_interval_s=1e9
        )
        for f in frames:
            _log_frame(rec, f)
        np.testing.assert_array_equal(
            rec.trails(),
            np.stack([np.asarray(f["positions"], dtype=np.float32) + 0.5 for f in frames[-trail:]], axis=1),
        )
        rec.close()
        _assert_matches_frames(_read_all(path), frames, trail=trail)


def test_close_right_after_a_few_ticks(tmp_path: Path) -> None:
    frames = _run()[:3]
    path = tmp_path / "short.rrd"
    rec = _record(path, frames, batch_ticks=32, flush_interval_s=1e9)
    rec.close()
    got = _read_all(path)
    _assert_matches_frames(got, frames)
    assert sorted(got["colors"]) == [0]  # type: ignore[call-overload]
    expected = {"maze/robots", "maze/trails", "maze/coverage", "metrics/coverage", "comm/sent"}
    assert expected <= got["entities"]  # type: ignore[operator]


def test_coverage_logged_only_on_change_and_filled_forward(
    recorded: tuple[Path, list[dict[str, object]]],
) -> None:
    path, frames = recorded
    raw = rrd.read_segmentation(path, fill_ticks_from=None)
    classes = [coverage_classes(f["visited"]) for f in frames]  # type: ignore[arg-type]
    changed = [
        f["t"] for i, f in enumerate(frames) if i == 0 or not np.array_equal(classes[i], classes[i - 1])
    ]
    assert len(changed) < len(frames)  # the synthetic run has ticks where coverage did not change
    assert sorted(raw) == changed
    filled = rrd.read_segmentation(path)
    assert sorted(filled) == [f["t"] for f in frames]
    filled[changed[0]][:] = 99  # every tick gets its own array
    assert not (filled[changed[0] + 1] == 99).all()


def test_log_tick_copies_its_inputs(tmp_path: Path) -> None:
    frames = _run()[:5]
    path = tmp_path / "reuse.rrd"
    rec = Recorder(_walls(), N, path=path, recording_id="reuse", trail=4, flush_interval_s=1e9)
    pos = np.zeros((N, 2), dtype=np.int64)
    alive = np.ones(N, dtype=bool)
    visited = np.zeros((N, H, W), dtype=bool)
    for f in frames:  # one set of arrays, overwritten in place every tick
        pos[:] = f["positions"]  # type: ignore[index]
        alive[:] = f["alive"]  # type: ignore[index]
        visited[:] = f["visited"]  # type: ignore[index]
        comm = dict(f["comm"])  # type: ignore[call-overload]
        rec.log_tick(f["t"], pos, alive, visited, f["coverage"], f["overlap"], comm)  # type: ignore[arg-type]
    pos[:] = -7
    visited[:] = True
    rec.close()
    _assert_matches_frames(_read_all(path), frames)


class _SendCounter:
    """Wraps ``RecordingStream.send_columns`` to record which entities were sent."""

    def __init__(self, rec: Recorder) -> None:
        self.entities: list[str] = []
        self._inner = rec.stream.send_columns

        def send_columns(entity: str, **kwargs: object) -> None:
            self.entities.append(entity)
            self._inner(entity, **kwargs)  # type: ignore[arg-type]

        rec.stream.send_columns = send_columns  # type: ignore[method-assign]


def test_emission_triggers(tmp_path: Path) -> None:
    frames = _run()

    # By count: nothing is sent before batch_ticks ticks are buffered.
    rec = Recorder(_walls(), N, path=tmp_path / "n.rrd", recording_id="n", batch_ticks=4, flush_interval_s=9)
    sent = _SendCounter(rec)
    for f in frames[:3]:
        _log_frame(rec, f)
    assert sent.entities == []
    _log_frame(rec, frames[3])
    assert sent.entities.count("maze/robots") == 2  # positions, plus the colours of tick 0
    assert sent.entities.count("metrics/coverage") == 1
    rec.flush()  # nothing pending: nothing more sent
    assert sent.entities.count("metrics/coverage") == 1
    _log_frame(rec, frames[4])
    rec.flush()
    assert sent.entities.count("metrics/coverage") == 2
    rec.close()

    # By time: a tick logged flush_interval_s after the last emission sends everything pending (on the
    # recorder's clock, which the test drives: no sleeping against the interval).
    now = [100.0]
    rec = Recorder(
        _walls(), N, path=tmp_path / "time.rrd", recording_id="t", batch_ticks=1000, flush_interval_s=0.05,
        clock=lambda: now[0],
    )
    sent = _SendCounter(rec)
    now[0] += 0.049
    _log_frame(rec, frames[0])  # not yet 0.05 s since the recorder was created: buffered
    assert sent.entities.count("metrics/coverage") == 0
    now[0] += 0.002
    _log_frame(rec, frames[1])  # now it is: both ticks go
    assert sent.entities.count("metrics/coverage") == 1
    now[0] += 0.06
    _log_frame(rec, frames[2])
    assert sent.entities.count("metrics/coverage") == 2
    rec.close()
    assert sorted(rrd.read_points(tmp_path / "time.rrd")) == [0, 1, 2]

    # flush_interval_s=0: every tick is sent at once.
    rec = Recorder(_walls(), N, path=tmp_path / "zero.rrd", recording_id="z", flush_interval_s=0)
    sent = _SendCounter(rec)
    for i, f in enumerate(frames[:3]):
        _log_frame(rec, f)
        assert sent.entities.count("metrics/overlap") == i + 1
    rec.close()


def test_batch_arguments_are_checked(tmp_path: Path) -> None:
    rec = Recorder(_walls(), N, path=tmp_path / "d.rrd", recording_id="d")
    assert (rec.batch_ticks, rec.flush_interval_s) == (32, FILE_FLUSH_INTERVAL_S)
    rec.close()
    with pytest.raises(ValueError):
        Recorder(_walls(), N, path=None, recording_id="bad", batch_ticks=0)
    with pytest.raises(ValueError):
        Recorder(_walls(), N, path=None, recording_id="bad", flush_interval_s=-1.0)


def test_batched_links_tick_by_tick(tmp_path: Path) -> None:
    frames = _run()[:7]
    path = tmp_path / "links.rrd"
    rec = Recorder(_walls(), N, path=path, recording_id="links", trail=4, batch_ticks=3, flush_interval_s=1e9)
    expected: dict[int, tuple[list[list[list[float]]], list[bool]]] = {}
    for i, f in enumerate(frames):
        m = i % 3  # 0, 1 or 2 links; zero clears the links shown
        seg = np.array([[[0.5 + j, 0.5], [1.5, 0.5 + i]] for j in range(m)], dtype=np.float32)
        seg = seg.reshape(m, 2, 2)
        ok = np.array([(i + j) % 2 == 0 for j in range(m)], dtype=bool)
        rec.log_links(f["t"], seg, ok)  # type: ignore[arg-type]
        _log_frame(rec, f)
        expected[int(f["t"])] = (seg.tolist(), ok.tolist())  # type: ignore[call-overload]
    rec.close()
    strips = rrd.read_component_rows(path, "maze/links", "LineStrips2D:strips")
    colors = rrd.read_component_rows(path, "maze/links", "LineStrips2D:colors")
    assert sorted(strips) == sorted(expected)
    for t, (seg_list, ok_list) in expected.items():
        assert strips[t] == seg_list, t
        green = [((c >> 16) & 255) > ((c >> 24) & 255) for c in colors.get(t, [])]
        assert green == ok_list, t
    _assert_matches_frames(_read_all(path), frames)
