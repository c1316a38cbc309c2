"""Heterogeneous teams through the real multi-process runtime (world, netem and robot processes over Zenoh):
a mixed team gives exactly the simulator's files, a persistent swarm's team episode equals a fresh run, each
robot process knows what its setup says and no more, and a bad team is one line and exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from swarm.config import RunConfig, resolve_run
from swarm.launch import RunSpec, Swarm, run
from swarm.sim import run_config, run_summary, write_artifacts
from swarm.team import spec_to_wire
from tests.conftest import REPO
from world.core import corridor_view
from world.maze import load_maze
from world.metrics import SPEED_METRIC_COLUMNS

pytestmark = pytest.mark.e2e

#: Every capability at once: speeds 2 and 3, corridor sensing of two depths, three transmit ranges (one of
#: them cutting robot 3 off from the far corners), a start moved off its corner.
MIXED = """\
[[robot]]
speed = 2
sensing = "corridor"
depth = 4
range = 700

[[robot]]
sensing = "corridor"
range = 1200

[[robot]]
start = [3, 12]

[[robot]]
start = [10, 10]
speed = 3
range = 450
"""

#: summary.json and config.json fields that name the processes or time them, not the episode's results.
RUN_FIELDS = {"run_id", "wall_s", "ticks_per_s", "tick_latency_ms", "record"}


def team_file(tmp_path: Path, text: str = MIXED, name: str = "mixed.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def sim_files(cfg: RunConfig, out: Path) -> Path:
    """The simulator's files for ``cfg``, written by ``python -m swarm.sim --out``'s writer."""
    res = run_config(cfg)
    write_artifacts(out, cfg, res, run_summary(cfg, res, "sim", 1.0))
    return out


def same_runs(a: Path, b: Path) -> None:
    for name in ("metrics.csv", "trajectories.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.mark.parametrize("strategy,known", [("frontier", True), ("commrl", False)])
def test_a_mixed_team_through_the_processes_equals_the_simulator(tmp_path, strategy, known):
    path = team_file(tmp_path, ("known = true\n" if known else "") + MIXED)
    cfg = resolve_run("2013japan", strategy, team=str(path), loss=0.05, range_px=1000.0, seed=5,
                      max_ticks=2000)
    summary = run(RunSpec(config=cfg, out=str(tmp_path / "run"), record=False, timeout=300))
    same_runs(tmp_path / "run", sim_files(cfg, tmp_path / "sim"))
    assert summary["end"] == "coverage"
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0]
    assert header.split(",") == list(SPEED_METRIC_COLUMNS)
    recorded = json.loads((tmp_path / "run" / "config.json").read_text())
    assert recorded["team_file"] == str(path) and recorded["team_id"] == cfg.team_id
    assert RunConfig.from_json(recorded) == cfg
    # The radio gated by the sender's range: robot 3 (450 px) at (10, 10) cannot reach robot 0's corner.
    links = {(r["src"], r["dst"]): r for r in summary["links"]}
    assert links[(3, 0)]["dropped_range"] > 0


def test_a_persistent_swarms_team_episode_equals_a_fresh_run_and_the_next_default_one_is_todays(tmp_path):
    mixed = resolve_run("2013japan", "commrl", team=str(team_file(tmp_path)), loss=0.05, seed=8,
                        max_ticks=2000)
    plain = resolve_run("2013japan", "frontier", loss=0.05, seed=8, max_ticks=2000)
    with Swarm(4, tmp_path / "logs") as swarm:
        swarm.run(mixed, tmp_path / "swarm-mixed")
        swarm.run(plain, tmp_path / "swarm-plain")
        assert (swarm.starts, swarm.episodes) == (1, 2)
    run(RunSpec(config=mixed, out=str(tmp_path / "fresh"), record=False, timeout=300))
    same_runs(tmp_path / "swarm-mixed", tmp_path / "fresh")
    for name in ("summary.json", "config.json"):
        a, b = (json.loads((tmp_path / d / name).read_text()) for d in ("swarm-mixed", "fresh"))
        assert {k: v for k, v in a.items() if k not in RUN_FIELDS} == \
               {k: v for k, v in b.items() if k not in RUN_FIELDS}, name
    # The team's periods, sensing and ranges do not leak into the next episode of the same processes.
    same_runs(tmp_path / "swarm-plain", sim_files(plain, tmp_path / "sim-plain"))
    assert "blocked_speed" not in (tmp_path / "swarm-plain" / "metrics.csv").read_text().splitlines()[0]


PROBE = '''
import json

from swarm.grid import STAY
from swarm.robot.strategy import Param, Strategy
from swarm.team import spec_from_wire


class Probe(Strategy):
    """Stays put and fails its robot if what it was told of its team is not what the test expects."""

    id = "probe-v1"
    PARAMS = {"expect": Param(str, "{}")}

    def join_team(self, view):
        super().join_team(view)
        e = json.loads(self.params["expect"])
        me = spec_from_wire(e["specs"][self.robot_id])
        if (self.me.speed, self.me.sensing, self.me.depth, self.me.range_px) != \\
                (me.speed, me.sensing, me.depth, me.range_px):
            raise ValueError(f"robot {self.robot_id} was told it is {self.me}, not {me}")
        if [list(s) for s in self.starts] != e["starts"] or list(self.me.start) != e["starts"][self.robot_id]:
            raise ValueError(f"robot {self.robot_id} was told the starts {self.starts}")
        mates = [j for j, s in enumerate(self.team) if s is not None]
        if mates != [self.robot_id]:
            raise ValueError(f"robot {self.robot_id} knows robots {mates}: the team is not known")
        self.joined = True

    def decide(self, t, x, y):
        if not getattr(self, "joined", False) or not self.moves_at(t):
            raise RuntimeError(f"decide at t={t} (joined {getattr(self, 'joined', False)})")
        if t == 0 and int(self.map.sensed.sum()) != json.loads(self.params["expect"])["seen"][self.robot_id]:
            raise RuntimeError(f"robot {self.robot_id} sensed {int(self.map.sensed.sum())} cells at tick 0")
        return STAY, []

    def hold(self, t, x, y):
        if self.moves_at(t):
            raise RuntimeError(f"hold at t={t}, a tick it may move")
        return STAY, []
'''


def test_each_robot_process_knows_itself_the_starts_and_no_teammate_of_an_unknown_team(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    path = team_file(tmp_path)
    base = resolve_run("2013japan", team=str(path))
    maze = load_maze("2013japan")
    seen = [len(corridor_view(maze.walls, *s, r.depth if r.sensing == "corridor" else 0))
            for s, r in zip(base.starts, base.team.robots)]
    expect = {"specs": [spec_to_wire(r) for r in base.team.robots], "starts": [list(s) for s in base.starts],
              "seen": seen}
    assert seen[0] > 1 and seen[2] == 1
    cfg = resolve_run("2013japan", f"{probe}:Probe", team=str(path), params={"expect": json.dumps(expect)},
                      max_ticks=7, stop_on_coverage=False)
    summary = run(RunSpec(config=cfg, out=str(tmp_path / "run"), record=False, timeout=300))
    assert summary["ticks"] == 7 and not summary.get("failed") and "error" not in summary


@pytest.mark.parametrize("prog", ["swarm.run", "world"])
@pytest.mark.parametrize("text,key,reason", [
    ("[[robot]]\n" * 3, "robot", "3 robots in the file, the run has 4"),
    ("[[robot]]\n[[robot]]\nrange = -5\n[[robot]]\n[[robot]]\n", "robot[1].range", "range must be a finite"),
])
def test_a_bad_team_on_the_command_line_is_one_line_naming_file_and_key_and_exit_2(tmp_path, prog, text, key,
                                                                                  reason):
    path = team_file(tmp_path, text, "bad.toml")
    out = tmp_path / "out"
    extra = ["--run-id", "bad-team"] if prog == "world" else []
    p = subprocess.run([sys.executable, "-m", prog, *extra, "--maze", "2013japan", "--team", str(path),
                        "--out", str(out)], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"python -m {prog}: error: {path}: {key}: {reason}"), lines
    assert not out.exists()  # nothing was started


def test_bad_starts_on_the_command_line_are_one_line_and_exit_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "swarm.run", "--maze", "2011minos", "--starts",
                        "1,0;0,0;0,15;9,9", "--out", str(tmp_path / "o")], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip() == ("python -m swarm.run: error: --starts: robot[1].start: cell (0, 0) is walled "
                                "in (no move leads out of it)")


def test_the_runtime_team_benchmark_runs_both_teams_and_prints_the_slowdown(capsys):
    from experiments import bench_team_tick

    team = bench_team_tick.bench_team(8, 3)
    assert team.periods == (1, 2, 1, 3, 1, 2, 1, 3) and team.ranges(1500.0)[3::4] == (600.0, 600.0)
    assert [r.sensing for r in team.robots][:2] == ["cell", "corridor"]
    assert bench_team_tick.main(["--ticks", "30", "--rounds", "2"]) == 0
    out = capsys.readouterr().out
    rounds = [line.split()[2] for line in out.splitlines() if line.startswith("round ")]
    assert rounds == ["uniform", "mixed"] * 2 and "(30 ticks)" in out
    assert "slowdown" in out and "load average" in out


def test_the_simulators_command_line_takes_a_team_and_writes_what_world_writes(tmp_path):
    path = team_file(tmp_path)
    p = subprocess.run([sys.executable, "-m", "swarm.sim", "--maze", "2013japan", "--strategy", "frontier",
                        "--team", str(path), "--loss", "0.05", "--out", str(tmp_path / "sim")], cwd=REPO,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    cfg = resolve_run("2013japan", "frontier", team=str(path), loss=0.05)
    assert json.loads((tmp_path / "sim" / "summary.json").read_text())["team_id"] == cfg.team_id
    assert RunConfig.from_json(json.loads((tmp_path / "sim" / "config.json").read_text())) == cfg
    run(RunSpec(config=cfg, out=str(tmp_path / "run"), record=False, timeout=300))
    same_runs(tmp_path / "run", tmp_path / "sim")
