"""The life of one sweep command: parse, plan, run the missing episodes, then write the table, curves,
figures and report (the three sweeps are thin front ends of :func:`sweep_main`)."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from experiments.common import (
    CURVE_COLUMNS,
    SWEEP_TITLES,
    Episode,
    Plan,
    UsageError,
    build_plan,
    execute,
    fmt_duration,
    gather,
    is_finished,
    make_parser,
    read_json,
    shard_of,
    write_csv,
    write_json,
    write_parquet,
)
from experiments.report import build_report


def write_outputs(out: Path, rows: list[dict], curves: list[dict] | None, meta: dict) -> None:
    """Table (Parquet + CSV), curves, figures and report into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_parquet(out / "table.parquet", rows)
    write_csv(out / "table.csv", rows)
    if curves is not None:
        write_parquet(out / "curves.parquet", curves, CURVE_COLUMNS)
    build_report(rows, curves, out, meta)



def sweep_main(sweep: str, doc: str, argv: list[str] | None, grid) -> int:
    """The whole life of one sweep command. ``grid(parser) -> callable(args) -> (losses, ranges)``."""
    p = make_parser(sweep, doc)
    resolve_grid = grid(p)
    args = p.parse_args(argv)
    prog = p.prog
    try:
        losses, ranges = resolve_grid(args)
        plan = build_plan(sweep, args, losses, ranges)
    except UsageError as e:
        p.error(str(e))
    everything = plan.episodes()
    mine = shard_of(everything, *args.shard) if args.shard else everything
    out = Path(args.out)
    if args.list:
        for ep in mine:
            print(f"{'done' if is_finished(out, ep) else 'todo'} {ep.key}")
        return 0
    try:
        return _sweep(sweep, prog, args, plan, mine, out, argv)
    except KeyboardInterrupt:  # outside the episode loop (which handles its own): nothing is half-written
        print(f"{prog}: interrupted; run the same command again to resume", file=sys.stderr)
        return 130


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _sweep(sweep: str, prog: str, args, plan: Plan, mine: list[Episode], out: Path, argv) -> int:
    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / "sweep.json"
    old = read_json(meta_path) or {}
    meta = {"plan": plan.to_json(), "shard": list(args.shard) if args.shard else None,
            "episodes": len(mine), "command": f"{prog} " + " ".join(sys.argv[1:] if argv is None else argv),
            "runs": []}
    # History of invocations of this sweep (and shard) in this folder; compared as JSON (tuples -> lists).
    if json.loads(json.dumps([meta["plan"], meta["shard"]])) == [old.get("plan"), old.get("shard")]:
        meta["runs"] = old.get("runs", [])
    todo = [ep for ep in mine if not is_finished(out, ep)]
    shard_txt = f", shard {args.shard[0]}/{args.shard[1]}: {len(mine)}" if args.shard else ""
    print(f"{SWEEP_TITLES[sweep].lower()}: {plan.describe()}{shard_txt}; {len(mine) - len(todo)} finished, "
          f"running {len(todo)} with {args.jobs} job{'s' if args.jobs != 1 else ''} into {out}/", flush=True)
    write_json(meta_path, meta)
    load0 = _load()
    res = execute(out, todo, args.jobs, plan.record, args.timeout, desc=sweep)
    res.skipped = len(mine) - len(todo)
    started = time.localtime(time.time() - res.wall_s)
    meta["runs"].append({"started": time.strftime("%Y-%m-%dT%H:%M:%S%z", started),
                         "ran": res.ran, "skipped": res.skipped, "failed": len(res.failed),
                         "interrupted": res.interrupted, "jobs": args.jobs, "wall_s": round(res.wall_s, 2),
                         "cpus": os.cpu_count(), "load_before": load0, "load_after": _load()})
    write_json(meta_path, meta)
    if res.interrupted:
        done = sum(is_finished(out, ep) for ep in mine)
        print(f"{prog}: interrupted: {done} of {len(mine)} episodes finished; run the same command again to "
              f"resume", file=sys.stderr)
        return 130
    rows, curves = gather(out, plan, mine)
    write_outputs(out, rows, curves, meta)
    rate = f" ({60 * res.ran / res.wall_s:.1f} episodes/min)" if res.ran and res.wall_s > 0 else ""
    print(f"ran {res.ran} episodes in {fmt_duration(res.wall_s)}{rate}; wrote {out}/table.parquet, "
          f"table.csv, report.md, figures/ ({len(rows)} rows)")
    if res.failed:
        print(f"{prog}: {len(res.failed)} episodes failed (see failed.txt in their folders); run the same "
              f"command again to retry them", file=sys.stderr)
        return 1
    return 0

