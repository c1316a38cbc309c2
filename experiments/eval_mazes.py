"""Build the evaluation maze set (``--mazes eval``) from the classic contest mazes: world/mazes/eval/.

    python -m experiments.eval_mazes                  # check world/mazes/eval/ against the rule
    python -m experiments.eval_mazes --write          # (re)write it from ../shared/mazes/mazefiles/classic

The rule is :func:`world.maze_split.select`: every 16x16 classic file (micromouseonline/mazefiles @ a71f846,
``classic/``) whose four corners and goal are reachable, more than 10 wall segments (under the 8 symmetries of
the square) from every shipped paper maze, ``maze2`` and training maze, and from every file kept before it in
name order. The kept files are copied byte for byte, with a README that gives the rule, each dropped file's
reason and every kept file's SHA-256. The result is shipped in the package, so an install needs no
../shared.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from swarm.flag_types import Parser
from world.maze import MazeError, load_maze, read_maze, shipped_mazes, training_mazes
from world.maze_split import MIN_WALLS, Selection, select

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "mazes" / "mazefiles" / "classic"
OUT = Path(__file__).resolve().parents[1] / "world" / "mazes" / "eval"
PROVENANCE = "micromouseonline/mazefiles @ a71f846, `classic/*.txt`"


def excluded() -> list[tuple[str, object]]:
    """The mazes the evaluation set must not overlap: every shipped 16x16 maze (the paper's 17 and maze2) and
    the training mazes."""
    return [(n, load_maze(n)) for n in shipped_mazes() + training_mazes()]


def split(source: Path) -> tuple[Selection, list[tuple[str, str]]]:
    """The rule applied to ``source``'s ``*.txt``; files that do not parse are dropped with their error."""
    cands, unreadable = [], []
    for p in sorted(Path(source).glob("*.txt")):
        try:
            cands.append((p.stem, read_maze(p)))
        except MazeError as e:
            unreadable.append((p.stem, str(e)))
    return select(cands, excluded()), unreadable


def readme(sel: Selection, unreadable: list[tuple[str, str]], source: Path) -> str:
    files = sorted(source.glob("*.txt"))
    kept = set(sel.kept)
    lines = [
        "# Evaluation mazes", "",
        f"{len(sel.kept)} classic 16x16 micromouse contest mazes for evaluation (`--mazes eval`), none of them a "
        "paper maze or a training maze. Load one with `world.maze.load_maze(\"eval/NAME\")`; list them with "
        "`world.maze.eval_mazes()`; rebuild and check with `python -m experiments.eval_mazes` "
        "(`--write` to rewrite).", "",
        "## Provenance", "",
        f"- Copied byte for byte from **{PROVENANCE}** (the project's shared data set, "
        "`shared/mazes/mazefiles/classic/`), in that collection's text format. The layouts are contest facts.",
        f"- Chosen by `world.maze_split.select` from the {len(files)} classic files, in name order: keep a file "
        "when it is 16x16, its four corners and the 2x2 goal are reachable from the start corner, and it "
        f"differs in more than {MIN_WALLS} wall segments (minimum over the 8 rotations and reflections of the "
        f"square) from each of the {len(shipped_mazes())} shipped mazes (the paper's 17 and maze2), each of "
        f"the {len(training_mazes())} training mazes, and each file kept before it.",
        "", "## Dropped", "",
    ]
    lines += [f"- `{n}`: {why}" for n, why in unreadable + list(sel.dropped)]
    lines += ["", "## SHA-256 of the files", "", "```"]
    lines += [f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}" for p in files if p.stem in kept]
    return "\n".join(lines + ["```", ""])


def write(sel: Selection, unreadable, source: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.txt"):
        if old.stem not in sel.kept:
            old.unlink()
    for name in sel.kept:
        (out / f"{name}.txt").write_bytes((source / f"{name}.txt").read_bytes())
    (out / "README.md").write_text(readme(sel, unreadable, source))


def differences(sel: Selection, source: Path, out: Path) -> list[str]:
    """How ``out`` differs from the rule's result (empty: it is the rule's result, byte for byte)."""
    have = {p.stem for p in out.glob("*.txt")}
    diff = [f"missing {n}" for n in sel.kept if n not in have]
    diff += [f"not in the rule's result: {n}" for n in sorted(have - set(sel.kept))]
    diff += [f"{n}.txt differs from the source" for n in sel.kept if n in have
             and (out / f"{n}.txt").read_bytes() != (source / f"{n}.txt").read_bytes()]
    return diff


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m experiments.eval_mazes", description=__doc__.strip().splitlines()[0])
    p.add_argument("--source", type=Path, default=SOURCE, help=f"the classic mazes (default {SOURCE})")
    p.add_argument("--out", type=Path, default=OUT, help=f"the evaluation set's folder (default {OUT})")
    p.add_argument("--write", action="store_true", help="rewrite --out from the rule (default: only check)")
    a = p.parse_args(argv)
    if not a.source.is_dir():
        p.error(f"--source: {a.source} is not a folder")
    sel, unreadable = split(a.source)
    if a.write:
        write(sel, unreadable, a.source, a.out)
        print(f"wrote {len(sel.kept)} mazes and README.md to {a.out} ({len(sel.dropped) + len(unreadable)} "
              "dropped)")
        return 0
    diff = differences(sel, a.source, a.out)
    for d in diff:
        print(d)
    print(f"{a.out}: {'differs from' if diff else 'is'} the rule's result ({len(sel.kept)} mazes)")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
