"""Team files (TOML or JSON) and ``--starts``: bounded reading, parsing, a team's id and digest.

The only module of :mod:`swarm.team` that touches the file system (:func:`read_team_file` reads one file)."""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from pathlib import Path
from typing import Any

from swarm.paths import PathError, read_bounded
from swarm.team.model import MAX_ROBOTS, Team, TeamError

#: Largest team file: room for the largest team of MAX_ROBOTS robots with every key set.
MAX_TEAM_BYTES = 1 << 20


def read_team(path: str | Path) -> Team:
    """Read a team file (TOML or JSON, see the module docstring); values checked, starts not yet (that needs
    the maze: :func:`validate_team`).

    Raises:
        TeamError: Unreadable, not a regular file, larger than :data:`MAX_TEAM_BYTES`, not TOML/JSON, or bad.
    """
    return read_team_file(path)[0]


def read_team_file(path: str | Path) -> tuple[Team, str]:
    """:func:`read_team`, plus the hex SHA-256 of the bytes it read (the file's content hash, which
    :func:`team_id` names; one read, so the hash is of exactly the team returned).

    Raises:
        TeamError: As :func:`read_team`.
    """
    source = str(path)
    data = _read_regular_file(source)
    return _parse_team(data, source), hashlib.sha256(data).hexdigest()


def team_id(name: str, sha256: str) -> str:
    """A team's id, ``"{name}-{sha256[:12]}"`` like a maze's (``world.maze.Maze.maze_id``): ``name`` is the
    file's stem (characters other than letters, digits, ``.``, ``_`` and ``-`` become ``_``, so the id is a
    folder name), so an edited file is another team."""
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", name) or "team"
    return f"{stem}-{sha256[:12]}"


def team_digest(team: Team) -> str:
    """Hex SHA-256 of a team's canonical JSON (:meth:`Team.to_json`, keys sorted): the content hash of a team
    built in code rather than read from a file."""
    text = json.dumps(team.to_json(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _parse_team(data: bytes, source: str) -> Team:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise TeamError(source, None, f"not UTF-8 text: byte {e.start} is 0x{data[e.start]:02x}") from None
    suffix = Path(source).suffix.lower()
    if suffix == ".toml":
        parsed = _parse_toml(text, source)
    elif suffix == ".json":
        parsed = _parse_json(text, source)
    else:
        try:
            parsed = _parse_json(text, source)
        except TeamError:
            parsed = _parse_toml(text, source)
    return Team.from_json(parsed, source)


def _read_regular_file(source: str) -> bytes:
    """The team file's bytes through the project's bounded reader (swarm.paths.read_bounded: a regular file,
    checked before and after it is opened, never more than its bound read), its complaint as a TeamError."""
    try:
        return read_bounded(source, MAX_TEAM_BYTES)
    except PathError as e:
        raise TeamError(source, None, f"cannot read team file: {e.reason}") from None


def _parse_toml(text: str, source: str) -> Any:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise TeamError(source, None, f"not TOML: {e}") from None


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def _parse_json(text: str, source: str) -> Any:
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates)
    except (ValueError, RecursionError) as e:  # JSONDecodeError is a ValueError; so are huge integers
        raise TeamError(source, None, f"not JSON: {e}") from None


def parse_starts(text: str, source: str = "--starts") -> tuple[tuple[int, int], ...]:
    """Start cells from ``"x,y;x,y;..."`` (spaces allowed), robot i's at position i.

    Raises:
        TeamError: An item that is not two integers >= 0, no items, more than :data:`MAX_ROBOTS`.
    """
    items = text.split(";")
    if not text.strip():
        raise TeamError(source, None, "no start cells: give x,y;x,y;... one per robot")
    if len(items) > MAX_ROBOTS:
        raise TeamError(source, None, f"{len(items)} start cells, at most {MAX_ROBOTS}")
    out = []
    for i, item in enumerate(items):
        parts = item.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            x, y = (int(p.strip()) for p in parts)
            if x < 0 or y < 0:
                raise ValueError
        except ValueError:
            reason = f"{item.strip()!r} is not x,y (two integers >= 0)"
            raise TeamError(source, f"starts[{i}]", reason) from None
        out.append((x, y))
    return tuple(out)
