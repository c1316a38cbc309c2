"""The tick benchmark's parts: the probe, the floor's message shapes, and both floors and the runtime measured
for real at 4 robots (each process its own, reporting its own CPU)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from experiments.bench_tick import main as bench_tick
from experiments.floor.driver import measure_runtime, run_floor
from experiments.floor.roles import flush_shape
from netem.core import Radio, RadioProfile
from swarm import protocol as P
from swarm.transport import probe
from tests.conftest import children_of

pytestmark = pytest.mark.e2e  # every test here starts real processes


def test_probe_measures_only_its_window_and_logs_one_parsable_line():
    lines: list[str] = []
    pr = probe.Probe("robot 3", (2, 5), log=lines.append)
    for t in range(8):
        pr.tick(t)
        sum(range(20_000))  # some CPU inside the window
    (sample,) = probe.parse_lines(["noise", *lines, "[world] done"])
    assert (sample.role, sample.t0, sample.t1, sample.ticks) == ("robot 3", 2, 5, 3)
    assert sample.wall_s > 0 and sample.user_s >= 0 and sample.system_s >= 0
    assert sample.cpu_s <= sample.wall_s * (os.cpu_count() or 1) + 1e-3
    silent: list[str] = []
    off = probe.Probe("world", None, log=silent.append)
    for t in range(8):
        off.tick(t)
    assert silent == []


@pytest.mark.parametrize("text", ["", "5", "5:5", "9:3", "-1:4", "a:b", "1:2:3"])
def test_probe_window_rejects_malformed_values(text):
    with pytest.raises(probe.ProbeError):
        probe.parse_window(text)


def test_the_floors_flush_has_the_runtimes_shape():
    n, loss = 16, 0.05
    batches = {k: [(-1, P.pack([k % 16, k // 16]))] for k in range(n)}
    stats, blobs, links = flush_shape(list(range(n)), batches, loss)
    heard = round((1 - loss) * (n - 1))
    for k, blob in blobs.items():
        got = P.decode_deliveries(blob)
        assert len(got) == heard and all(src != k for src, _ in got)
    assert len(links) == n * n and all(links[k * n + k] == P.LINK_NONE for k in range(n))
    assert stats["msgs_sent"] == n * (n - 1) == stats["msgs_delivered"] + stats["msgs_dropped_loss"]
    assert stats["msgs_delivered"] == n * heard
    assert set(stats) == set(Radio(n, RadioProfile(), np.random.default_rng(0)).totals)  # the radio's keys
    P.decode_flush(P.encode_flush(7, stats, dict.fromkeys(range(n), 0), blobs, links))  # a valid flush


def _sane(m, robots: int, ticks: int) -> None:
    assert len(m.samples) == robots + 2 and {s.ticks for s in m.samples} == {ticks}
    assert m.ticks_per_s > 0 and math.isfinite(m.ticks_per_s)
    cores = os.cpu_count() or 1
    for s in m.samples:
        assert s.wall_s > 0 and s.cpu_s > 0, s  # every process did work in the window
        assert 0 < s.cpu_s / s.wall_s <= cores + 0.05, s
    for role in ("world", "netem", "robot"):
        per_tick, share = m.cpu(role)
        assert per_tick > 0 and 0 < share <= cores + 0.05
    # All the processes together cannot use more than the machine (a little slack: windows differ by a tick).
    assert sum(s.cpu_s for s in m.samples) / m.world.wall_s <= cores * 1.1


@pytest.mark.e2e
def test_both_floors_and_the_runtime_measure_sane_numbers_at_4_robots():
    ticks = 150
    before = set(children_of(os.getpid()))
    for kind in ("direct", "relay"):
        _sane(run_floor(kind, 4, warmup=20, ticks=ticks, timeout=60), 4, ticks)
        assert set(children_of(os.getpid())) <= before  # every process it started is reaped
    m, summary = measure_runtime(4, warmup=20, ticks=ticks, record=False, timeout=120)
    _sane(m, 4, ticks)
    assert summary["ticks"] == 20 + ticks + 1 and summary["end"] == "max-ticks"


@pytest.mark.e2e
def test_bench_tick_prints_the_table(capsys):
    code = bench_tick(["--robots", "2", "--ticks", "40", "--warmup", "10", "--no-record", "--no-relay"])
    out = capsys.readouterr().out
    assert code in (0, 1)  # the verdict depends on this machine's load, not on the code
    assert "meets target" in out or "BELOW target" in out
    rows = [ln.split() for ln in out.splitlines() if ln.split()[:2] in (["2", "runtime"], ["2", "floor"])]
    assert len(rows) == 2


def test_py_spy_samples_are_charged_to_the_innermost_project_function_and_waits_counted_apart():
    from experiments.profile_tick import parse_raw

    raw = "\n".join([
        "thread (7): Thread-1;Thread.run (threading.py:982);WorldNode._on_flush (world/process.py:91);"
        "WorldLoop._publish_tick (world/process.py:227);_RNvWaker4wake (zenoh/zenoh.abi3.so);"
        "write (libc.so.6) 5",
        "thread (7): Thread-1;Thread.run (threading.py:982);flume_recv (zenoh/zenoh.abi3.so);"
        "_RNvNtNtCs2AWtUsOyxgP_3std6thread9functions4park (zenoh/zenoh.abi3.so);syscall (libc.so.6) 40",
        "thread (9): writer;WorldLoop._write_loop (world/process.py:269);"
        "link_segments (world/process.py:329);array_subscript (numpy/_core/_multiarray_umath.so) 3",
    ])
    prof = parse_raw(raw)
    assert prof.working[7] == {("WorldLoop._publish_tick", "zenoh"): 5}
    assert prof.working[9] == {("link_segments", "numpy"): 3}
    assert prof.waiting[7] == 40 and prof.names == {7: "WorldNode._on_flush", 9: "WorldLoop._write_loop"}


def test_the_step_replay_gives_a_positive_cost_for_every_step():
    from experiments.bench_steps import replay

    cost = replay(3, 15, record=False)
    assert {k.split(":")[0] for k in cost} == {"world", "netem", "robots", "world writer"}
    assert all(v > 0 for v in cost.values()) and "netem: Radio.submit" in cost


@pytest.mark.parametrize("module,args", [("experiments.bench_tick", ["--robots", "0"]),
                                         ("experiments.bench_floor", ["--ticks", "x"]),
                                         ("experiments.profile_tick", ["--robots", "-1"]),
                                         ("experiments.bench_steps", ["--bogus"])])
def test_bad_flags_are_one_line_and_exit_2(module, args):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "error:" in p.stderr, p.stderr
