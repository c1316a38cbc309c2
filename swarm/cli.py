"""The one command language every ``python -m`` entry point speaks: one-line errors, flag types, lists.

Conventions (README "Commands"; ``tests/test_cli.py`` enumerates the entry points and holds each to them):

* a bad flag or bad input is one line on stderr, ``python -m MODULE: error: ...``, and exit status 2
  (:class:`Parser`, :func:`fail_usage`); a run that fails is exit status 1;
* lists are comma- or space-separated, everywhere (:func:`add_list`): ``--losses 0.1,0.2`` = ``--losses 0.1
  0.2``; seeds are ``--seed S`` (one run) or ``--seeds 1-10`` / ``--seeds 1,2,3`` (sweeps: a list, ``A-B`` a
  range; a bare number is that one seed);
* timeouts say what they bound: ``--run-timeout`` (a whole run), ``--episode-timeout`` (one episode of a
  sweep), ``--join-timeout`` (waiting for the other processes), ``--tick-timeout`` (one lockstep tick),
  ``--idle-timeout`` (a robot waiting for its next tick);
* recording is ``--record/--no-record`` with one default per kind of command (:func:`add_record`): on for a
  single run, off for sweeps and benchmarks;
* every flag has help text.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import NoReturn

EXIT_USAGE = 2


class Parser(argparse.ArgumentParser):
    """argparse, but a bad flag is one line on stderr (no usage dump) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def fail_usage(prog: str, message: str) -> NoReturn:
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(EXIT_USAGE)


def probability(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (0.0 <= v <= 1.0) or math.isnan(v):
        raise argparse.ArgumentTypeError(f"{text} is outside [0, 1]")
    return v


def non_negative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v >= 0 or math.isinf(v):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 0")
    return v


def positive(text: str) -> float:
    v = non_negative(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be > 0")
    return v


def int_range(lo: int, hi: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is outside [{lo}, {hi}]")
        return v

    parse.__name__ = "integer"
    return parse


def seed_list(text: str) -> list[int]:
    """``S`` = that seed; ``A-B`` = seeds A..B; ``A,B,C`` = those (one token of ``--seeds``)."""
    out: list[int] = []
    for part in (t.strip() for t in text.split(",")):
        if not part:
            continue
        try:
            if "-" in part[1:]:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise argparse.ArgumentTypeError(f"{part!r}: a range A-B needs A <= B")
                if hi - lo >= 1_000_000:
                    raise argparse.ArgumentTypeError(f"{part!r}: more than a million seeds")
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r} is not a seed, A-B or A,B,C") from None
    if not out or any(not 0 <= s < 2**63 for s in out):
        raise argparse.ArgumentTypeError(f"{text!r} gives no valid seeds (each in [0, 2^63))")
    return out


def comma_list(kind):
    """An argparse type: one token of a comma-separated list of ``kind`` values (see :func:`add_list`)."""
    def parse(text: str) -> list:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError("empty list")
        return [kind(t) for t in items]

    parse.__name__ = f"list of {getattr(kind, '__name__', 'values')}"
    return parse


class _Flatten(argparse.Action):
    """Joins the lists of every token (``nargs="+"``) into one list, without duplicates, in order."""

    def __call__(self, parser, namespace, values, option_string=None):
        flat, seen = [], set()
        for chunk in values:
            for v in chunk:
                if v not in seen:
                    seen.add(v)
                    flat.append(v)
        setattr(namespace, self.dest, flat)


def add_list(p: argparse.ArgumentParser, flag: str, kind=str, *, default=None, help: str, metavar: str | None = None,
             parse=None) -> None:
    """A list flag: comma- or space-separated values (``--x a,b c``), deduplicated in order.

    ``parse`` turns one token into a list (default: :func:`comma_list` of ``kind``).
    """
    p.add_argument(flag, nargs="+", type=parse or comma_list(kind), action=_Flatten, default=default,
                   metavar=metavar, help=help)


def add_record(p: argparse.ArgumentParser, default: bool) -> None:
    """``--record/--no-record``: write each run's Rerun recording (``default`` per kind of command)."""
    p.add_argument("--record", action=argparse.BooleanOptionalAction, default=default,
                   help=f"write the Rerun recording (recording.rrd) (default: {'on' if default else 'off'})")
