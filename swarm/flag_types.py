"""The one command language every ``python -m`` entry point speaks: one-line errors, flag types, lists.

Conventions (``tests/test_cli.py`` and ``tests/test_commands.py`` enumerates the entry points and holds each to them):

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

from swarm.grid import MAX_ROBOTS
from swarm.paths import PathError, check_input_dir, check_input_file, check_output_dir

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


def float_range(lo: float, hi: float, unit: str = ""):
    """An argparse type: a number in [lo, hi] (``unit`` names it in the error)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not lo <= v <= hi:  # also refuses nan
            where = f"[{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")
            raise argparse.ArgumentTypeError(f"{text} is outside {where}")
        return v

    parse.__name__ = "number"
    return parse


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


#: The flag type of every ``--robots``: a team size 1..swarm.grid.MAX_ROBOTS, the bound team files and message
#: decoders use too.
team_size = int_range(1, MAX_ROBOTS)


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


# -- paths: every file or folder a command is given is checked before anything starts ------------------------
#
# The readers and flag types below are shared by every entry point (and meant for the sweep, report,
# conformance and training commands too). They turn each way a path can be wrong into one line,
# ``PATH: what is wrong``:
#
# * an input file (``--maze FILE``, ``--radio FILE``, ``--config FILE``, any file a command reads) must exist,
#   be a regular file (a folder, a FIFO, a device such as /dev/zero or a socket is refused *before* it is
#   opened, so nothing blocks and nothing reads without end), be readable, and be no larger than the bound of
#   its kind (``MAX_*_BYTES`` below; each reader states its own);
# * an output folder (``--out DIR``) must be a folder or not exist yet, must not lie under a file, and the
#   deepest part of it that exists must accept a new file (probed with a temporary file that vanishes at once:
#   this catches read-only folders and file systems and the kernel's /proc and /sys, whatever the user's
#   rights); nothing is created by the check;
# * an input folder (``--auth DIR``) must exist and be a folder.
#
# Use the argparse types (:func:`input_file`, :func:`output_dir`, :func:`input_dir`) on flags, and the
# functions (:func:`check_input_file`, :func:`check_output_dir`, :func:`check_input_dir`,
# :func:`read_bounded`) where a path arrives another way (a RunSpec, a programmatic call). All raise
# :class:`PathError`, a ValueError whose ``str`` is the one line.


def _flag_type(check, name: str):
    """An argparse type from a check: its PathError becomes argparse's one-line error."""
    def parse(text: str) -> str:
        try:
            return check(text)
        except PathError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    parse.__name__ = name
    return parse


def input_file(max_bytes: int):
    """argparse type: a readable regular file of at most ``max_bytes`` bytes (:func:`check_input_file`)."""
    return _flag_type(lambda text: check_input_file(text, max_bytes), "file")


#: argparse type: a folder to write in, existing or to be made (:func:`check_output_dir`).
output_dir = _flag_type(check_output_dir, "folder")
#: argparse type: an existing folder (:func:`check_input_dir`).
input_dir = _flag_type(check_input_dir, "folder")
