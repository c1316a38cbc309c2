"""Tune a strategy's free numeric constants with the same optimiser and the same episode budget as every other.

What is tuned: every declared parameter (``Strategy.PARAMS``) of type int or float with both bounds, at its
*search range* (below). Booleans and strings are the switches that define the method (``share_walls``,
``share_q``, ``learn``, ``planner``, ``policy``) and are never tuned. :func:`tunable` gives the list per
strategy; ``--list`` prints it.

Search range of a parameter with default ``d`` and declared bounds ``[lo, hi]`` (the declared bounds are what a
run accepts, often far wider than sensible): ``d * 4**u`` for ``u`` in [-1, 1] (log scale, a factor of 4 either
way) when ``d`` is not 0, and ``[-1, 1]`` when it is (a weight switched off by default), both clipped to
``[lo, hi]``; ints are rounded and their range is widened to at least ``d - 2 .. d + 2``.

Optimiser: quasi-random search, a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``, seeded by ``--seed``)
over the unit cube of the search ranges. Chosen because it needs no model of the objective (so it treats every
strategy alike whatever its number of constants), its trials are fixed in advance (so they run in parallel and
the result does not depend on ``--jobs``), and it is in scipy, already a dependency. Trial 0 is the defaults,
so a strategy's incumbent is scored with the same episodes as its challengers.

Budget: ``--budget N`` episodes in all, ``--episodes K`` per trial (default 8), so ``N // K`` trials (the
defaults included). Every trial runs the same K (maze, seed) pairs (common random numbers: a maze's difficulty
cancels between trials): mazes drawn from the ``train`` set only (``--mazes`` must name training mazes),
seeds drawn from 1000..999999 only (evaluation uses seeds below 1000), both from ``--seed``.

Objective: the restricted mean time to 99% coverage to the horizon (RMST, the mean of min(T, max_ticks), an
episode that never reaches 99% counted at the horizon as a censored time, experiments/stats.py
``censored_times``) over the trial's K episodes; lower is better. The winner is the lowest RMST, ties to the
earlier trial (so the defaults win ties).

Episodes run in-process on the simulator (``swarm.sim.run_config``, bit-identical to the runtime: the
function the sim engine of the sweeps calls) in a pool of ``--jobs`` processes, loss ``--loss`` (default 0).

Writes ``DIR/record.json`` (the strategy, the tuned parameters and their ranges, mazes, seeds, loss, robots,
horizon, the optimiser and its seed, every trial's parameters, ticks per episode and score, the winner) and
``DIR/tuning.md`` (the same, readable).

``--compare TABLE`` (a strategy table's ``table.parquet`` or ``table.csv``, from ``python -m
experiments.strategy_table`` on mazes and seeds never used in tuning) prints, for every tuned id of
swarm/robot/strategies/tuned.py whose base is in the table too, the paired difference tuned - base of the
censored ticks to 99% (min(T, horizon), the RMST difference) on the same mazes and seeds, with its 95%
cluster-bootstrap interval over mazes, the Wilcoxon p on the per-maze mean differences and that p
Holm-adjusted across the rows (experiments/stats.py).

Usage::

    python -m experiments.tune --strategy frontier-v1 --budget 160 --out runs/tune/frontier-v1
    python -m experiments.tune --strategy commrl-v2 --list
    python -m experiments.tune --compare runs/strategy_table/table.parquet
"""

from __future__ import annotations

import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from experiments.stats import censored_times
from swarm.config import ConfigError, resolve_run
from swarm.flag_types import Parser, add_list, int_range, output_dir, probability, team_size
from swarm.robot.strategies import StrategyError, load
from swarm.robot.strategy import COMM, Param
from swarm.sim import run_config
from world.maze import MazeError, training_mazes
from world.mazesets import expand, set_of

PROG = "python -m experiments.tune"
OPTIMISER = "scipy.stats.qmc.Sobol(scramble=True) quasi-random search; trial 0 = the defaults"
SEED_LO, SEED_HI = 1000, 1_000_000
FACTOR = 4.0


def tunable(cls) -> dict[str, Param]:
    """The free numeric constants of a strategy class: int/float parameters with both bounds declared, less the
    communication family (swarm.robot.strategy.COMM: how much a strategy talks is the other axis of the
    ticks-vs-bytes trade-off, swept by experiments.pareto, not a constant to tune for ticks alone)."""
    return {n: p for n, p in cls.PARAMS.items()
            if n not in COMM and p.type in (int, float) and p.lo is not None and p.hi is not None}


def search_range(p: Param) -> tuple[float, float]:
    """The range searched for ``p`` (see the module docstring): a factor of 4 around a non-zero default,
    [-1, 1] around a zero one, clipped to the declared bounds; ints at least default +- 2."""
    d = float(p.default)
    if d == 0.0:
        a, b = -1.0, 1.0
    else:
        a, b = sorted((d / FACTOR, d * FACTOR))
    if p.type is int:
        a, b = min(a, d - 2), max(b, d + 2)
    return max(a, float(p.lo)), min(b, float(p.hi))


def decode(u: np.ndarray, params: dict[str, Param]) -> dict[str, int | float]:
    """A point of the unit cube as parameter values (log scale for ranges of one sign, else linear)."""
    out: dict[str, int | float] = {}
    for x, (name, p) in zip(u, params.items()):
        a, b = search_range(p)
        if a > 0 or b < 0:
            s = math.copysign(1.0, a)
            v = s * math.exp(math.log(abs(a)) + float(x) * (math.log(abs(b)) - math.log(abs(a))))
        else:
            v = a + float(x) * (b - a)
        v = min(max(v, a), b)
        out[name] = int(round(v)) if p.type is int else round(v, 4)
    return out


def episode(task: tuple[str, dict, str, int, float, int, int]) -> int | None:
    """Ticks to 99% of one episode (None: not reached within the horizon)."""
    strategy, params, maze, seed, loss, robots, max_ticks = task
    cfg = resolve_run(maze, strategy, params=params, robots=robots, seed=seed, max_ticks=max_ticks, loss=loss,
                      range_px=1500.0)
    t99 = run_config(cfg).summary["ticks_to_99"]
    return None if t99 is None else int(t99)


def plan(mazes: list[str], episodes: int, seed: int) -> list[tuple[str, int]]:
    """The (maze, seed) pairs every trial runs: distinct mazes while there are enough, seeds >= 1000."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(mazes))
    pairs = []
    for k in range(episodes):
        pairs.append((mazes[int(order[k % len(mazes)])], int(rng.integers(SEED_LO, SEED_HI))))
    return pairs


def tune(strategy: str, budget: int, seed: int, *, mazes: list[str] | None = None, episodes: int = 8,
         loss: float = 0.0, robots: int = 4, max_ticks: int = 1000, jobs: int = 2, progress=None) -> dict:
    """Run the tuning; returns the record (see the module docstring)."""
    from scipy.stats import qmc

    cls = load(strategy)
    params = tunable(cls)
    if not params:
        raise StrategyError(f"{cls.id} has no free numeric constants to tune")
    mazes = training_mazes() if mazes is None else mazes
    if budget < 2 * episodes:
        raise ValueError(f"--budget {budget} must allow at least 2 trials of --episodes {episodes}")
    n_trials = budget // episodes
    pairs = plan(mazes, episodes, seed)
    defaults = {n: p.default for n, p in params.items()}
    sob = qmc.Sobol(d=len(params), scramble=True, seed=seed)
    # Sobol points come in powers of 2; take the first n_trials - 1 of the next power (balance is not needed).
    m = max(0, math.ceil(math.log2(max(1, n_trials - 1))))
    points = sob.random_base2(m)[: n_trials - 1]
    trials = [defaults] + [decode(u, params) for u in points]
    tasks = [(cls.id, t, mz, sd, loss, robots, max_ticks) for t in trials for mz, sd in pairs]
    started = time.monotonic()
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        results = []
        it = pool.map(episode, tasks) if pool else map(episode, tasks)
        for k, r in enumerate(it, 1):
            results.append(r)
            if progress and k % episodes == 0:
                progress(k, len(tasks))
    finally:
        if pool:
            pool.shutdown()
    rows = []
    for i, t in enumerate(trials):
        ticks = results[i * episodes:(i + 1) * episodes]
        c = censored_times(ticks, max_ticks, [mz for mz, _ in pairs], method="t")
        rows.append({"trial": i, "params": t, "ticks_to_99": ticks, "never_99": c.never,
                     "rmst_99": round(c.rmst.mean, 3)})
    best = min(rows, key=lambda r: (r["rmst_99"], r["trial"]))
    changed = {n: v for n, v in best["params"].items() if v != defaults[n]}
    return {"strategy": cls.id, "command": None, "optimiser": OPTIMISER, "optimiser_seed": seed,
            "budget_episodes": len(tasks), "episodes_per_trial": episodes, "trials": len(trials),
            "objective": f"RMST of ticks to 99% to the horizon {max_ticks} (experiments.stats.censored_times), "
                         "lower is better",
            "mazes": [mz for mz, _ in pairs], "seeds": [sd for _, sd in pairs], "loss": loss, "robots": robots,
            "max_ticks": max_ticks,
            "tuned": {n: {"type": p.type.__name__, "default": p.default, "range": list(search_range(p))}
                      for n, p in params.items()},
            "not_tuned": sorted(set(cls.PARAMS) - set(params)),
            "defaults_rmst_99": rows[0]["rmst_99"], "winner": {**best, "changed": changed},
            "rows": rows, "wall_s": round(time.monotonic() - started, 1)}


def markdown(rec: dict) -> str:
    """The record as a readable page."""
    w = rec["winner"]
    lines = [f"# Tuning {rec['strategy']}", "",
             f"Command: `{rec['command']}`", "",
             f"- optimiser: {rec['optimiser']}, seed {rec['optimiser_seed']}",
             f"- budget: {rec['budget_episodes']} episodes = {rec['trials']} trials x "
             f"{rec['episodes_per_trial']} episodes (the same maze/seed pairs for every trial)",
             f"- objective: {rec['objective']}",
             f"- robots {rec['robots']}, loss {rec['loss']:g}, horizon {rec['max_ticks']} ticks, "
             f"wall time {rec['wall_s']} s",
             "- episodes: " + ", ".join(f"{m} seed {s}" for m, s in zip(rec["mazes"], rec["seeds"])),
             "- not tuned (switches and files): " + (", ".join(rec["not_tuned"]) or "none"), "",
             "| parameter | type | default | search range | winner |", "|---|---|---|---|---|"]
    for n, t in rec["tuned"].items():
        lines.append(f"| {n} | {t['type']} | {t['default']} | [{t['range'][0]:g}, {t['range'][1]:g}] | "
                     f"{w['params'][n]} |")
    verdict = (f"trial {w['trial']}, RMST {w['rmst_99']} vs the defaults' {rec['defaults_rmst_99']}; changed: "
               + (", ".join(f"{k}={v}" for k, v in w["changed"].items()) or "nothing (the defaults won)"))
    lines += ["", f"Winner: {verdict}.", "", "| trial | RMST t99 | never 99% | params |", "|---|---|---|---|"]
    for r in sorted(rec["rows"], key=lambda r: (r["rmst_99"], r["trial"])):
        ps = ", ".join(f"{k}={v}" for k, v in r["params"].items())
        lines.append(f"| {r['trial']} | {r['rmst_99']} | {r['never_99']} | {ps} |")
    return "\n".join(lines) + "\n"


def compare(rows: list[dict], max_ticks: int) -> str:
    """The ``--compare`` table (see the module docstring) of a strategy table's rows."""
    from experiments.stats import holm, paired
    from swarm.robot.strategies import BUILTIN

    tuned = {sid: load(sid).BASE for sid, spec in BUILTIN.items() if spec.startswith("swarm.robot.strategies.tuned:")}
    by: dict[str, dict] = {}
    for r in rows:
        by.setdefault(r["strategy"], {})[(r["maze_id"], r["seed"], r["loss"])] = r["ticks_to_99"]
    cells, ps = [], []
    for sid, base in sorted(tuned.items()):
        if sid not in by or base not in by:
            continue
        keys = sorted(set(by[sid]) & set(by[base]))
        cap = [(max_ticks if by[x][k] is None else min(by[x][k], max_ticks)) for x in (sid, base) for k in keys]
        a, b = cap[:len(keys)], cap[len(keys):]
        d = paired(a, b, [k[0] for k in keys])
        never = sum(by[sid][k] is None for k in keys), sum(by[base][k] is None for k in keys)
        cells.append([sid, base, str(len(keys)), str(len({k[0] for k in keys})), f"{never[0]} / {never[1]}",
                      d.diff.fmt(1, signed=True), d.fmt_p()])
        ps.append(d.p)
    head = ["| tuned | base | episodes | mazes | not 99% (tuned / base) | RMST t99 diff, tuned - base [95% CI "
            "over mazes] | Wilcoxon p (maze means) | Holm p |", "|---|---|---|---|---|---|---|---|"]
    for c, q in zip(cells, holm(ps)):
        head.append("| " + " | ".join(c + ["-" if math.isnan(q) else f"{q:.2g}"]) + " |")
    return "\n".join(head)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--strategy", help="a strategy spec (built-in id, module:Class, file.py:Class)")
    p.add_argument("--compare", metavar="TABLE", help="a strategy table: tuned ids against their bases (above)")
    p.add_argument("--budget", type=int_range(2, 10**7), help="episodes in all, the same for every strategy")
    p.add_argument("--out", type=output_dir, help="folder for record.json and tuning.md")
    p.add_argument("--list", action="store_true", help="print the tunable constants and their ranges, run nothing")
    add_list(p, "--mazes", default=None, help="training mazes: names or the set 'train' (default: train)")
    p.add_argument("--episodes", type=int_range(1, 10**4), default=8, help="episodes per trial (default 8)")
    p.add_argument("--seed", type=int_range(0, 2**31 - 1), default=1,
                   help="optimiser seed: the Sobol scramble and the maze/seed pairs (default 1)")
    p.add_argument("--loss", type=probability, default=0.0, help="packet loss (default 0)")
    p.add_argument("--robots", type=team_size, default=4, help="team size (default 4)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000, help="horizon in ticks (default 1000)")
    p.add_argument("--jobs", type=int_range(1, 256), default=2, help="worker processes (default 2)")
    a = p.parse_args(argv)
    if a.compare:
        from experiments.tables import read_table

        try:
            rows = read_table(a.compare)
        except (OSError, ValueError) as e:
            p.error(f"cannot read {a.compare}: {e}")
        print(f"<!-- {PROG} --compare {a.compare}; horizon {a.max_ticks} -->")
        print(compare(rows, a.max_ticks))
        return 0
    if a.strategy is None:
        p.error("--strategy is required (unless --compare)")
    try:
        cls = load(a.strategy)
    except StrategyError as e:
        p.error(str(e))
    params = tunable(cls)
    if a.list:
        for n, q in params.items():
            lo, hi = search_range(q)
            print(f"{n}\t{q.type.__name__}\tdefault {q.default}\trange [{lo:g}, {hi:g}]")
        print("not tuned: " + ", ".join(sorted(set(cls.PARAMS) - set(params))))
        return 0
    if a.budget is None or a.out is None:
        p.error("--budget and --out are required (unless --list)")
    mazes = expand(a.mazes) if a.mazes else training_mazes()
    try:
        if not params:
            raise StrategyError(f"{cls.id} has no free numeric constants to tune")
        for m in mazes:
            if set_of(m) != "train":
                raise ValueError(f"maze {m!r} is not a training maze: tuning uses the train set only")
            resolve_run(m, a.strategy, robots=a.robots)
        if a.budget < 2 * a.episodes:
            raise ValueError(f"--budget {a.budget} must allow at least 2 trials of --episodes {a.episodes}")
    except (ConfigError, MazeError, StrategyError, ValueError) as e:
        p.error(str(e))

    def progress(done: int, total: int) -> None:
        print(f"{cls.id}: {done}/{total} episodes", file=sys.stderr, flush=True)

    rec = tune(a.strategy, a.budget, a.seed, mazes=mazes, episodes=a.episodes, loss=a.loss, robots=a.robots,
               max_ticks=a.max_ticks, jobs=a.jobs, progress=progress)
    rec["command"] = f"{PROG} " + " ".join(sys.argv[1:] if argv is None else argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "record.json").write_text(json.dumps(rec, indent=1) + "\n")
    (out / "tuning.md").write_text(markdown(rec))
    w = rec["winner"]
    print(f"{rec['strategy']}: defaults RMST {rec['defaults_rmst_99']}, winner trial {w['trial']} RMST "
          f"{w['rmst_99']}, changed: " + (", ".join(f"{k}={v}" for k, v in w["changed"].items()) or "nothing"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
