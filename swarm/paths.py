"""Input files and output folders, checked before use: bounded reading of regular files (no FIFO, no device,
no file larger than its bound) and output folders that can be written. Pure standard library: every layer
may use it (team files, policies, mazes, configurations, radio files, secrets)."""

from __future__ import annotations

import errno
import os
import stat
import tempfile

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
