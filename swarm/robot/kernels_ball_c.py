"""The C source of the layer-by-layer frontier searches' compiled kernels (swarm.robot.frontier_ball) and their ctypes signatures.

:mod:`swarm.robot.kernels` builds this source into one library with the learners' kernels (one build, one
cache entry, one ``dlopen`` per process) and calls :func:`declare` on the loaded library. The searches keep
their pure-Python reference beside every kernel; the tests compare both.
"""

from __future__ import annotations

import ctypes

#: C99, appended to the learners' source (so no ``#include`` it already has is needed again).
SOURCE = r"""
"""


def declare(lib: ctypes.CDLL) -> None:
    """Set the argument and result types of this source's functions on the loaded library."""
