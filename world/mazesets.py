"""Named maze sets, usable wherever a command takes ``--mazes``: ``paper``, ``train``, ``eval``, ``32x32``.

* ``paper``: the 17 mazes of the paper's experiments (world.maze.PAPER_MAZES, shipped in world/mazes/);
* ``train``: the shipped training mazes (world/mazes/train/, for tuning and training only);
* ``eval``: the shipped evaluation mazes (world/mazes/eval/, at least 300 contest layouts that are neither
  paper nor training mazes under the 8 symmetries of the square nor within 10 walls of one: world.maze_split);
  the set whose results generalise beyond the paper's mazes;
* ``32x32``: the 4 shipped 32x32 mazes (world.maze.MAZES_32X32).

A ``--mazes`` token that is a set's name stands for the set's mazes; any other token is a maze name or a file
(a file called ``paper`` is ``./paper``).
"""

from __future__ import annotations

from collections.abc import Iterable

from world.maze import MAZES_32X32, PAPER_MAZES, eval_mazes, training_mazes

SETS = ("paper", "train", "eval", "32x32")
SET_TEXT = {"paper": "the 17 paper mazes (16x16)", "train": "the training mazes (16x16, tuning only)",
            "eval": "the evaluation mazes (16x16 contest mazes, neither paper nor training mazes)",
            "32x32": "the 4 shipped 32x32 mazes"}


def maze_set(name: str) -> list[str]:
    """The maze names of the set ``name`` (ValueError for an unknown set)."""
    if name == "paper":
        return list(PAPER_MAZES)
    if name == "train":
        return training_mazes()
    if name == "eval":
        return eval_mazes()
    if name == "32x32":
        return list(MAZES_32X32)
    raise ValueError(f"unknown maze set {name!r} (expected one of {', '.join(SETS)})")


def expand(tokens: Iterable[str]) -> list[str]:
    """``--mazes`` tokens with every set name replaced by its mazes, duplicates dropped in order."""
    out: list[str] = []
    for t in tokens:
        out += maze_set(t) if t in SETS else [t]
    return list(dict.fromkeys(out))


def set_of(name: str) -> str | None:
    """The set a shipped maze name belongs to (``paper``, ``train``, ``eval``, ``32x32``), or None."""
    if name in PAPER_MAZES:
        return "paper"
    for prefix in ("train", "eval"):
        if name.startswith(prefix + "/"):
            return prefix
    return "32x32" if name in MAZES_32X32 else None
