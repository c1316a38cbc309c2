"""The C source of the wire kernels and their ctypes types (appended to swarm.robot.kernels' one library).

Empty for now: the module exists so that its kernels have their own file (one owner, no merge conflicts in
kernels.py)."""

from __future__ import annotations

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again).
SOURCE = ""


def declare(lib) -> None:
    """The ctypes signatures of this module's kernels on the loaded library."""
