"""Plug-in strategies with bugs, loaded by spec (``tests/faulty_strategies.py:Class``) by the simulator and
the robot processes: each is DFS until its fault, which comes at tick ``AT`` (or at once)."""

from __future__ import annotations

import time

from swarm.robot.strategies.dfs import DFS

AT = 3  # the tick of the fault: after tick 0's exchange, so the runtime's processes are all up and playing


class ReceiveRaises(DFS):
    """Its ``receive`` raises on every message (a bug, not a malformed message)."""

    id = "faulty-receive-v1"

    def receive(self, src, msg):
        raise RuntimeError("receive is broken")


class DecideRaises(DFS):
    id = "faulty-decide-v1"

    def decide(self, t, x, y):
        if t >= AT:
            raise ZeroDivisionError("decide divided by zero")
        return super().decide(t, x, y)


def _returning(move, label):
    class Bad(DFS):
        id = f"faulty-move-{label}-v1"

        def decide(self, t, x, y):
            m, out = super().decide(t, x, y)
            return (move, out) if t >= AT else (m, out)

    Bad.__name__ = Bad.__qualname__ = f"Move{label.capitalize()}"
    return Bad


Move99 = _returning(99, "99")
MoveMinus1 = _returning(-1, "minus1")
MoveN = _returning("N", "letter")
MoveFloat = _returning(2.5, "float")


class Unserialisable(DFS):
    id = "faulty-message-v1"

    def decide(self, t, x, y):
        m, out = super().decide(t, x, y)
        return (m, [(-1, object())]) if t >= AT else (m, out)


class DecideExits(DFS):
    """``decide`` raises SystemExit(0): it must not end a robot's process or the simulator as a success."""

    id = "faulty-exit-v1"

    def decide(self, t, x, y):
        if t >= AT:
            raise SystemExit(0)
        return super().decide(t, x, y)


class InitRaises(DFS):
    id = "faulty-init-v1"

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        raise RuntimeError("cannot start")


class DecideSleeps(DFS):
    """``decide`` sleeps far past the run's tick timeout (bounded, so a test that goes wrong still ends)."""

    id = "faulty-sleep-v1"

    def decide(self, t, x, y):
        if t >= AT and self.robot_id == 1:
            time.sleep(120)
        return super().decide(t, x, y)
