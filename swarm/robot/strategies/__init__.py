"""Strategy registry: versioned ids (``dfs-v1``) and short aliases (``dfs`` -> the latest version)."""

from __future__ import annotations

from swarm.robot.strategies.commrl import CommRL
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategies.frontier import Frontier
from swarm.robot.strategies.memory_greedy import MemoryGreedy
from swarm.robot.strategy import Idle, Strategy

REGISTRY: dict[str, type[Strategy]] = {cls.id: cls for cls in (CommRL, DFS, Frontier, Idle, MemoryGreedy)}


def register(cls: type[Strategy]) -> type[Strategy]:
    """Add a strategy class to the registry (usable as a decorator)."""
    REGISTRY[cls.id] = cls
    return cls


def aliases() -> dict[str, str]:
    """Short name -> newest versioned id, e.g. {"dfs": "dfs-v1"}."""
    out: dict[str, str] = {}
    for sid in sorted(REGISTRY, key=lambda s: (s.rsplit("-v", 1)[0], int(s.rsplit("-v", 1)[1]))):
        out[sid.rsplit("-v", 1)[0]] = sid
    return out


def resolve(name: str) -> str:
    """The versioned id for ``name`` (an id or an alias); KeyError with a one-line message if unknown."""
    if name in REGISTRY:
        return name
    al = aliases()
    if name in al:
        return al[name]
    raise KeyError(f"unknown strategy {name!r} (known: {', '.join(sorted(al))})")


def names() -> list[str]:
    """Every registered versioned id (for parametrised tests)."""
    return sorted(REGISTRY)
