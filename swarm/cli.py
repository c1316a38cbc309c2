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
import errno
import math
import os
import stat
import sys
import tempfile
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

#: A maze file: a 64x64 maze in the 4-characters-per-cell format is about 33 KiB.
MAX_MAZE_BYTES = 1 << 20
#: A radio file (JSON, TOML or a CORE scenario XML; CORE's own example scenarios are a few KiB to ~100 KiB).
MAX_RADIO_BYTES = 8 << 20
#: A run configuration (config.json, a few KiB).
MAX_CONFIG_BYTES = 1 << 20
#: A credentials file (a password, a PEM key or certificate, the users list of a 4096-robot run ~200 KiB).
MAX_SECRET_BYTES = 1 << 20


# Kernel pseudo file systems: they hold no user files (a write there either fails or changes the kernel).
_PSEUDO_FS = {"/proc": "process information file system (procfs)", "/sys": "device file system (sysfs)"}


class PathError(ValueError):
    """A path a command cannot use; ``str(e)`` is one line, ``"PATH: what is wrong"``.

    Attributes:
        path: The path as given.
        reason: What is wrong with it, in words (one line).
    """

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(path, reason)
        self.path, self.reason = str(path), " ".join(str(reason).split())

    def __str__(self) -> str:
        return f"{self.path}: {self.reason}"


def _size(n: int) -> str:
    return f"{n >> 20} MiB" if n >= 1 << 20 and not n % (1 << 20) else f"{n} bytes"


def _kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def file_kind(mode: int) -> str:
    """What a file of this ``st_mode`` is, in words (``a file``, ``a directory``, ``a FIFO (named pipe)``,
    ``a character device`` ...), for errors about a path."""
    return _what(mode)


def _what(mode: int) -> str:
    return "a file" if stat.S_ISREG(mode) else _kind(mode)


def _stat(path: str) -> os.stat_result:
    try:
        return os.stat(path)
    except OSError as e:
        raise PathError(path, f"{_why(e)}") from None


def _why(e: OSError) -> str:
    return {errno.ENOENT: "no such file or directory", errno.ENOTDIR: "a part of the path is not a directory",
            errno.EACCES: "permission denied"}.get(e.errno, e.strerror or str(e)).lower()


def check_input_file(path: str | os.PathLike, max_bytes: int) -> str:
    """``path`` as a string, if it is a readable regular file of at most ``max_bytes`` bytes.

    Raises:
        PathError: Missing, a directory, a FIFO, a device or a socket, larger than the bound, or unreadable.
    """
    text = os.fspath(path)
    st = _stat(text)
    if not stat.S_ISREG(st.st_mode):
        raise PathError(text, f"{_kind(st.st_mode)}, not a regular file")
    if st.st_size > max_bytes:
        raise PathError(text, f"{st.st_size} bytes, larger than the {_size(max_bytes)} such a file may have")
    if not os.access(text, os.R_OK):
        raise PathError(text, "permission denied")
    return text


def read_bounded(path: str | os.PathLike, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` bytes, read safely.

    The file is checked before it is opened (so a FIFO is never opened for reading, which would block until a
    writer comes), opened non-blocking and checked again on the open descriptor (the path may have been
    swapped in between), and never more than ``max_bytes + 1`` bytes are read (a file that grows while read
    is refused, not read without end).

    Raises:
        PathError: As :func:`check_input_file`, or the read failed.
    """
    text = check_input_file(path, max_bytes)
    try:
        fd = os.open(text, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise PathError(text, f"{_why(e)}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise PathError(text, f"{_kind(st.st_mode)}, not a regular file")
        chunks, left = [], max_bytes + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as e:
        raise PathError(text, f"cannot read: {_why(e)}") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise PathError(text, f"larger than the {_size(max_bytes)} such a file may have")
    return data


def check_output_dir(path: str | os.PathLike) -> str:
    """``path`` as a string, if it is a folder this process can write in, or one it can create.

    Nothing is created: the deepest existing part of the path must be a folder that accepts a new file
    (probed with an anonymous temporary file, removed at once).

    Raises:
        PathError: An existing file, a path under a file, or a place that accepts no new file (read-only,
            /proc, /sys, no permission).
    """
    text = os.fspath(path)
    if not text:
        raise PathError("''", "an empty path is not a folder")
    probe = os.path.abspath(text)
    while True:
        try:
            st = os.stat(probe)
            break
        except FileNotFoundError:
            parent = os.path.dirname(probe)
            if parent == probe:
                raise PathError(text, "no part of this path exists") from None
            probe = parent
        except OSError as e:
            if e.errno == errno.ENOTDIR:  # a part of the path is a file
                probe = os.path.dirname(probe)
                continue
            raise PathError(text, f"{_why(e)}") from None
    if not stat.S_ISDIR(st.st_mode):
        if probe == os.path.abspath(text):
            raise PathError(text, f"exists and is {_what(st.st_mode)}, not a folder")
        raise PathError(text, f"lies under {probe}, which is {_what(st.st_mode)}, not a folder")
    real = os.path.realpath(probe)
    for pseudo in _PSEUDO_FS:
        if real == pseudo or real.startswith(pseudo + "/"):
            raise PathError(text, f"inside {pseudo}, the kernel's {_PSEUDO_FS[pseudo]}, "
                                  f"not a place for files")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as e:
        where = "" if probe == os.path.abspath(text) else f" (the deepest existing part of {text})"
        raise PathError(text, f"cannot write in {probe}{where}: {_why(e)}") from None
    return text


def check_input_dir(path: str | os.PathLike) -> str:
    """``path`` as a string, if it is an existing folder.

    Raises:
        PathError: Missing, or not a folder.
    """
    text = os.fspath(path)
    try:
        st = os.stat(text)
    except OSError:
        raise PathError(text, "not a directory (no such directory)") from None
    if not stat.S_ISDIR(st.st_mode):
        raise PathError(text, f"not a directory ({_what(st.st_mode)})")
    return text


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
