"""Reading a plans.json (experiments.reference) for the reports' optimality gap: the I/O edge of
experiments.optimum.gap, every check here so that a report never divides by a malformed plan."""

from __future__ import annotations

import argparse
import json
from typing import Any

from swarm.paths import PathError, read_bounded

MAX_BYTES = 64 << 20


class PlansError(ValueError):
    """A plans.json a report cannot use; ``str(e)`` is one line, ``"PATH: what is wrong"``."""


def read_plans(path: str) -> dict[str, dict[str, Any]]:
    """Maze name -> plan entry, each with integer ``ticks`` >= 1 and ``lower_bound`` in 0..ticks (a bound above
    an achieved plan would be a wrong bound), and ``robots`` (if present) an integer >= 1.

    Raises:
        PlansError: unreadable, not JSON, or not of that form (one line).
    """
    try:
        doc = json.loads(read_bounded(path, MAX_BYTES))
    except PathError as e:
        raise PlansError(str(e)) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PlansError(f"{path}: not JSON ({' '.join(str(e).split())})") from None
    if not isinstance(doc, dict) or not doc:
        raise PlansError(f"{path}: not a plans.json (an object of maze name -> plan)")
    for name, entry in doc.items():
        where = f"{path}: maze {name!r}"
        if not isinstance(entry, dict):
            raise PlansError(f"{where}: a plan must be an object")
        ticks, bound = entry.get("ticks"), entry.get("lower_bound")
        if type(ticks) is not int or ticks < 1:
            raise PlansError(f"{where}: ticks must be an integer >= 1")
        if type(bound) is not int or not 0 <= bound <= ticks:
            raise PlansError(f"{where}: lower_bound must be an integer from 0 to ticks ({ticks})")
        robots = entry.get("robots")
        if robots is not None and (type(robots) is not int or robots < 1):
            raise PlansError(f"{where}: robots must be an integer >= 1")
    return doc


def plans_file(text: str) -> dict[str, dict[str, Any]]:
    """argparse type of a ``--plans FILE`` flag: the checked plans (a bad file is the flag's one-line error)."""
    try:
        return read_plans(text)
    except PlansError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_plans_flag(p: argparse.ArgumentParser) -> None:
    """The reports' ``--plans FILE`` option (default: no gap columns)."""
    p.add_argument("--plans", type=plans_file, default=None, metavar="FILE",
                   help="plans.json of python -m experiments.reference: add each strategy's optimality gap "
                        "(ticks to 99%% over the plan's and over the lower bound)")
