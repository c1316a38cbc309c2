"""Paired differences of ticks to 99% between one strategy and others, from strategy_table folders.

For each folder (``python -m experiments.strategy_table --out DIR``: its ``table.csv``) and each other
strategy: the mean over episodes of ``min(T_a, H) - min(T_b, H)`` on the same maze, seed and loss (T: ticks to
99%, H: the horizon; an episode that never reached 99% counts as H, so this is the difference of restricted
mean times to the horizon, never an average of capped times as times), its 95% cluster-bootstrap interval over
mazes, the count of episodes each side never reached 99%, and the Wilcoxon p over per-maze mean differences,
Holm-adjusted over every comparison printed.

Usage::

    python -m experiments.paired_t99 --strategy marl-v1 --against nearest-v1,frontier-v1 --tables runs/a,runs/b
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from experiments.stats import holm, paired
from swarm.flag_types import Parser, add_list


def rows(folder: Path) -> list[dict]:
    with open(folder / "table.csv", newline="") as f:
        return list(csv.DictReader(f))


def compare(table: list[dict], a: str, b: str) -> dict:
    """The paired comparison of strategy ids ``a`` and ``b`` in one table (see the module docstring)."""
    def t99(r: dict) -> float:
        return float(r["ticks_to_99"]) if r["ticks_to_99"] not in ("", "None") else float(r["max_ticks"])

    by = {}
    for r in table:
        by[(r["strategy_id"], r["maze_id"], r["seed"], r["loss"])] = r
    keys = sorted({k[1:] for k in by if k[0] == a} & {k[1:] for k in by if k[0] == b})
    ra, rb = [by[(a, *k)] for k in keys], [by[(b, *k)] for k in keys]
    p = paired([t99(r) for r in ra], [t99(r) for r in rb], [k[0] for k in keys], method="cluster")
    never = lambda rs: sum(r["ticks_to_99"] in ("", "None") for r in rs)  # noqa: E731
    return {"a": a, "b": b, "episodes": len(keys), "mazes": len({k[0] for k in keys}), "diff": p.diff,
            "p": p.p, "never_a": never(ra), "never_b": never(rb)}


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.paired_t99", description=__doc__.splitlines()[0])
    p.add_argument("--strategy", required=True, help="strategy id whose differences are printed (a - b)")
    add_list(p, "--against", help="strategy ids to compare with (required)")
    add_list(p, "--tables", help="strategy_table output folders (required)")
    a = p.parse_args(argv)
    if not a.against or not a.tables:
        p.error("give --against and --tables")
    out = []
    for folder in map(Path, a.tables):
        try:
            table = rows(folder)
        except (OSError, KeyError, csv.Error) as e:
            p.error(f"{folder}: cannot read table.csv: {e}")
        for b in a.against:
            out.append((folder, compare(table, a.strategy, b)))
    adj = holm([c["p"] for _, c in out])
    print("| table | a - b | episodes (mazes) | mean t99 difference [95% CI] | a / b not 99% | Holm p |")
    print("|---|---|---|---|---|---|")
    for (folder, c), q in zip(out, adj):
        print(f"| {folder.name} | {c['a']} - {c['b']} | {c['episodes']} ({c['mazes']}) | {c['diff'].fmt(1)} "
              f"| {c['never_a']} / {c['never_b']} | {q:.2g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
