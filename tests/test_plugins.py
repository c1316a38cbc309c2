"""A researcher's own strategy, in every form a spec takes, everywhere a strategy is taken.

The forms (swarm.robot.strategies.load): a built-in name, ``package.module:Class``, ``path/to/file.py:Class``
and an entry point of ``mazeswarm.strategies``; the places: ``python -m swarm.conformance``, ``python -m
swarm.sim``, ``python -m swarm.run`` (world and every robot process load it) and ``python -m swarm.robot``'s
check. The example package ``examples/mazeswarm-wallfollower`` is installed with pip into a temporary folder
(offline, no build isolation) and put on the child processes' PYTHONPATH, so the project's venv is unchanged.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from swarm.config import ConfigError, resolve_run
from swarm.conformance import check_strategy
from swarm.robot.strategies import BUILTIN, StrategyError, StrategyWarning, aliases, builtin_id, load
from swarm.sim import run_config
from tests.conftest import REPO, read_csv
from tests.test_cli import assert_usage_error
from world.metrics import METRIC_COLUMNS

EXAMPLE = REPO / "examples" / "mazeswarm-wallfollower"
WALLFOLLOWER_FILE = f"{EXAMPLE}/mazeswarm_wallfollower/__init__.py:WallFollower"
DFS_MODULE = "swarm.robot.strategies.dfs_v3:DFSv3"


def run_cli(*args: str, env: dict[str, str] | None = None, timeout: float = 120
            ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout, env=env)


def files_of(out: Path) -> tuple[bytes, bytes]:
    return (out / "metrics.csv").read_bytes(), (out / "trajectories.csv").read_bytes()


# -- a built-in named by its module is the built-in ------------------------------------------------------

def test_a_builtin_named_by_its_module_is_the_builtin_class_and_configuration():
    """``swarm.robot.strategies.dfs_v3:DFSv3`` imports the very module ``dfs`` names: the same class, so the run's
    configuration records the built-in's versioned id as the spec robots load (one run, one config.json)."""
    newest = aliases()["dfs"]
    assert load(DFS_MODULE) is load("dfs") is load(newest)
    assert builtin_id(load(DFS_MODULE)) == newest
    by_name = resolve_run("2013japan", "dfs", loss=0.05, seed=3)
    by_module = resolve_run("2013japan", DFS_MODULE, loss=0.05, seed=3)
    assert by_module.strategy_spec == by_name.strategy_spec == newest
    assert by_module.to_json() == by_name.to_json()
    a, b = run_config(by_name), run_config(by_module)
    assert a.rows == b.rows and a.trajectories == b.trajectories


def test_a_copy_of_a_builtin_that_keeps_its_id_is_refused(tmp_path):
    """A class that carries a built-in's id without being it (a file copy of dfs.py, another module, another
    class) would publish results under that id; so would the built-in's own file loaded by path."""
    copy = tmp_path / "mydfs.py"
    copy.write_text("from swarm.grid import STAY\nfrom swarm.robot.strategy import Strategy\n\n\n"
                    "class DFS(Strategy):\n    id = 'dfs-v1'\n\n"
                    "    def decide(self, t, x, y):\n        return STAY, []\n")
    with pytest.raises(StrategyError, match="has the id 'dfs-v1' of a built-in strategy but is another"):
        load(f"{copy}:DFS")
    with pytest.raises(StrategyError, match=r"give dfs-v\d+ to run the built-in"):
        load(f"{REPO}/swarm/robot/strategies/dfs.py:DFS")
    copy.write_text(copy.read_text().replace("'dfs-v1'", "'mydfs-v1'"))
    assert load(f"{copy}:DFS").id == "mydfs-v1"
    assert builtin_id(load(f"{copy}:DFS")) is None


def fake_distribution(root: Path, name: str, entry_points: dict[str, str], sid: str = "mine-v1") -> Path:
    """An installed distribution as importlib.metadata finds it: NAME.dist-info with METADATA and
    entry_points.txt, plus the module ``NAME_mod`` with a strategy class ``Mine`` of id ``sid``."""
    info = root / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[mazeswarm.strategies]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items()))
    (root / f"{name}_mod.py").write_text(
        "from swarm.grid import STAY\nfrom swarm.robot.strategy import Strategy\n\n\n"
        f"class Mine(Strategy):\n    id = {sid!r}\n\n"
        "    def decide(self, t, x, y):\n        return STAY, []\n")
    return root


def test_an_entry_point_named_like_a_builtin_warns_and_the_builtin_wins(tmp_path, monkeypatch):
    """Precedence: built-in names first. An entry point called ``dfs`` is not used for ``dfs`` (or
    ``dfs-v1``), and saying so is a StrategyWarning that names how to load it; under its own name an entry
    point loads."""
    monkeypatch.syspath_prepend(str(fake_distribution(tmp_path, "fakeplug", {
        "dfs": "fakeplug_mod:Mine", "dfs-v1": "fakeplug_mod:Mine", "mine": "fakeplug_mod:Mine"})))
    for name in ("dfs", "dfs-v1"):
        with pytest.warns(StrategyWarning, match=r"entry point .* \(fakeplug_mod:Mine\) is not used"):
            assert builtin_id(load(name)) == (name if name in BUILTIN else aliases()[name])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load("mine").id == "mine-v1"
        assert load("fakeplug_mod:Mine") is load("mine")
        assert load("frontier").id == "frontier-v1"  # no entry point of that name: no warning


def test_an_entry_point_class_with_a_builtin_id_is_refused(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(fake_distribution(tmp_path, "impostor", {"notdfs": "impostor_mod:Mine"},
                                                      sid="dfs-v1")))
    with pytest.raises(StrategyError, match="'notdfs' has the id 'dfs-v1' of a built-in"):
        load("notdfs")


def test_the_example_of_docs_strategies_md_passes_conformance(tmp_path):
    """The code block of "Write your own strategy" is a working strategy, file form and parameter included."""
    text = (REPO / "docs" / "strategies.md").read_text()
    section = text[text.index("## Write your own strategy"):]
    code = section[section.index("```python\n") + 10:]
    (tmp_path / "mine.py").write_text(code[:code.index("```")])
    rep = check_strategy(f"{tmp_path}/mine.py:Nearest", "2015apec", loss=0.1, seed=3, params={"jam": "3"})
    assert rep.ok and rep.strategy == "mynearest-v1[jam=3]", str(rep)


# -- conformance --------------------------------------------------------------------------------------------

def test_check_strategy_takes_any_spec_and_its_parameters():
    rep = check_strategy(WALLFOLLOWER_FILE, "2013japan", loss=0.1, seed=2, params={"hand": "right"})
    assert rep.ok, str(rep)
    assert rep.strategy == "wallfollower-v1[hand=right]" and rep.params == {"hand": "right"}
    assert rep.bytes_per_robot_tick == 4.0  # [x, y, walls], one broadcast per robot per tick
    left = check_strategy(WALLFOLLOWER_FILE, "2013japan", loss=0.1, seed=2)
    assert left.strategy == "wallfollower-v1" and left.ticks != rep.ticks  # the parameter reaches the robots
    with pytest.raises(ConfigError, match="hand"):
        check_strategy(WALLFOLLOWER_FILE, "2013japan", loss=0.1, seed=2, params={"hand": "both"})


@pytest.mark.e2e
@pytest.mark.parametrize("args,needle", [
    (["--strategy", "dfs", "--maze", "2013japan", "--robots", "-1"], "--robots"),
    (["--strategy", "dfs", "--maze", "2013japan", "--robots", "300"], "do not fit"),
    (["--strategy", "dfs", "--maze", "2013japan", "--loss", "2"], "--loss"),
    (["--strategy", "dfs", "--maze", "2013japan", "--seed", "x"], "--seed"),
    (["--strategy", "dfs", "--maze", "2013japan", "--max-ticks", "0"], "--max-ticks"),
    (["--strategy", "dfs", "--maze", "no-such-maze"], "no-such-maze"),
    (["--strategy", "telepathy", "--maze", "2013japan"], "telepathy"),
    (["--strategy", "nowhere.py:Mine", "--maze", "2013japan"], "not a file"),
    (["--strategy", "swarm.grid:STAY", "--maze", "2013japan"], "not a subclass"),
    (["--strategy", "dfs", "--maze", "2013japan", "--param", "x"], "KEY=VALUE"),
    (["--strategy", "dfs", "--maze", "2013japan", "--param", "x=1"], "unknown parameter x"),
    (["--strategy", WALLFOLLOWER_FILE, "--maze", "2013japan", "--param", "hand=both"], "hand"),
    (["--maze", "2013japan"], "--strategy"),
])
def test_bad_input_to_conformance_is_one_line_and_exit_2(args, needle):
    assert_usage_error(run_cli("swarm.conformance", *args), needle)


def test_every_conformance_flag_has_help():
    from swarm.conformance import parser

    actions = [a for a in parser()._actions if a.option_strings and a.dest != "help"]
    assert {a.dest for a in actions} == {"strategy", "param", "maze", "loss", "seed", "robots", "max_ticks"}
    assert all(a.help for a in actions), [a.dest for a in actions if not a.help]


# -- python -m swarm.sim -----------------------------------------------------------------------------------

@pytest.mark.e2e
def test_sim_command_prints_the_summary_and_writes_the_runs_files(tmp_path):
    out = tmp_path / "sim"
    p = run_cli("swarm.sim", "--maze", "2015apec", "--strategy", WALLFOLLOWER_FILE, "--param", "hand=right",
                "--loss", "0.1", "--seed", "4", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "strategy wallfollower-v1[hand=right], 4 robots, loss 0.1" in p.stdout
    cfg = resolve_run("2015apec", WALLFOLLOWER_FILE, params={"hand": "right"}, loss=0.1, seed=4)
    res = run_config(cfg)
    summary = json.loads((out / "summary.json").read_text())
    assert f"ticks {res.summary['ticks']} (end: coverage)" in p.stdout
    assert {k: summary[k] for k in res.summary if k != "comm"} == {k: v for k, v in res.summary.items()
                                                                   if k != "comm"}
    assert summary["comm"] == res.summary["comm"] and summary["strategy"] == cfg.strategy
    written = json.loads((out / "config.json").read_text())
    assert {k: v for k, v in written.items() if k not in ("run_id", "record")} == cfg.to_json()
    fmt = lambda v: repr(v) if isinstance(v, float) else str(v)  # noqa: E731
    assert read_csv(out / "metrics.csv") == [{c: fmt(r[c]) for c in METRIC_COLUMNS} for r in res.rows]
    traj = [(int(r["tick"]), int(r["robot"]), int(r["x"]), int(r["y"]))
            for r in read_csv(out / "trajectories.csv")]
    assert traj == sorted(res.trajectories)


@pytest.mark.e2e
@pytest.mark.parametrize("args,needle", [
    (["--maze", "2013japan", "--robots", "-1"], "--robots"),
    (["--maze", "2013japan", "--clock", "realtime"], "lockstep"),
    (["--maze", "2013japan", "--strategy", "telepathy"], "telepathy"),
    (["--maze", "2013japan", "--param", "x=1"], "unknown parameter x"),
    (["--maze", "2013japan", "--loss", "-1"], "--loss"),
    ([], "--maze"),
    (["--maze", "2013japan", "--out", "/proc/no"], "--out"),
])
def test_bad_input_to_the_sim_command_is_one_line_and_exit_2(args, needle, tmp_path):
    out = [] if "--out" in args else ["--out", str(tmp_path / "o")]
    assert_usage_error(run_cli("swarm.sim", *args, *out), needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.e2e
def test_robot_process_checks_its_strategy_in_any_form():
    base = ["swarm.robot", "--run-id", "x", "--connect", "tcp/127.0.0.1:1", "--id", "0", "--strategy"]
    assert_usage_error(run_cli(*base, f"{EXAMPLE}/mazeswarm_wallfollower/__init__.py:Nope"), "has no Nope")
    assert_usage_error(run_cli(*base, "no-such-plugin"), "unknown strategy 'no-such-plugin'")


# -- through the real runtime -------------------------------------------------------------------------------

@pytest.mark.e2e
def test_a_builtin_by_module_spec_gives_the_files_of_the_builtin_by_name(tmp_path):
    """``--strategy swarm.robot.strategies.dfs_v3:DFSv3`` and ``--strategy dfs``: the same metrics.csv and
    trajectories.csv bytes from the real runtime and from the simulator, and the same recorded spec."""
    flags = ["--maze", "2011minos", "--loss", "0.08", "--seed", "11"]
    outputs = {}
    for form in ("dfs", DFS_MODULE):
        for engine in ("swarm.run", "swarm.sim"):
            out = tmp_path / f"{engine}-{form.replace(':', '_')}"
            extra = ["--no-record"] if engine == "swarm.run" else []
            p = run_cli(engine, *flags, "--strategy", form, "--out", str(out), *extra)
            assert p.returncode == 0, p.stderr[-2000:]
            outputs[engine, form] = files_of(out)
            cfg = json.loads((out / "config.json").read_text())
            assert (cfg["strategy"], cfg["strategy_spec"]) == (aliases()["dfs"],) * 2
    assert len(set(outputs.values())) == 1, list(outputs)


@pytest.fixture(scope="module")
def installed_example(tmp_path_factory) -> dict[str, str]:
    """The example package installed with pip into a temporary folder (a copy of its source, so the build
    leaves nothing in the repository); the environment that puts it on the children's path."""
    import importlib.metadata

    major, minor = (int(v) for v in importlib.metadata.version("setuptools").split(".")[:2])
    assert (major, minor) >= (70, 1), "pip install -e '.[test]' brings setuptools >= 70.1 (wheels offline)"
    root = tmp_path_factory.mktemp("plugin")
    src, target = root / "src", root / "site"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("build", "*.egg-info"))
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--no-index", "--target", str(target), str(src)], capture_output=True, text=True,
                       timeout=180)
    assert p.returncode == 0, p.stderr[-3000:]
    eps = (next(target.glob("mazeswarm_wallfollower-*.dist-info")) / "entry_points.txt").read_text()
    assert "wallfollower = mazeswarm_wallfollower:WallFollower" in eps
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(REPO)]))


@pytest.mark.e2e
def test_the_installed_example_passes_conformance_by_its_entry_point_name(installed_example):
    p = run_cli("swarm.conformance", "--strategy", "wallfollower", "--param", "hand=right", "--maze",
                "2012japan-ef", "--loss", "0.1", env=installed_example)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.startswith("wallfollower-v1[hand=right] on 2012japan-ef loss=0.1 seed=1 robots=4: OK")


@pytest.mark.e2e
def test_the_installed_example_runs_on_the_real_runtime_as_in_the_simulator(installed_example, tmp_path):
    """world and every robot process load the strategy by its entry-point name; the run equals the
    simulator's byte for byte and carries the strategy's label."""
    flags = ["--maze", "2013japan", "--strategy", "wallfollower", "--param", "hand=right", "--loss", "0.05",
             "--seed", "5"]
    run = run_cli("swarm.run", *flags, "--no-record", "--out", str(tmp_path / "run"), env=installed_example)
    assert run.returncode == 0, run.stderr[-3000:]
    sim = run_cli("swarm.sim", *flags, "--out", str(tmp_path / "sim"), env=installed_example)
    assert sim.returncode == 0, sim.stderr[-3000:]
    assert files_of(tmp_path / "run") == files_of(tmp_path / "sim")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["strategy"] == "wallfollower-v1[hand=right]" and summary["end"] == "coverage"
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert (cfg["strategy_spec"], cfg["strategy_params"]) == ("wallfollower", {"hand": "right"})
    for k in range(4):  # every robot loaded it itself (and would have refused another id)
        assert "done at tick" in (tmp_path / "run" / "logs" / f"robot-{k}.log").read_text()
