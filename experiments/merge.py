"""Join the outputs of a sharded sweep: ``python -m experiments.merge OUT_DIR SHARD_DIR...``.

Each SHARD_DIR is the ``--out`` of one ``--shard I/N`` run of the same sweep (same grid: mazes, strategies and
parameters, loss levels, ranges, seeds, team sizes and team, max ticks, horizon), with any engine, on any
machine; a shard's sweep.json from before team sizes were an axis (one ``robots`` number) reads as that one
size. The
merged table holds every shard's rows once, sorted by episode key, exactly as the unsharded sweep writes it;
OUT_DIR gets table.parquet, table.csv, curves.parquet, figures/, report.md and a sweep.json naming the shards
and their engines. Episode folders stay where they are. A grid that is not fully covered is merged anyway,
with a one-line warning and a note in the report.
"""

from __future__ import annotations

import sys
from pathlib import Path

from experiments.episodes import Plan, read_json, write_json
from experiments.sweep import normalised_plan, write_outputs
from experiments.tables import TIMING_COLUMNS, read_curves, read_table
from swarm.flag_types import Parser

PROG = "python -m experiments.merge"


def _same_sweep(a: dict, b: dict) -> list[str]:
    """The plan fields in which two shards differ (recording on or off does not change results)."""
    return [k for k in sorted(set(a) | set(b)) if k != "record" and a.get(k) != b.get(k)]


def merge(out: Path, shard_dirs: list[Path]) -> tuple[int, int]:
    """Merge; returns (rows, episodes of the grid). Raises ValueError with a one-line reason."""
    plan_json, rows, curves, shards, seen, engines, fresh = None, {}, [], [], set(), [], []
    have_curves = True
    for d in shard_dirs:
        table = d / "table.parquet"
        if not table.is_file():
            table = d / "table.csv"
        if not table.is_file():
            raise ValueError(f"{d}: no table.parquet or table.csv (is it a sweep's --out?)")
        meta = read_json(d / "sweep.json")
        if not meta or "plan" not in meta:
            raise ValueError(f"{d}: no sweep.json (is it a sweep's --out?)")
        plan_d = normalised_plan(meta["plan"])
        if plan_d is None:
            raise ValueError(f"{d}: sweep.json's plan is not one this version reads")
        if plan_json is None:
            plan_json = plan_d
        elif diff := _same_sweep(plan_json, plan_d):
            raise ValueError(f"{d} belongs to another sweep than {shard_dirs[0]} ({', '.join(diff)} differ)")
        which = "/".join(map(str, meta["shard"])) if meta.get("shard") else "all"
        engine = meta.get("engine", "runtime")
        engines.append(engine)
        if engine == "runtime":
            fresh.append(meta.get("fresh_processes"))
        shards.append({"dir": str(d), "shard": which, "engine": engine, "runs": meta.get("runs", [])})
        for r in read_table(table):
            prev = rows.get(r["episode"])
            if prev is None:
                rows[r["episode"]] = r
            elif any(prev[k] != r[k] for k in r if k not in TIMING_COLUMNS):
                raise ValueError(f"episode {r['episode']} differs between shards (not deterministic?)")
        c = read_curves(d / "curves.parquet")
        if c is None:
            have_curves = False
        else:
            curves += [x for x in c if x["episode"] not in seen]
            seen |= {x["episode"] for x in c}
    plan = Plan.from_json(plan_json)
    merged = [rows[k] for k in sorted(rows)]
    wanted = set(plan.keys())
    if extra := set(rows) - wanted:
        raise ValueError(f"{len(extra)} rows are not episodes of the sweep's grid (e.g. {sorted(extra)[0]})")
    meta = {"plan": plan_json, "shard": None, "episodes": len(wanted), "shards": shards,
            "engine": ", ".join(dict.fromkeys(engines)),
            # runtime shards: persistent swarms (False), fresh processes (True), "mixed", or not recorded
            "fresh_processes": (None if not fresh or None in fresh else fresh[0] if len(set(fresh)) == 1
                                else "mixed"),
            "command": f"{PROG} {out} " + " ".join(map(str, shard_dirs))}
    out.mkdir(parents=True, exist_ok=True)
    write_outputs(out, merged, curves if have_curves else None, meta)
    write_json(out / "sweep.json", meta)
    return len(merged), len(wanted)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__.strip().splitlines()[0])
    p.add_argument("out", help="where the merged table, figures and report go")
    p.add_argument("shards", nargs="+", help="the --out folders of the shards")
    args = p.parse_args(argv)
    try:
        n, total = merge(Path(args.out), [Path(s) for s in args.shards])
    except ValueError as e:
        p.error(" ".join(str(e).split()))
    print(f"merged {n} episodes from {len(args.shards)} shards into {args.out}/ (table.parquet, table.csv, "
          f"report.md, figures/)")
    if n < total:
        print(f"{PROG}: warning: {total - n} of the grid's {total} episodes are missing (shards not run or "
              f"not finished)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
