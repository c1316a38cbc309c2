"""One run configuration (swarm.config): resolved once, recorded in config.json, and what every process runs by,
however the run was started."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from netem.core import RadioProfile
from swarm.config import ConfigError, RunConfig, read_config, resolve_run
from swarm.run_flags import merge_radio
from swarm.sim import run_config
from swarm.transport.session import endpoint, free_port
from tests.conftest import REPO, read_csv


def test_a_configuration_survives_json_exactly():
    cfg = resolve_run("2013japan", "commrl", robots=5, seed=9, loss=0.07, range_px=900.0, max_ticks=321,
                      stop_on_coverage=False, tick_ms=250.0)
    again = RunConfig.from_json(json.loads(json.dumps(cfg.to_json())))
    assert again == cfg
    assert (again.loss, again.range, again.radio.tick_s) == (0.07, 900.0, 0.25)
    assert again.starts[:4] == ((0, 0), (15, 0), (0, 15), (15, 15)) and len(again.starts) == 5


def test_unknown_or_missing_keys_are_one_line_errors():
    good = resolve_run("2013japan").to_json()
    with pytest.raises(ConfigError, match="unknown key bogus"):
        RunConfig.from_json({**good, "bogus": 1})
    missing = dict(good)
    del missing["seed"]
    with pytest.raises(ConfigError, match="missing seed"):
        RunConfig.from_json(missing)
    with pytest.raises(ConfigError, match="schema"):
        RunConfig.from_json({**good, "schema": 99})


@pytest.mark.parametrize("kw,needle", [
    ({"maze": "no-such-maze"}, "no-such-maze"),
    ({"strategy": "nope"}, "unknown strategy 'nope'"),
    ({"robots": 300}, "do not fit"),
    ({"loss": 1.5}, "loss"),
    ({"clock": "sundial"}, "clock"),
])
def test_settings_that_make_no_run_are_config_errors(kw, needle):
    with pytest.raises(ConfigError, match=needle):
        resolve_run(**{"maze": "2013japan", **kw})


def test_world_and_netem_must_not_disagree_on_the_radio():
    assert merge_radio({"loss": 0.1}, {"range_px": 900.0}) == {"loss": 0.1, "range_px": 900.0}
    assert merge_radio({"loss": 0.1}, {"loss": 0.1}) == {"loss": 0.1}
    with pytest.raises(ConfigError, match=r"loss 0.1 \(world\) vs 0.05 \(netem\)"):
        merge_radio({"loss": 0.1}, {"loss": 0.05})


def test_a_config_file_names_its_problem(tmp_path):
    bad = tmp_path / "c.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match=str(bad)):
        read_config(str(bad))
    with pytest.raises(ConfigError, match="cannot read"):
        read_config(str(tmp_path / "missing.json"))


def _hand_assembled(tmp_path: Path, run_id: str, world_args: list[str], netem_args: list[str],
                    robots: int = 3) -> tuple[list[int], list[str]]:
    """README's recipe: a router, then world, netem and each robot as separate commands (clients of the
    router), no launcher. Returns (exit statuses, stderr texts) of world, netem, robots."""
    ep = endpoint("127.0.0.1", free_port())
    router = subprocess.Popen([sys.executable, "-m", "swarm.transport.router", "--listen", ep], cwd=REPO,
                              stderr=subprocess.PIPE, text=True)
    procs: list[subprocess.Popen] = []
    try:
        assert "listening" in router.stderr.readline()
        client = ["--mode", "client", "--connect", ep, "--run-id", run_id]
        commands = [["world", *client, "--maze", "2013japan", "--robots", str(robots), "--out",
                     str(tmp_path / "out"), "--no-record", *world_args],
                    ["netem", *client, *netem_args]]
        commands += [["swarm.robot", *client, "--id", str(k)] for k in range(robots)]
        procs = [subprocess.Popen([sys.executable, "-m", *c], cwd=REPO, stderr=subprocess.PIPE, text=True)
                 for c in commands]
        errs = [p.communicate(timeout=120)[1] for p in procs]
        return [p.returncode for p in procs], errs
    finally:
        for p in [*procs, router]:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)


@pytest.mark.e2e
@pytest.mark.parametrize("how", ["flags", "file"])
def test_a_hand_assembled_run_records_the_radio_netem_used(tmp_path, how):
    """Radio settings given to netem only (flags, or a --radio file) are what config.json and summary.json
    record, what netem reports it ran, and what the run did: it equals the simulator with that radio."""
    if how == "flags":
        netem_args = ["--loss", "0.2", "--range", "700"]
    else:
        radio = tmp_path / "radio.toml"
        radio.write_text('loss = 0.2\nrange_px = 700.0\ndelay_us = 20000.0\n')
        netem_args = ["--radio", str(radio)]
    codes, errs = _hand_assembled(tmp_path, f"hand-{how}", ["--seed", "5", "--max-ticks", "120"], netem_args)
    assert codes == [0] * len(codes), errs
    out = tmp_path / "out"
    cfg = json.loads((out / "config.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert (cfg["loss"], cfg["range"]) == (0.2, 700.0) == (summary["loss"], summary["range"])
    assert cfg["radio"] == summary["netem_radio"]
    if how == "file":
        assert cfg["radio"]["delay_us"] == 20000.0 and cfg["radio"]["name"] == "radio"
    sim = run_config(RunConfig.from_json(cfg))
    rows = read_csv(out / "metrics.csv")
    assert [int(r["covered"]) for r in rows] == [r["covered"] for r in sim.rows]
    assert [int(r["msgs_dropped_loss"]) for r in rows] == [r["msgs_dropped_loss"] for r in sim.rows]
    assert sum(r["msgs_dropped_range"] for r in sim.rows) > 0  # 700 px does cut links here


@pytest.mark.e2e
def test_world_and_netem_told_different_radios_fail_the_run_naming_both(tmp_path):
    codes, errs = _hand_assembled(tmp_path, "hand-clash", ["--loss", "0.1"], ["--loss", "0.05"])
    assert codes[0] == 1
    line = errs[0].strip().splitlines()[-1]
    assert "loss 0.1 (world) vs 0.05 (netem)" in line, errs[0]
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.e2e
def test_netem_started_for_another_team_size_fails_the_run(tmp_path):
    codes, errs = _hand_assembled(tmp_path, "hand-size", [], ["--robots", "5"])
    assert codes[0] == 1
    assert "netem was started for 5 robots (--robots), the run has 3" in errs[0], errs[0]


@pytest.mark.e2e
def test_the_launcher_gives_world_the_configuration_it_resolved(tmp_path):
    """swarm.run resolves the configuration before anything starts and records it; world runs by exactly it."""
    p = subprocess.run([sys.executable, "-m", "swarm.run", "--maze", "2013japan", "--strategy", "dfs", "--robots",
                        "3", "--loss", "0.1", "--seed", "4", "--max-ticks", "80", "--no-record", "--out",
                        str(tmp_path / "run")], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    cfg = read_config(str(tmp_path / "run" / "config.json"))
    assert cfg == resolve_run("2013japan", "dfs", robots=3, loss=0.1, range_px=None, seed=4, max_ticks=80)
    assert isinstance(cfg.radio, RadioProfile) and cfg.radio.loss == 0.1
