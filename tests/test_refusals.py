"""Inputs that must be refused, and refused the same way wherever they come from: the ns-2 export's output
path and input values, a policy file's content and kind, every setting of a run configuration (a config.json,
the env, Python callers, both engines' command lines), and swarm.run's flags on the simulator.

Each refusal is one line and exit status 2 (or a ConfigError / ExportError in code) before anything is written
or started. Commands that could block (a FIFO) or read without end (/dev/zero) run as subprocesses with a
timeout and a memory limit, so a regression fails the test instead of hanging it or exhausting the machine.
"""

from __future__ import annotations

import csv
import json
import os
import re
import resource
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.episodes import Episode
from swarm.config import ConfigError, RunConfig, read_config, resolve_run
from swarm.robot.strategies import load
from swarm.robot.strategies.policy_file import make, save
from swarm.robot.strategy import StrategyError
from swarm.sim import run_config
from tests.conftest import REPO
from world.export_ns2 import DEFAULT_NAME, PROG, ExportError, export_run, main

TIMEOUT = 120  # seconds: every subprocess here answers within it (a read of a FIFO would block for ever)
ROOT = os.geteuid() == 0
SHIPPED_POLICY = REPO / "experiments" / "policies" / "commrl-v2.json"
MAX_SEED = 2**63 - 1  # the wire format carries seeds below 2^63 (swarm.protocol), numpy any seed >= 0
BIND = "#sha256="  # a checked policy value: the absolute path, this, the policy's sha256[:12]


def limit_memory() -> None:
    """In the child: at most 3 GiB of address space, so a reader of /dev/zero fails instead of eating RAM."""
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=TIMEOUT, preexec_fn=limit_memory)


def usage_error(p: subprocess.CompletedProcess, prog: str) -> str:
    """The one error line of a refused command (exit 2, no traceback), without its ``prog: error:`` prefix."""
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert lines[0].startswith(f"python -m {prog}: error: "), lines[0]
    return lines[0].removeprefix(f"python -m {prog}: error: ")


# -- the ns-2 export: never over the run's files or a special file; bad values one line ----------------------

def a_run(tmp_path: Path, max_ticks: int = 8) -> Path:
    """A run folder as swarm.sim writes it (config.json, trajectories.csv, metrics.csv, summary.json)."""
    from swarm.sim import main as sim_main

    run = tmp_path / "run"
    assert sim_main(["--maze", "2013japan", "--max-ticks", str(max_ticks), "--fixed-horizon",
                     "--out", str(run)]) == 0
    return run


def export_error(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{PROG}: error: "), err
    return err.removeprefix(f"{PROG}: error: ").rstrip("\n")


def snapshot(run: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(run.iterdir())}


def test_the_export_never_writes_over_the_runs_own_files(tmp_path, capsys):
    run = a_run(tmp_path)
    capsys.readouterr()
    before = snapshot(run)
    os.symlink(run / "config.json", tmp_path / "alias.json")
    os.link(run / "trajectories.csv", tmp_path / "hard.csv")
    for out in (run / "trajectories.csv", run / "config.json", run / "metrics.csv", run / "summary.json",
                tmp_path / "alias.json", tmp_path / "hard.csv", run / "." / "config.json"):
        err = export_error(capsys, [str(run), "--out", str(out)])
        assert err.startswith(f"{out}: is the run's ") and "never writes over" in err, err
    assert snapshot(run) == before
    assert (tmp_path / "alias.json").is_symlink()
    # A regular file that is not the run's is replaced, as before; the default path still works.
    other = tmp_path / "old.scen"
    other.write_text("old\n")
    assert main([str(run), "--out", str(other)]) == 0 and other.read_text().startswith("# mazeswarm run")
    assert main([str(run)]) == 0 and (run / DEFAULT_NAME).is_file()
    assert not [p for p in (*run.iterdir(), *tmp_path.iterdir()) if p.name.endswith(".tmp")]


def test_the_export_refuses_a_directory_or_fifo_and_never_renames_over_it(tmp_path, capsys):
    run = a_run(tmp_path)
    capsys.readouterr()
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    assert export_error(capsys, [str(run), "--out", str(fifo)]) == (
        f"{fifo}: exists and is a FIFO (named pipe), not a regular file; the export writes only new or "
        f"regular files")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert "is a directory, not a regular file" in export_error(capsys, [str(run), "--out", str(tmp_path)])
    # A FIFO where the old export put its temporary file (<out>.tmp) is neither opened (it would block)
    # nor replaced: the temporary file is a new name of its own.
    os.mkfifo(tmp_path / "x.scen.tmp")
    p = subprocess.run([sys.executable, "-m", "world.export_ns2", str(run), "--out",
                        str(tmp_path / "x.scen")], cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT)
    assert p.returncode == 0, p.stderr
    assert stat.S_ISFIFO(os.lstat(tmp_path / "x.scen.tmp").st_mode)
    assert (tmp_path / "x.scen").read_text().startswith("# mazeswarm run")


@pytest.mark.skipif(not ROOT, reason="making a character device node (as /dev/null is) needs root")
def test_the_export_never_renames_over_a_device(tmp_path, capsys):
    # A device node of our own with /dev/null's numbers: what `--out /dev/null` as root would meet, without
    # risking the machine's /dev/null.
    run = a_run(tmp_path)
    capsys.readouterr()
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    err = export_error(capsys, [str(run), "--out", str(null)])
    assert err == (f"{null}: exists and is a character device, not a regular file; the export writes only "
                   f"new or regular files")
    assert stat.S_ISCHR(os.lstat(null).st_mode)


def write_rows(run: Path, rows: list[tuple[int, int, int, int]]) -> None:
    with open(run / "trajectories.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["tick", "robot", "x", "y"])
        w.writerows(rows)


def test_export_values_that_crashed_are_one_line(tmp_path, capsys):
    run = a_run(tmp_path)
    capsys.readouterr()
    traj = run / "trajectories.csv"
    write_rows(run, [(-1, 0, 0, 0), (0, 0, 0, 0)])  # was a KeyError
    assert export_error(capsys, [str(run)]) == (f"{traj}:2: the first row is at tick -1; ticks run 0, 1, "
                                                f"2 ... without gaps")
    write_rows(run, [(3, 0, 0, 0)])
    assert export_error(capsys, [str(run)]).startswith(f"{traj}:2: the first row is at tick 3")
    write_rows(run, [(0, 0, 0, 0), (1, 0, 1, 0)])
    cfg = json.loads((run / "config.json").read_text())
    for tick_ms in (5e-324, 1e-9, 1e300):  # 5e-324 was a ZeroDivisionError
        (run / "config.json").write_text(json.dumps({**cfg, "tick_ms": tick_ms}))
        assert export_error(capsys, [str(run)]) == (f"{run / 'config.json'}: tick_ms must be a number in "
                                                    f"[0.1, 3.6e+06], got {tick_ms!r}")
    (run / "config.json").write_text(json.dumps(cfg))
    (tmp_path / "file").write_text("")
    under = tmp_path / "file" / "out.scen"  # was a NotADirectoryError
    assert export_error(capsys, [str(run), "--out", str(under)]) == (
        f"{under}: cannot write there: {tmp_path / 'file'} is a file, not a directory")
    deeper = tmp_path / "file" / "sub" / "out.scen"
    assert export_error(capsys, [str(run), "--out", str(deeper)]) == (
        f"{deeper}: cannot write there: {deeper.parent}: a part of it is not a directory")
    gone = tmp_path / "nope" / "out.scen"
    assert export_error(capsys, [str(run), "--out", str(gone)]).startswith(f"{gone}: cannot write there: ")
    with pytest.raises(ExportError):
        export_run(run, under)


# -- a policy is bound to its content ------------------------------------------------------------------------

def other_policy(path: Path) -> str:
    """A second valid commrl-v2 policy (one weight changed) written to ``path``; returns its sha256."""
    doc = json.loads(SHIPPED_POLICY.read_text())
    weights = dict(doc["weights"], revisit=doc["weights"]["revisit"] + 0.25)
    new = make("commrl-v2", weights, doc["training"])
    save(new, path)
    return new["sha256"]


def test_a_policy_is_bound_by_content_hash_in_config_label_and_key(tmp_path):
    path = tmp_path / "policy.json"
    shutil.copy(SHIPPED_POLICY, path)
    old_hash = json.loads(path.read_text())["sha256"][:12]
    a = resolve_run("2013japan", "commrl-v2", params={"policy": str(path)})
    bound = f"{path.resolve()}{BIND}{old_hash}"
    assert a.strategy_params["policy"] == bound
    assert a.strategy == f"commrl-v2[policy={bound}]"
    assert a.to_json()["strategy_params"]["policy"] == bound
    new_hash = other_policy(path)[:12]
    b = resolve_run("2013japan", "commrl-v2", params={"policy": str(path)})
    assert b.strategy == f"commrl-v2[policy={path.resolve()}{BIND}{new_hash}]" != a.strategy
    assert Episode(a).key != Episode(b).key
    assert not Episode(b).config_matches(a.to_json())
    # The old configuration names content the file no longer holds: refused when read (world --config, a
    # persistent swarm's order) and by a robot building its strategy, with the reason.
    with pytest.raises(ConfigError, match=f"its content changed \\(now sha256 {new_hash}\\)"):
        RunConfig.from_json(a.to_json())
    cls = load("commrl-v2")
    with pytest.raises(StrategyError, match="is not the policy of this configuration"):
        cls(0, 4, 16, 16, None, a.strategy_params)
    assert RunConfig.from_json(b.to_json()) == b  # the new one reads back as it is


@pytest.mark.e2e
def test_a_resumed_sweep_does_not_mix_two_policies_at_one_path(tmp_path):
    from experiments import loss_sweep
    from experiments.tables import read_table

    path, out = tmp_path / "policy.json", tmp_path / "sweep"
    shutil.copy(SHIPPED_POLICY, path)
    argv = ["--mazes", "2013japan", "--strategies", "commrl-v2", "--param", f"policy={path}", "--losses", "0",
            "--seeds", "1", "--max-ticks", "60", "--engine", "sim", "--out", str(out)]
    assert loss_sweep.main(argv) == 0
    first = {r["strategy"] for r in read_table(out / "table.parquet")}
    new_hash = other_policy(path)[:12]
    assert loss_sweep.main(argv) == 0
    second = {r["strategy"] for r in read_table(out / "table.parquet")}
    # The old policy's episode is neither taken for the new one's (two episode folders) nor in the table.
    assert not first & second and len(list((out / "episodes").iterdir())) == 2
    assert second == {f"commrl-v2[policy={path.resolve()}{BIND}{new_hash}]"}


# -- a policy file is read as every input file is: bounded, regular files only -------------------------------

def test_a_policy_that_is_a_fifo_or_a_device_is_refused_without_reading(tmp_path):
    # In a child with a timeout and a memory limit: a reader that opens the FIFO blocks, one that reads
    # /dev/zero reads until memory runs out.
    fifo = tmp_path / "policy.json"
    os.mkfifo(fifo)
    code = (
        "import sys\n"
        "from swarm.robot.strategies import load\n"
        "from swarm.robot.strategies.policy_file import read\n"
        "from swarm.robot.strategy import StrategyError\n"
        "cls = load('commrl-v2')\n"
        "declared = {n: cls.PARAMS[n] for n in cls.POLICY_WEIGHTS}\n"
        "try:\n"
        "    read(sys.argv[1], 'commrl-v2', declared)\n"
        "except StrategyError as e:\n"
        "    print(e)\n")
    for path, kind in ((fifo, "a FIFO (named pipe)"), ("/dev/zero", "a character device")):
        p = subprocess.run([sys.executable, "-c", code, str(path)], cwd=REPO, capture_output=True, text=True,
                           timeout=TIMEOUT, preexec_fn=limit_memory)
        assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr[-2000:]
        assert p.stdout == f"cannot read policy file {path}: {kind}, not a regular file\n"


@pytest.mark.e2e
@pytest.mark.parametrize("engine", ["swarm.sim", "swarm.run"])
def test_policy_fifo_and_dev_zero_are_one_line_on_both_engines(tmp_path, engine):
    fifo = tmp_path / "policy.json"
    os.mkfifo(fifo)
    for policy, kind in ((fifo, "a FIFO (named pipe)"), ("/dev/zero", "a character device")):
        p = run_cli(engine, "--maze", "2013japan", "--strategy", "commrl-v2", "--param", f"policy={policy}",
                    "--out", str(tmp_path / "out"))
        assert usage_error(p, engine) == (f"parameter policy: cannot read policy file {policy}: {kind}, "
                                          f"not a regular file")
    assert not (tmp_path / "out").exists()


def test_a_policy_weight_too_large_for_a_float_is_one_line(tmp_path):
    doc = json.loads(SHIPPED_POLICY.read_text())
    doc["weights"]["revisit"] = 2**1100  # an integer JSON reads, which no float holds (was an OverflowError)
    from swarm.robot.strategies.policy_file import digest

    doc["sha256"] = digest(doc)
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=f"policy file {path}: weight revisit is not a finite number"):
        resolve_run("2013japan", "commrl-v2", params={"policy": str(path)})


# -- every setting is checked by the run configuration itself ------------------------------------------------

GOOD = resolve_run("2013japan", "dfs")

BAD_FIELDS = [
    ("seed", -1, "seed must be an integer in [0, 9223372036854775807], got -1"),
    ("seed", 2**63, "seed must be an integer in [0, 9223372036854775807], got 9223372036854775808"),
    ("seed", 1.9, "seed must be an integer in [0, 9223372036854775807], got 1.9"),
    ("seed", True, "seed must be an integer in [0, 9223372036854775807], got True"),
    ("max_ticks", 0, "max_ticks must be an integer in [1, 10000000], got 0"),
    ("max_ticks", -3, "max_ticks must be an integer in [1, 10000000], got -3"),
    ("max_ticks", 10.0, "max_ticks must be an integer in [1, 10000000], got 10.0"),
    ("robots", True, "robots must be an integer in [1, 4096], got True"),
    ("stop_on_coverage", "false", "stop_on_coverage must be true or false, got 'false'"),
    ("stop_on_coverage", 0, "stop_on_coverage must be true or false, got 0"),
    ("tick_ms", 0, "tick_ms must be a number in [0.1, 3.6e+06] ms, got 0"),
    ("tick_ms", "500", "tick_ms must be a number in [0.1, 3.6e+06] ms, got '500'"),
    ("clock", "warp", "clock must be one of lockstep, realtime, got 'warp'"),
    ("starts", [[0, 0], [0, 0], [15, 0], [15, 15]],
     "start of robot 1: two robots on (0, 0) (robots 0 and 1)"),
    ("starts", [[99, 99], [15, 0], [0, 15], [15, 15]],
     "start of robot 0: cell (99, 99) is outside the 16x16 maze"),
    ("starts", [[0, 0], [15, 0]], "4 robots but 2 start cells"),
    ("starts", [[0, -1], [15, 0], [0, 15], [15, 15]],
     "start of robot 0 must be two integers >= 0, got (0, -1)"),
    ("maze_size", [16, 0], "maze_size must be two integers >= 1, got (16, 0)"),
    ("strategy_params", {"nope": 1}, "dfs-v3: unknown parameter nope"),
    ("strategy_spec", "no-such-strategy", "unknown strategy 'no-such-strategy'"),
    ("strategy_id", "dfs-v1", "strategy dfs-v3 is dfs-v3, not the configuration's strategy_id dfs-v1"),
    ("strategy", "dfs-v3[x=1]", "strategy label dfs-v3[x=1] is not dfs-v3's with these parameters (dfs-v3)"),
]


@pytest.mark.parametrize("key, value, message", BAD_FIELDS, ids=[f"{k}={v!r}"[:40] for k, v, _ in BAD_FIELDS])
def test_a_configuration_file_is_checked_as_the_command_line_is(key, value, message):
    d = {**GOOD.to_json(), key: value}
    with pytest.raises(ConfigError) as e:
        RunConfig.from_json(d, where="config.json")
    assert str(e.value).startswith(f"config.json: {message}"), str(e.value)
    assert "\n" not in str(e.value)


def test_a_good_configuration_reads_back_equal_and_typed():
    back = RunConfig.from_json(json.loads(json.dumps(GOOD.to_json())))
    assert back == GOOD and type(back.seed) is int and type(back.tick_ms) is float
    assert RunConfig.from_json({**GOOD.to_json(), "seed": MAX_SEED}).seed == MAX_SEED


@pytest.mark.parametrize("kw, message", [
    ({"seed": -1}, "seed must be an integer in [0, 9223372036854775807], got -1"),
    ({"seed": 2**63}, "seed must be an integer in [0, 9223372036854775807]"),
    ({"seed": 1.5}, "seed must be an integer in [0, 9223372036854775807], got 1.5"),
    ({"max_ticks": 0}, "max_ticks must be an integer in [1, 10000000], got 0"),
    ({"robots": 2.0}, "robots must be an integer in [1, 4096], got 2.0"),
    ({"stop_on_coverage": "false"}, "stop_on_coverage must be true or false, got 'false'"),
    ({"tick_ms": 5e-324}, "tick_ms must be a number in [0.1, 3.6e+06] ms, got 5e-324"),
    ({"params": {"nope": "1"}}, "dfs-v3: unknown parameter nope"),
    ({"params": ["nope"]}, "strategy parameters must be a mapping"),
])
def test_python_callers_and_the_env_get_the_same_refusals(kw, message):
    with pytest.raises(ConfigError, match="^" + re.escape(message)):
        resolve_run("2013japan", "dfs", **kw)
    # swarm.env's reset makes its next episode's configuration with dataclasses.replace: checked too.
    from dataclasses import replace

    if "seed" in kw:
        with pytest.raises(ConfigError, match="^seed must be an integer"):
            replace(GOOD, seed=kw["seed"])


def test_the_simulator_takes_every_seed_the_configuration_takes():
    cfg = resolve_run("2013japan", "dfs", seed=MAX_SEED, max_ticks=5)
    assert len(run_config(cfg).trajectories) > 0


@pytest.mark.e2e
@pytest.mark.parametrize("key, value, message", [
    ("seed", 2**63, "seed must be an integer in [0, 9223372036854775807], got 9223372036854775808"),
    ("max_ticks", 0, "max_ticks must be an integer in [1, 10000000], got 0"),
    ("stop_on_coverage", "false", "stop_on_coverage must be true or false, got 'false'"),
    ("seed", 1.9, "seed must be an integer in [0, 9223372036854775807], got 1.9"),
    ("starts", [[99, 99], [15, 0], [0, 15], [15, 15]],
     "start of robot 0: cell (99, 99) is outside the 16x16 maze"),
    ("strategy_params", {"nope": 1}, "dfs-v3: unknown parameter nope"),
    ("strategy_spec", "missing_module:Nope", "strategy 'missing_module:Nope'"),
])
def test_world_refuses_a_bad_config_before_anything_starts(tmp_path, key, value, message):
    bad = tmp_path / "config.json"
    bad.write_text(json.dumps({**GOOD.to_json(), key: value}))
    with pytest.raises(ConfigError):
        read_config(str(bad))
    p = run_cli("world", "--run-id", "refusal", "--config", str(bad), "--out", str(tmp_path / "out"),
                "--join-timeout", "5")
    assert usage_error(p, "world").startswith(f"{bad}: {message}")
    assert not (tmp_path / "out").exists()


@pytest.mark.e2e
@pytest.mark.parametrize("flags, message", [
    (["--seed", str(2**63)], "argument --seed: 9223372036854775808 is outside [0, 9223372036854775807]"),
    (["--max-ticks", "0"], "argument --max-ticks: 0 is outside [1, 10000000]"),
    (["--starts", "0,0;0,0;15,0;15,15"], "two robots on (0, 0)"),
    (["--starts", "99,99;15,0;0,15;15,15"], "cell (99, 99) is outside the 16x16 maze"),
    (["--param", "nope=1"], "dfs-v3: unknown parameter nope"),
    (["--strategy", "missing_module:Nope"], "strategy 'missing_module:Nope'"),
])
def test_both_engines_refuse_a_bad_setting_with_the_same_line(tmp_path, flags, message):
    lines = []
    for engine in ("swarm.run", "swarm.sim"):
        p = run_cli(engine, "--maze", "2013japan", *flags, "--out", str(tmp_path / engine))
        lines.append(usage_error(p, engine))
        assert not (tmp_path / engine).exists()
    assert lines[0] == lines[1] and message in lines[0], lines


# -- swarm.sim takes swarm.run's --no-record -----------------------------------------------------------------

def test_the_simulator_accepts_no_record_and_explains_record(tmp_path, capsys):
    from swarm.sim import main as sim_main

    out = tmp_path / "a"
    assert sim_main(["--maze", "2013japan", "--max-ticks", "5", "--no-record", "--out", str(out)]) == 0
    assert not (out / "recording.rrd").exists()
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        sim_main(["--maze", "2013japan", "--record"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the simulator writes no Rerun recording" in err, err


def test_a_persistent_swarm_order_whose_record_is_not_a_boolean_is_refused(tmp_path):
    """An episode order on world's stdin takes ``record`` as a JSON boolean only: ``"false"`` is not false."""
    import json

    from swarm.transport.runtime import Fatal
    from world.__main__ import episodes_from

    cfg = resolve_run("2013japan", "dfs", robots=2, max_ticks=5)
    good = json.dumps({"config": cfg.to_json(), "out": str(tmp_path / "a"), "record": False})
    assert next(episodes_from([good])).record is False
    bad = json.dumps({"config": cfg.to_json(), "out": str(tmp_path / "b"), "record": "false"})
    with pytest.raises(Fatal, match="record must be true or false"):
        next(episodes_from([bad]))
