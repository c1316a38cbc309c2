"""Named maze sets (paper, train, eval, 32x32) and the rule that makes the evaluation set: disjoint from the
paper's and the training mazes under the 8 symmetries and the 10-wall rule, connected, at least 300 layouts,
and reproducible from the shared contest folder."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from experiments import eval_mazes as build
from experiments.sweep import default_mazes
from world.maze import (
    PAPER_MAZES,
    Maze,
    MazeError,
    eval_mazes,
    load_maze,
    shipped_mazes,
    training_mazes,
)
from world.maze_split import (
    MIN_WALLS,
    canonical,
    connected,
    distances,
    select,
    symmetries,
    wall_distance,
    wall_picture,
)
from world.mazesets import SETS, expand, maze_set, set_of

SHARED = build.SOURCE


def from_picture(pic: np.ndarray, name: str) -> Maze:
    """A maze whose walls are the picture's (the inverse of wall_picture)."""
    h, w = (pic.shape[0] - 1) // 2, (pic.shape[1] - 1) // 2
    walls = np.zeros((h, w), dtype=np.uint8)
    for y in range(h):
        for x in range(w):
            walls[y, x] = (1 * pic[2 * y, 2 * x + 1] | 2 * pic[2 * y + 1, 2 * x + 2]
                           | 4 * pic[2 * y + 2, 2 * x + 1] | 8 * pic[2 * y + 1, 2 * x])
    return Maze(name, walls, f"<{name}>", name)


@pytest.fixture(scope="module")
def evals() -> list[Maze]:
    return [load_maze(n) for n in eval_mazes()]


@pytest.fixture(scope="module")
def excluded() -> list[Maze]:
    return [load_maze(n) for n in shipped_mazes() + training_mazes()]


def test_the_evaluation_set_has_at_least_300_connected_16x16_mazes(evals):
    assert len(evals) >= 300
    assert all((m.width, m.height) == (16, 16) for m in evals)
    assert all(connected(m) for m in evals)
    assert len({m.sha256 for m in evals}) == len(evals)


def test_no_evaluation_maze_is_within_10_walls_of_a_paper_or_training_maze_under_any_symmetry(evals, excluded):
    assert len(excluded) == 18 + len(training_mazes())  # the 17, maze2 and the training mazes
    d = distances(evals, excluded)
    assert d.min() > MIN_WALLS
    # the vectorised distances agree with the plain one on a sample
    for i, j in [(0, 0), (5, 3), (len(evals) - 1, len(excluded) - 1)]:
        assert d[i, j] == wall_distance(evals[i], excluded[j])


def test_evaluation_mazes_are_distinct_layouts_more_than_10_walls_apart(evals):
    d = distances(evals, evals)
    np.fill_diagonal(d, 10**6)
    assert d.min() > MIN_WALLS
    assert len({canonical(m) for m in evals}) == len(evals)


def test_the_symmetries_and_the_distance():
    m = load_maze("2013japan")
    pics = symmetries(wall_picture(m))
    assert len({p.tobytes() for p in pics}) == 8  # a contest maze has no symmetry of its own
    for k, p in enumerate(pics):
        image = from_picture(p, f"image{k}")
        assert wall_distance(image, m) == 0 and canonical(image) == canonical(m)
    # three interior walls toggled, then rotated: three walls away
    pic = wall_picture(m).copy()
    for y, x in [(1, 2), (3, 4), (6, 5)]:
        pic[y, x] = not pic[y, x]
    near = from_picture(np.rot90(pic), "near")
    assert wall_distance(near, m) == 3
    assert wall_distance(load_maze("2014apec"), m) > 100


def test_select_drops_copies_near_copies_disconnected_and_wrong_sized_mazes():
    paper = load_maze("2013japan")
    pic = wall_picture(paper).copy()
    pic[1, 2] = not pic[1, 2]
    near = from_picture(np.fliplr(pic), "near")
    closed = wall_picture(load_maze("2014apec")).copy()
    closed[1, 2] = closed[2, 1] = True  # wall in the north-west corner cell
    cands = [("a-copy", from_picture(np.rot90(wall_picture(paper), 2), "a-copy")), ("b-near", near),
             ("c-closed", from_picture(closed, "c-closed")), ("d-big", load_maze("japan2013hef")),
             ("e-ok", load_maze("2014apec")), ("f-reissue", from_picture(np.rot90(wall_picture(load_maze("2014apec"))),
                                                                          "f"))]
    sel = select(cands, [("2013japan", paper)])
    assert sel.kept == ("e-ok",)
    why = dict(sel.dropped)
    assert why["a-copy"] == "0 walls from excluded maze 2013japan"
    assert why["b-near"] == "1 walls from excluded maze 2013japan"
    assert "not reachable" in why["c-closed"] and "not 16x16" in why["d-big"]
    assert why["f-reissue"] == "0 walls from e-ok, kept before it"
    assert select(cands[::-1], [("2013japan", paper)]) == sel  # the input's order does not matter
    with pytest.raises(ValueError, match="unique"):
        select(cands + cands[:1], [])


@pytest.mark.skipif(not SHARED.is_dir(), reason="needs the shared contest mazes (../shared)")
def test_the_shipped_set_is_the_rule_applied_to_the_contest_folder(tmp_path):
    sel, unreadable = build.split(SHARED)
    assert list(sel.kept) == [n.removeprefix("eval/") for n in eval_mazes()]
    assert build.differences(sel, SHARED, build.OUT) == []
    # deterministic: the same selection from the files in any order, and the same README
    files = sorted(SHARED.glob("*.txt"))
    random.Random(7).shuffle(files)
    from world.maze import read_maze
    again = select([(p.stem, read_maze(p)) for p in files], build.excluded())
    assert again == sel
    assert (build.OUT / "README.md").read_text() == build.readme(sel, unreadable, SHARED)
    assert build.main(["--source", str(SHARED)]) == 0


def test_named_sets_expand_everywhere_mazes_are_taken():
    assert maze_set("paper") == list(PAPER_MAZES)
    assert maze_set("train") == training_mazes() and maze_set("eval") == eval_mazes()
    assert len(maze_set("32x32")) == 4 and set(SETS) == {"paper", "train", "eval", "32x32"}
    assert expand(["2013japan", "paper"]) == ["2013japan"] + [m for m in PAPER_MAZES if m != "2013japan"]
    assert default_mazes(("eval",)) == eval_mazes()
    assert set_of("eval/" + eval_mazes()[0].split("/", 1)[1]) == "eval" and set_of("2013japan") == "paper"
    with pytest.raises(ValueError, match="unknown maze set"):
        maze_set("nope")
    assert not set(eval_mazes()) & set(training_mazes())
    assert not {n.split("/", 1)[1] for n in eval_mazes()} & set(shipped_mazes())


def test_evaluation_mazes_load_by_name_and_names_cannot_escape():
    name = eval_mazes()[0]
    m = load_maze(name)
    assert m.name == name and m.source == f"package:world/mazes/{name}.txt"
    with pytest.raises(MazeError, match="unknown maze"):
        load_maze("eval/../2013japan")
    assert Path(build.OUT / f"{name.split('/', 1)[1]}.txt").is_file()


def test_the_report_takes_maze_names_or_sets(tmp_path, capsys):
    from experiments.report import main
    from experiments.tables import write_csv
    from tests.test_report import coverage_table

    table = tmp_path / "table.csv"
    write_csv(table, coverage_table())
    assert main(["--table", str(table), "--mazes", "m1,m2", "--out", str(tmp_path / "two")]) == 0
    text = (tmp_path / "two" / "report.md").read_text()
    assert "2 mazes x 4 strategies" in text and "Incomplete" not in text
    with pytest.raises(SystemExit) as e:
        main(["--table", str(table), "--mazes", "eval", "--out", str(tmp_path / "none")])
    assert e.value.code == 2 and "no episode" in capsys.readouterr().err
