"""Shared intent: a robot announces the cell its planner is heading for; teammates treat it as claimed (pure).

Every built-in that plans declares ``share_intent`` (:func:`share_intent_param`). With it on, the robot's
broadcast carries its **target**: the unexplored cell its planner is heading for (each strategy's module says
which cell that is), and a receiver **prefers unclaimed targets**, by one rule for all:

* **claimed**: a cell announced as a target by a teammate of **lower id** heard within :data:`CLAIM_TICKS`
  ticks, that is still unexplored on the receiver's map (:func:`claimed`). Claims bind in the order of the
  ids, as a sequential assignment in that order would: robot 0 plans as without them, robot 1 around robot
  0's target, and so on. (With claims binding both ways, robots that re-plan every tick, memory-greedy and
  commrl, swap targets back and forth for ever: each sees the others' last targets and moves off them; seen
  on 2013japan with three cells left. An order cannot cycle.);
* **choosing**: of the cells a planner would choose among, the unclaimed ones, unless every one is claimed,
  then all of them (:func:`prefer_unclaimed`, :func:`prefer_unclaimed_mask`); the planner's own order (nearest,
  first in its neighbour order, rank, ...) then decides among what is left;
* **keeping**: a target a robot already holds is given up when it is claimed (:func:`yields_to`), so of two
  robots that chose one cell in the same tick exactly one, the higher id, gives way.

The wire form is frontier-v1's message, ``[x, y, walls, target x, target y, cost]`` (``-1, -1, -1``: no target;
without ``share_walls`` ``[x, y, target x, target y, cost]``), ``cost`` the path cost to the target in ticks:
7 bytes of msgpack on 16x16 mazes while costs stay below 128 (3 more than ``[x, y, walls]``). It decodes in
one vectorised step (:func:`merge_packed`). commrl's binary record carries the target as two more uint16
(swarm.robot.strategies.commrl).

:class:`IntentMixin` gives a strategy that otherwise sends ``[x, y(, walls)]`` marks the receive side, the
message and ``comm_intent`` (``comm=event`` sends when the announced target changes). With ``share_intent`` off
it sends and accepts exactly the marks it did before, so every id keeps its trajectories and bytes.
"""

from __future__ import annotations

from collections.abc import Mapping
from itertools import repeat
from typing import Any

import numpy as np

from swarm.robot import batch_merge
from swarm.robot.search import bfs_flat, flat_map
from swarm.robot.strategy import Outgoing, Param, Strategy, int_lists

#: A teammate's announced target claims its cell for this many ticks after it was heard: one tick of radio
#: latency plus two lost re-broadcasts (auction-v1's ``bid_ticks``).
CLAIM_TICKS = 3
#: No target: the three numbers a message carries in its place.
NO_TARGET = (-1, -1, -1)


def share_intent_param(default: bool) -> Param:
    """The ``share_intent`` switch, recorded only when it differs from ``default`` (so adding it to a strategy
    changes no record of a run that leaves it alone)."""
    return Param(bool, default, "the broadcast carries the cell its planner is heading for; receivers prefer "
                                "targets no teammate announced (docs/strategies.md, 'Equal information')",
                 omit_default=True)


def target_message(cell: list[int], target: tuple[int, int] | None, cost: int) -> list[int]:
    """``cell`` (``[x, y(, walls)]``) followed by the target and its cost in ticks (``-1, -1, -1``: none)."""
    if target is None or cost < 0:
        return [*cell, *NO_TARGET]
    return [*cell, int(target[0]), int(target[1]), int(cost)]


def target_of(out: Outgoing) -> tuple[int, int] | None:
    """The target a tick's ``[x, y, (walls,) tx, ty, cost]`` broadcast announces (None: none)."""
    for _, msg in out:
        if type(msg) is list and len(msg) in (5, 6):
            return None if (msg[-3], msg[-2]) == (-1, -1) else (msg[-3], msg[-2])
    return None


def read(m, msg: Any) -> tuple[int, int, int | None, int, int, int]:
    """A teammate's ``[x, y, (walls,) tx, ty, cost]``, checked against the map ``m`` (walls None: not sent).

    Raises:
        ValueError: Not that message.
    """
    if not isinstance(msg, list) or len(msg) not in (5, 6) or not all(type(v) is int for v in msg):
        raise ValueError("intent message must be a list of 5 or 6 ints")
    if len(msg) == 6:
        x, y, walls, tx, ty, cost = msg
        if not 0 <= walls <= 15:
            raise ValueError("bad walls")
    else:
        (x, y, tx, ty, cost), walls = msg, None
    if not m.inside(x, y):
        raise ValueError("bad cell")
    if (tx, ty) != (-1, -1) and (not m.inside(tx, ty) or cost < 0):
        raise ValueError("bad target")
    return x, y, walls, tx, ty, cost


def receive(s: Strategy, targets: dict, src: int, msg: Any) -> None:
    """Merge one ``[x, y, (walls,) tx, ty, cost]``: the mark, and the target into ``targets`` (robot ->
    (tx, ty, cost, tick heard); a message without a target removes the sender's)."""
    x, y, walls, tx, ty, cost = read(s.map, msg)
    s.merge_cell(src, x, y, walls)
    if (tx, ty) != (-1, -1):
        targets[src] = (tx, ty, cost, s.t)
    else:
        targets.pop(src, None)


def merge_marks_packed(s: Strategy, msgs: list[tuple[int, bytes]]) -> bool:
    """The tick's ``[x, y(, walls)]`` marks in one vectorised step (what Strategy.receive_packed does for a
    strategy that keeps the default receive), or nothing and False."""
    return s.receive_marks_packed(msgs)


def merge_packed(s: Strategy, targets: dict, msgs: list[tuple[int, bytes]]) -> bool:
    """The tick's ``[x, y, (walls,) tx, ty, cost]`` messages in one vectorised step, exactly as :func:`receive`
    one by one would; or nothing and False (the agent then goes message by message)."""
    got = batch_merge.merge_messages(s.map, [p for _, p in msgs], batch_merge.INTENTS)  # in C, one call
    if got is not None:
        xs, ys, txs, tys, costs, has = got
        srcs = [src for src, _ in msgs]
        t = s.t
        s.teammates.update(zip(srcs, zip(xs, ys, repeat(t))))
        _keep_targets(targets, srcs, has, txs, tys, costs, t)
        return True
    arr = int_lists(msgs, (5, 6))
    if arr is None:
        return False
    if arr.shape[1] == 6:
        marks, tx, ty, cost = arr[:, :3], arr[:, 3], arr[:, 4], arr[:, 5]
        if (marks[:, 2] < 0).any():
            return False
    else:
        marks = np.concatenate([arr[:, :2], np.full((arr.shape[0], 1), -1, dtype=np.int64)], axis=1)
        tx, ty, cost = arr[:, 2], arr[:, 3], arr[:, 4]
    W, H = s.map.width, s.map.height
    has = (tx != -1) | (ty != -1)
    if (has & ((tx < 0) | (tx >= W) | (ty < 0) | (ty >= H) | (cost < 0))).any():
        return False
    srcs = [src for src, _ in msgs]
    if not s.merge_cells(srcs, marks):
        return False
    _keep_targets(targets, srcs, has.tolist(), tx.tolist(), ty.tolist(), cost.tolist(), s.t)
    return True


def merge_inbox(s: Strategy, targets: dict, inbox: batch_merge.Inbox) -> bool:
    """:func:`merge_packed` of a tick's messages still packed in their deliveries blob
    (Strategy.receive_inbox): the compiled merge of the payloads where they lie, or nothing and False (the list then goes through
    merge_packed's steps)."""
    got = batch_merge.merge_inbox(s.map, inbox, batch_merge.INTENTS)
    if got is None:
        return False
    srcs, (xs, ys, txs, tys, costs, has) = got
    t = s.t
    s.teammates.update(zip(srcs, zip(xs, ys, repeat(t))))
    _keep_targets(targets, srcs, has, txs, tys, costs, t)
    return True


def _keep_targets(targets: dict, srcs: list[int], has: list, txs: list[int], tys: list[int], costs: list[int],
                  t: int) -> None:
    """Each sender's announced target, in the messages' order (as :func:`receive` one by one leaves them)."""
    for src, h, x, y, c in zip(srcs, has, txs, tys, costs):
        if h:
            targets[src] = (x, y, c, t)
        else:
            targets.pop(src, None)


def claimed(s: Strategy, targets: Mapping[int, tuple[int, int, int, int]]) -> dict[int, int]:
    """The cells claimed against ``s``: flat cell -> the lowest id of a teammate claiming it (an id below
    ``s``'s, heard within CLAIM_TICKS, the cell still unexplored on ``s``'s map)."""
    W, visited, t, me = s.map.width, s.map.visited, s.t, s.robot_id
    out: dict[int, int] = {}
    for j, (tx, ty, _, heard) in targets.items():
        if j < me and t - heard <= CLAIM_TICKS and not visited[ty, tx]:
            c = ty * W + tx
            out[c] = min(j, out.get(c, j))
    return out


def prefer_unclaimed(cells: np.ndarray, claims: Mapping[int, int]) -> np.ndarray:
    """``cells`` (flat indices) without the claimed ones, unless that leaves none: then ``cells``."""
    if not claims or cells.size == 0:
        return cells
    free = cells[~np.isin(cells, np.fromiter(claims, dtype=np.int64, count=len(claims)))]
    return free if free.size else cells


def prefer_unclaimed_mask(goals: np.ndarray, claims: Mapping[int, int]) -> np.ndarray:
    """A flat boolean goal mask without the claimed cells, unless that leaves none: then ``goals``."""
    if not claims:
        return goals
    cells = np.fromiter(claims, dtype=np.int64, count=len(claims))
    if not goals[cells].any():  # no goal is claimed: the very mask (callers skip a second search)
        return goals
    free = goals.copy()
    free[cells] = False
    return free if free.any() else goals


def yields_to(s: Strategy, claims: Mapping[int, int], cell: int) -> bool:
    """Whether ``s`` gives up the target ``cell`` it holds: it is claimed (by a teammate of lower id)."""
    return cell in claims


def nearest_unexplored(s: Strategy, cell: int, claims: Mapping[int, int] | None = None
                       ) -> tuple[tuple[int, int] | None, int]:
    """The unexplored cell nearest to flat ``cell`` on ``s``'s known map (BFS over known-open edges; ties to
    the lower flat index; unclaimed preferred when ``claims`` are given) and its distance: ``cell`` itself at
    0 if it is unexplored; (None, -1) if no unexplored cell is reachable."""
    m = s.map
    W = m.width
    visited = m.visited.ravel()
    if not visited[cell]:
        return (cell % W, cell // W), 0
    walls, sensed = flat_map(m)
    dist = np.asarray(bfs_flat(walls, sensed, W, m.height, cell)[0], dtype=np.int64)
    cand = np.flatnonzero((dist > 0) & ~visited)
    if cand.size == 0:
        return None, -1
    if claims:
        cand = prefer_unclaimed(cand, claims)
    best = int(cand[int(np.argmin(dist[cand]))])
    return (best % W, best // W), int(dist[best])


class IntentMixin:
    """The ``share_intent`` side of a strategy whose message is otherwise an ``[x, y(, walls)]`` mark.

    Put it before :class:`Strategy` among the bases. With ``share_intent`` on, :meth:`announce` builds the
    broadcast with the target, receivers accept (only) that form and keep teammates' targets in
    ``self.targets``; off, the marks are sent and accepted exactly as :class:`Strategy` does.
    """

    targets: dict[int, tuple[int, int, int, int]]

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.targets = {}  # robot -> (tx, ty, cost in ticks, tick heard)
        self.share_intent = bool(self.params.get("share_intent", False))

    def announce(self, x: int, y: int, target: tuple[int, int] | None, cost: int) -> Any:
        """The broadcast: the mark, with the target when ``share_intent`` is on."""
        cell = self.cell_message(x, y)
        return target_message(cell, target, cost) if self.share_intent else cell

    def receive(self, src: int, msg: Any) -> None:
        if self.share_intent:
            receive(self, self.targets, src, msg)
        else:
            Strategy.receive(self, src, msg)

    def receive_packed(self, msgs: list[tuple[int, bytes]]) -> bool:
        if type(self).receive is not IntentMixin.receive:  # a subclass that reads its own messages
            return False
        return merge_packed(self, self.targets, msgs) if self.share_intent else merge_marks_packed(self, msgs)

    def receive_inbox(self, inbox: batch_merge.Inbox) -> bool:
        mine = IntentMixin
        if (type(self).receive is not mine.receive or type(self).receive_packed is not mine.receive_packed
                or "receive_packed" in self.__dict__):
            return False  # a subclass that reads its own messages (or a harness's wrapper): it gets the list
        if self.share_intent:
            return merge_inbox(self, self.targets, inbox)
        return self.receive_marks_inbox(inbox)

    def comm_intent(self, out: Outgoing) -> tuple[int, int] | None:
        """The announced target (``comm=event``: a new target is news), None without ``share_intent``."""
        return target_of(out) if self.share_intent else None

    def claims(self) -> dict[int, int]:
        """This tick's claimed cells (:func:`claimed`); empty without ``share_intent``."""
        return claimed(self, self.targets) if self.share_intent else {}

    def first_unclaimed(self, options: list[tuple[int, int, int]]) -> tuple[int, int, int]:
        """Of ``(move, x, y)`` options in the planner's order, the first whose cell no teammate claims, else
        the first (always the first without ``share_intent``)."""
        if self.share_intent and len(options) > 1:
            claims = self.claims()
            W = self.map.width
            for o in options:
                if o[2] * W + o[1] not in claims:
                    return o
        return options[0]


__all__ = ["CLAIM_TICKS", "IntentMixin", "claimed", "merge_inbox", "merge_marks_packed", "merge_packed",
           "nearest_unexplored", "prefer_unclaimed", "prefer_unclaimed_mask", "read", "receive",
           "share_intent_param", "target_message", "target_of", "yields_to"]
