"""``python -m experiments.reference``: the reference optimum of each maze, bounds and offline plans.

Per maze and start set (the run's default starts for ``--robots``: the four corners for 4), a lower bound on
the ticks to 99% of the reachable cells (experiments.optimum.bounds: the best of the workload, distance and
dead-end-branch and bridge bounds, the cut relaxation of covering walks and the time-expanded flow relaxation
with the first-entry rule, bounded by its Lagrangian) and an offline plan that knows the maze (experiments.optimum.planner: OR-Tools' routing
solver, min-max by bisection on a route cap, then guided local search on the longest route, replayed through
the world's rules), written as ``DIR/plans.json``, each maze within ``--time-limit`` seconds (candidate
episodes on top)::

    {MAZE: {"lower_bound": int, "ticks": int, "source": str, "paths": [[[x, y], ...], ...],
            "bounds": {"workload": int, "distance": int, "branch": int, "bridge": int, "cut": int, "flow": int,
                       "best": int},
            "robots": int, "starts": [[x, y], ...], "bound_s": float, "solver_s": float, "candidates_s": float,
            "wall_s": float}}

The plan replays as a strategy: ``python -m swarm.sim --maze MAZE --strategy reference --param plan=DIR/plans.json
--param maze=MAZE`` (or ``swarm.run``) reaches 99% at exactly ``ticks``. Needs OR-Tools
(``pip install 'mazeswarm[reference]'``). docs/optimum.md.

Usage::

    python -m experiments.reference --robots 4 --out runs/reference          # the 17 paper mazes
    python -m experiments.reference --mazes 2013japan,2015apec --time-limit 20 --out o
    python -m experiments.reference --candidates dfs,frontier,commrl,memory-greedy --out o   # keep the best
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from experiments.optimum import bounds, planner
from experiments.optimum.graph import CellGraph
from experiments.optimum.plans import PlansError, read_plans
from swarm.flag_types import Parser, add_list, int_range, non_negative, output_dir, positive, seed_list
from swarm.grid import start_cells
from world.maze import PAPER_MAZES, MazeError, load_maze
from world.mazesets import expand

PROG = "python -m experiments.reference"


def recorded_candidates(folder: Path, maze, starts) -> list[tuple[str, list]]:
    """(label, paths) of every finished episode under ``folder`` (a sweep's ``--out``: its ``episodes/*/``
    with config.json and trajectories.csv) on this maze (its maze id) with these starts: what a strategy did
    is achievable whatever the radio did, since a plan replays without messages."""
    import csv

    out = []
    for conf_path in sorted(folder.glob("episodes/*/config.json")):
        traj = conf_path.with_name("trajectories.csv")
        try:
            conf = json.loads(conf_path.read_text())
            if conf.get("maze_id") != maze.maze_id or [list(c) for c in conf.get("starts", [])] != \
                    [list(c) for c in starts] or not traj.is_file():
                continue
            with open(traj, newline="") as f:
                rows = [(int(r["tick"]), int(r["robot"]), int(r["x"]), int(r["y"])) for r in csv.DictReader(f)]
        except (OSError, ValueError, KeyError, TypeError):  # a half-written or foreign folder: not a candidate
            continue
        label = f"{conf.get('strategy_id', '?')} (loss {conf.get('loss', 0):g}, seed {conf.get('seed')}, recorded)"
        out.append((label, planner.from_trajectories(rows, len(starts))))
    return out


def split_time(limit: float) -> tuple[float, float, float, float]:
    """A maze's ``--time-limit`` as (the flow bound's seconds, the cut bound's, the routing bisection's, the
    polish's): 15%, 15%, 35% and 30%, a 5% margin left for the replays and the combinatorial bounds."""
    return 0.15 * limit, 0.15 * limit, 0.35 * limit, 0.30 * limit


def reference(maze, robots: int, seconds: float, lp_solves: int = 4, candidates: tuple[str, ...] = (),
              polish: float = 0.0, candidate_seeds: tuple[int, ...] = (1,),
              recorded: tuple[Path, ...] = (), earlier: tuple[dict, ...] = (), bound_seconds: float | None = None,
              flow_method: str = "lagrangian", cut_rounds: int = 0, cut_seconds: float | None = None) -> dict:
    """The plans.json entry of one maze (see the module docstring); ``candidates``: strategies whose episodes
    at loss 0 and ``candidate_seeds`` (on the simulator) are also replayed as plans, and so is every episode
    recorded in the ``recorded`` sweep folders (:func:`recorded_candidates`), the shortest plan kept
    (``"source"``); ``polish``: seconds of planner.polish_routes after the bisection; ``bound_seconds``: the
    most the flow bound's search (``flow_method``, at most ``lp_solves`` probes) may take, ``cut_seconds`` the cut
    bound's (at most ``cut_rounds`` rounds); ``earlier``: entries of
    earlier plans.json files for this maze: their plans are candidates and their bounds are kept (a bound is
    a proof, whenever it was found) when their starts are these."""
    starts = start_cells(maze.width, maze.height, robots)
    t0 = time.perf_counter()
    g = CellGraph.of(maze, starts)
    lb = bounds.lower_bound(g, lp_solves, seconds=bound_seconds, method=flow_method, cut_rounds=cut_rounds,
                            cut_seconds=cut_seconds)
    earlier = tuple(e for e in earlier if [list(c) for c in e.get("starts", [])] == [list(c) for c in starts])
    for e in earlier:
        for k, v in e.get("bounds", {}).items():
            if k != "best" and type(v) is int and v > lb.get(k, -1):
                lb[k] = v
    lb["best"] = max(v for k, v in lb.items() if k != "best")
    t1 = time.perf_counter()
    plan, source = planner.plan(maze, starts, seconds, lo=lb["best"], polish=polish), "routing"
    t2 = time.perf_counter()
    for strategy in candidates:
        from swarm.sim import simulate

        for seed in candidate_seeds:
            res = simulate(maze, strategy, robots=robots, loss=0.0, seed=seed, max_ticks=5000)  # default starts
            if res.summary["ticks_to_99"] is not None:
                other = planner.replay(maze, planner.from_trajectories(res.trajectories, robots))
                if other.ticks < plan.ticks:
                    plan, source = other, f"{strategy} (loss 0, seed {seed})"
    for e in earlier:
        try:
            other = planner.replay(maze, e["paths"])
        except (ValueError, KeyError, TypeError):
            continue
        if other.ticks < plan.ticks:
            plan, source = other, e.get("source", "an earlier plan") + " (earlier plans.json)"
    for folder in recorded:
        for label, paths in recorded_candidates(folder, maze, starts):
            try:
                other = planner.replay(maze, paths)
            except ValueError:  # an episode that never reached 99% (or a robot that left): not a plan
                continue
            if other.ticks < plan.ticks:
                plan, source = other, label
    t3 = time.perf_counter()
    return {"lower_bound": lb["best"], "ticks": plan.ticks, "source": source, "paths": [[list(c) for c in p] for p in plan.paths],
            "bounds": lb, "robots": robots, "starts": [list(s) for s in starts],
            "bound_s": round(t1 - t0, 2), "solver_s": round(t2 - t1, 2), "candidates_s": round(t3 - t2, 2),
            "wall_s": round(t3 - t0, 2)}


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description="Lower bounds and offline plans of the reference optimum (plans.json).")
    add_list(p, "--mazes", default=list(PAPER_MAZES),
             help="maze names, files or sets (paper, train, eval, 32x32: world.mazesets; default: the 17 paper "
                  "mazes)")
    p.add_argument("--robots", type=int_range(1, 64), default=4, help="robots, at the run's default starts")
    p.add_argument("--time-limit", type=positive, default=60.0, metavar="SECONDS",
                   help="seconds per maze for the flow bound, the cut bound, the routing and the polish "
                        "together (15%%, 15%%, 35%% and 30%%; candidate episodes come on top; default 60)")
    p.add_argument("--seconds", type=positive, default=None,
                   help="the routing solver's time per maze (default: 35%% of --time-limit)")
    p.add_argument("--polish-seconds", type=non_negative, default=None,
                   help="seconds of guided local search on the longest route after the bisection (0: none; "
                        "default: 30%% of --time-limit)")
    p.add_argument("--flow-method", choices=["lagrangian", "lp"], default="lagrangian",
                   help="the flow bound's upper bound on the relaxation: its Lagrangian by dynamic "
                        "programming (default, seconds) or the LP solved by HiGHS (minutes a solve)")
    add_list(p, "--candidate-seeds", parse=seed_list, default=[1],
             help="seeds of the candidates' loss-0 episodes (default 1)")
    add_list(p, "--candidates-from", default=[], metavar="DIR",
             help="sweep folders (their --out) whose recorded episodes on the maze, at any loss, are "
                  "candidate plans too")
    add_list(p, "--earlier", default=[], metavar="FILE",
             help="earlier plans.json files: their plans are candidates, their bounds kept (same starts)")
    p.add_argument("--cut-rounds", type=int_range(0, 1000), default=40,
                   help="separation rounds of the cut bound, each within the time limit (0: none)")
    p.add_argument("--lp-solves", type=int_range(0, 100), default=20,
                   help="probes of the flow bound's search, each within the time limit (0: the combinatorial "
                        "bounds only)")
    add_list(p, "--candidates", default=[], help="strategies whose loss-0 seed-1 episode is also a candidate "
             "plan (the shortest is kept: an offline plan may do what an online strategy did)")
    p.add_argument("--out", type=output_dir, required=True, help="folder for plans.json")
    args = p.parse_args(argv)
    try:
        mazes = {name: load_maze(name) for name in expand(args.mazes)}
    except MazeError as e:
        p.error(str(e))
    earlier = []
    for path in args.earlier:
        try:
            earlier.append(read_plans(path))
        except PlansError as e:
            p.error(f"--earlier: {e}")
    out: dict = {}
    bound_s, cut_s, route_s, polish_s = split_time(args.time_limit)
    route_s = route_s if args.seconds is None else args.seconds
    polish_s = polish_s if args.polish_seconds is None else args.polish_seconds
    for name, maze in mazes.items():
        try:
            out[name] = entry = reference(maze, args.robots, route_s, args.lp_solves, tuple(args.candidates),
                                          polish_s, tuple(args.candidate_seeds),
                                          tuple(Path(d) for d in args.candidates_from),
                                          tuple(e[name] for e in earlier if name in e), bound_s,
                                          args.flow_method, args.cut_rounds, cut_s)
        except planner.MissingSolver as e:
            p.error(str(e))
        print(f"{name}: lower bound {entry['lower_bound']} ({entry['bounds']}), plan {entry['ticks']} ticks, "
              f"ratio {entry['ticks'] / max(1, entry['lower_bound']):.3f}, from {entry['source']}, {entry['wall_s']} s", flush=True)
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "plans.json").write_text(json.dumps(out, separators=(",", ":")) + "\n")
    ratios = [e["ticks"] / max(1, e["lower_bound"]) for e in out.values()]
    print(f"mean plan / lower bound {sum(ratios) / len(ratios):.3f} over {len(ratios)} mazes; "
          f"wrote {folder / 'plans.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
