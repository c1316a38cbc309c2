"""The offline plan: every robot's path, knowing the true maze, minimising the ticks to 99% coverage.

A min-max multi-robot routing on the cell graph, solved with OR-Tools' routing solver: one vehicle per robot
from its start cell, ending anywhere (a dummy end node at distance 0), arcs costed by BFS distance in the maze
(so visiting every cell in some order is a covering walk, the cells passed on the way included), and a global
span cost on the travelled distance (the longest robot's ticks) over the total. The solver starts from a tree
partition (each cell to its nearest start, each robot's cells in depth-first order of its BFS tree) and improves
it with guided local search for a fixed time; :func:`polish_routes` then searches on from its routes with the
longest route itself as the objective (a global span cost), for a fixed time.

The routes become one cell per tick per robot; :func:`replay` then plays them through the world's own rules
(world.core.World: refusals, no swaps, the lowest id wins a cell; a refused robot retries its move next tick,
as the ``reference-v1`` strategy does) until the team reaches 99% of the reachable cells, and the plan written
is what really happened, tick by tick, so its ticks are an achievable upper bound on the optimum.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from experiments.optimum.graph import Cell, CellGraph
from swarm.grid import EAST, NORTH, SOUTH, STAY, WEST
from world.core import World
from world.maze import Maze

_MOVE = {(0, -1): NORTH, (1, 0): EAST, (0, 1): SOUTH, (-1, 0): WEST, (0, 0): STAY}
_FAR = 10**6  # the routing distance between cells that no robot can join


class MissingSolver(RuntimeError):
    """OR-Tools is not installed (pip install 'mazeswarm[reference]')."""


@dataclass(frozen=True)
class Plan:
    """Each robot's cells tick by tick (``paths[k][t]``) and the ticks to 99% they reach."""

    paths: list[list[Cell]]
    ticks: int


def tree_partition(g: CellGraph) -> list[list[int]]:
    """Seed routes from a balanced tree partition: the robots grow their regions in turn (the robot with the
    fewest cells takes the unclaimed cell nearest its start among those next to its region), and each robot
    visits its cells in depth-first order of the tree its region grew as (the start itself left out)."""
    import heapq

    robots = len(g.starts)
    owner = [-1] * g.n
    parent: dict[int, int] = {}
    size = [1] * robots
    heaps: list[list[tuple[int, int, int]]] = [[] for _ in range(robots)]
    for k, s in enumerate(g.starts):
        owner[s] = k
    for k, s in enumerate(g.starts):
        for j in g.adj[s]:
            heapq.heappush(heaps[k], (int(g.dist(s)[j]), j, s))
    while True:
        live = [k for k in range(robots) if heaps[k]]
        if not live:
            break
        k = min(live, key=lambda r: (size[r], r))
        _, c, p = heapq.heappop(heaps[k])
        if owner[c] >= 0:
            continue
        owner[c], parent[c] = k, p
        size[k] += 1
        for j in g.adj[c]:
            if owner[j] < 0:
                heapq.heappush(heaps[k], (int(g.dist(g.starts[k])[j]), j, c))
    children: dict[int, list[int]] = {}
    for c, p in parent.items():
        children.setdefault(p, []).append(c)
    routes = []
    for s in g.starts:
        order, stack = [], [s]
        while stack:
            c = stack.pop()
            if c != s:
                order.append(c)
            stack.extend(sorted(children.get(c, []), reverse=True))
        routes.append(order)
    return routes


def _route_length(g: CellGraph, s: int, order: Sequence[int]) -> int:
    total, here = 0, s
    for c in order:
        total += int(g.dist(here)[c])
        here = c
    return total


def _ortools():
    """OR-Tools' routing modules (pywrapcp, routing_enums_pb2).

    Raises:
        MissingSolver: OR-Tools is not installed.
    """
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        raise MissingSolver("the reference planner needs OR-Tools: pip install 'mazeswarm[reference]'") from None
    return pywrapcp, routing_enums_pb2


def _routing_model(pywrapcp, g, dist, cap: int):
    """The routing model both passes share: a vehicle per robot from its start to the free end node ``g.n``,
    arc costs ``dist`` and a "ticks" dimension capped at ``cap``. Returns the manager, the model and the
    transit callback (the caller keeps it alive while the model solves)."""
    robots = len(g.starts)
    manager = pywrapcp.RoutingIndexManager(g.n + 1, robots, list(g.starts), [g.n] * robots)
    routing = pywrapcp.RoutingModel(manager)

    def transit(i: int, j: int) -> int:
        return dist[manager.IndexToNode(i)][manager.IndexToNode(j)]

    cb = routing.RegisterTransitCallback(transit)
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    routing.AddDimension(cb, 0, cap, True, "ticks")
    return manager, routing, transit


def _routing_distances(g: CellGraph) -> list[list[int]]:
    """The routing solver's distance matrix: moves between cells (``_FAR`` where no path joins them), plus a
    dummy end node (index ``g.n``) at distance 0 from and to everything, so routes end anywhere."""
    n = g.n
    D = np.stack([g.dist(i) for i in range(n)])
    D = np.where(D < 0, _FAR, D)
    D = np.vstack([np.hstack([D, np.zeros((n, 1), dtype=D.dtype)]), np.zeros((1, n + 1), dtype=D.dtype)])
    return D.astype(int).tolist()


def solve_routes(g: CellGraph, seconds: float = 20.0, lo: int = 0) -> list[list[int]]:
    """The order in which each robot visits its cells (cell indices, its start excluded), by OR-Tools.

    Min-max by bisection on a cap: with every robot's route at most ``cap`` moves, the solver minimises the
    total moves plus a large penalty per cell left out (a disjunction per cell); a cap is feasible when at
    most m cells are left out (the 99% rule). The cap starts between ``lo`` (a lower bound) and the seed's
    longest route, each solve getting an equal share of ``seconds`` and none starting after them (the best
    feasible routes so far are returned).

    Raises:
        MissingSolver: OR-Tools is not installed.
    """
    pywrapcp, routing_enums_pb2 = _ortools()
    n, robots = g.n, len(g.starts)
    if len(set(g.starts)) != robots:
        raise ValueError("the planner needs distinct start cells")
    dist = _routing_distances(g)
    skip = n - g.needed
    starts = set(g.starts)
    seed = tree_partition(g)
    best = seed
    hi = max(_route_length(g, s, r) for s, r in zip(g.starts, seed))
    lo = max(0, min(lo, hi) - 1)  # lo: a cap known (or assumed) infeasible
    # the probes: the first at 1.5 x lo, then a bisection of what is left (at most half the interval)
    steps = 1 + max(1, int(np.ceil(np.log2(max(2, (hi - lo) // 2)))))
    per = seconds / steps
    deadline = time.perf_counter() + seconds

    def attempt(cap: int) -> list[list[int]] | None:
        manager, routing, _transit = _routing_model(pywrapcp, g, dist, cap)
        for c in range(n):
            if c not in starts:
                routing.AddDisjunction([manager.NodeToIndex(c)], 10_000)
        params = pywrapcp.DefaultRoutingSearchParameters()
        params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
        params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
        left = deadline - time.perf_counter()
        params.time_limit.FromMilliseconds(max(100, int(min(per, left) * 1000)))
        sol = routing.SolveWithParameters(params)
        if sol is None:
            return None
        routes, seen = [], set(starts)
        for k in range(robots):
            i, order = sol.Value(routing.NextVar(routing.Start(k))), []
            while not routing.IsEnd(i):
                order.append(manager.IndexToNode(i))
                i = sol.Value(routing.NextVar(i))
            routes.append(order)
            here = g.starts[k]
            for c in order:  # cells passed on the way count as covered too
                seen.update(g.path(here, c))
                here = c
        return routes if n - len(seen) <= skip else None

    guess = int(1.5 * lo) + 1  # plans land near 1.5 x the bound: halve the first interval there
    if lo < guess < hi:
        got = attempt(guess)
        if got is None:
            lo = guess
        else:
            best, hi = got, guess
    while hi - lo > 1 and time.perf_counter() < deadline:
        mid = (lo + hi) // 2
        got = attempt(mid)
        if got is None:
            lo = mid
        else:
            best, hi = got, mid
    return best


def polish_routes(g: CellGraph, routes: Sequence[Sequence[int]], seconds: float) -> list[list[int]]:
    """``routes`` improved by OR-Tools' guided local search on the min-max objective itself: every cell
    visited by some robot, a global span cost on the travelled distance (the longest route) far above the
    total distance, starting from ``routes`` (cells a route passes on the way are visited at no cost, so a
    route is a covering walk). Returns the new routes when they cover enough cells (the 99% rule) and their
    longest route is no longer than that of ``routes``; ``routes`` otherwise (also when no solution is
    found in the time).

    Raises:
        MissingSolver: OR-Tools is not installed.
    """
    pywrapcp, routing_enums_pb2 = _ortools()
    n, robots = g.n, len(g.starts)
    dist = _routing_distances(g)
    starts = set(g.starts)
    manager, routing, _transit = _routing_model(pywrapcp, g, dist, 10 * n)
    routing.GetDimensionOrDie("ticks").SetGlobalSpanCostCoefficient(1000)
    seen: set[int] = set(starts)
    for order in routes:
        seen.update(order)
    for c in range(n):  # a cell the routes leave out (the 99% rule) may stay out, at a price
        if c not in starts:
            routing.AddDisjunction([manager.NodeToIndex(c)], 10**6 if c in seen else 10**4)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(max(100, int(seconds * 1000)))
    routing.CloseModelWithParameters(params)
    first = routing.ReadAssignmentFromRoutes([[c for c in r if c not in starts] for r in routes], True)
    if first is None:
        return [list(r) for r in routes]
    sol = routing.SolveFromAssignmentWithParameters(first, params)
    if sol is None:
        return [list(r) for r in routes]
    out = []
    for k in range(robots):
        i, order = sol.Value(routing.NextVar(routing.Start(k))), []
        while not routing.IsEnd(i):
            order.append(manager.IndexToNode(i))
            i = sol.Value(routing.NextVar(i))
        out.append(order)
    covered = set(starts)
    for s, order in zip(g.starts, out):
        here = s
        for c in order:
            covered.update(g.path(here, c))
            here = c
    if g.n - len(covered) > g.n - g.needed:
        return [list(r) for r in routes]
    longest = max(_route_length(g, s, r) for s, r in zip(g.starts, out))
    if longest <= max(_route_length(g, s, r) for s, r in zip(g.starts, routes)):
        return out
    return [list(r) for r in routes]


def expand(g: CellGraph, routes: Sequence[Sequence[int]]) -> list[list[Cell]]:
    """Routes (cell orders) as one cell per tick per robot, along shortest paths, from each start."""
    paths = []
    for s, order in zip(g.starts, routes):
        cells, here = [s], s
        for c in order:
            if c == here:
                continue
            cells.extend(g.path(here, c)[1:])
            here = c
        paths.append([g.cells[c] for c in cells])
    return paths


def replay(maze: Maze, paths: Sequence[Sequence[Cell]], max_ticks: int = 100_000) -> Plan:
    """Play paths through the world's rules until 99% coverage and return what happened: the cells each
    robot stood in, tick by tick, up to the tick the team completed, and that tick.

    A refused robot retries its move next tick (the ``reference-v1`` strategy's rule). Two robots that would
    refuse each other for ever exchange the rest of their paths instead: when robot a's next cell holds robot
    b, and b's next cell is a's (a swap, which the world refuses) or b has no path left, a takes b's path from
    the cell b was heading to (a's own cell) or stays, and b takes a's path beyond b's cell. The cells to
    cover stay the same and nobody moves through anybody. The trajectories returned contain no refused move,
    so ``reference-v1`` replaying them reproduces them exactly.

    Raises:
        ValueError: The paths do not start at distinct cells, a step is not a move to an adjacent cell or a
            stay, or the team never completes (paths that cover too little).
    """
    rest = [[tuple(map(int, c)) for c in p] for p in paths]  # rest[k][0]: the cell robot k stands in
    world = World(maze, [p[0] for p in rest])
    out = [[p[0]] for p in rest]
    while not world.complete:
        if world.t >= max_ticks:
            raise ValueError(f"the plan does not reach 99% coverage within {max_ticks} ticks")
        if all(len(p) == 1 for p in rest):
            raise ValueError("the plan ends before the team reaches 99% coverage")
        here = {p[0]: k for k, p in enumerate(rest)}
        for a in range(len(rest)):
            pa = rest[a]
            b = here.get(pa[1]) if len(pa) > 1 else None
            if b is None or b == a:
                continue
            pb = rest[b]
            if len(pb) == 1 or pb[1] == pa[0]:
                rest[a], rest[b] = [pa[0], *pb[2:]] if len(pb) > 1 else [pa[0]], pa[1:]
        intents = {}
        for k, p in enumerate(rest):
            if len(p) > 1:
                (x, y), (nx, ny) = p[0], p[1]
                move = _MOVE.get((nx - x, ny - y))
                if move is None:
                    raise ValueError(f"robot {k}'s path jumps from {(x, y)} to {(nx, ny)}")
                intents[k] = move
        world.step(intents)
        for k, p in enumerate(rest):
            cell = tuple(world.positions[k].tolist())
            if len(p) > 1 and cell == p[1]:
                p.pop(0)
            out[k].append(cell)
    return Plan(out, world.t)


def from_trajectories(trajectories: Sequence[tuple[int, int, int, int]], robots: int) -> list[list[Cell]]:
    """An episode's trajectories ``(t, robot, x, y)`` (swarm.sim's) as paths, one cell per tick per robot:
    a candidate plan (what a strategy did is achievable). A robot that left the run stays in its last cell."""
    paths: list[list[Cell]] = [[] for _ in range(robots)]
    for t, k, x, y in sorted(trajectories):
        p = paths[k]
        while len(p) < t:  # a tick without a row (a failed robot): it held its cell
            p.append(p[-1])
        p.append((x, y))
    return paths


def plan(maze: Maze, starts: Sequence[Cell], seconds: float = 20.0, lo: int = 0, polish: float = 0.0) -> Plan:
    """The offline plan for a team at ``starts`` on ``maze`` (see the module docstring); ``lo`` a lower bound
    on the longest route, where the search starts; ``polish`` > 0: that many more seconds of
    :func:`polish_routes` on the bisection's routes, the replay with fewer ticks kept."""
    g = CellGraph.of(maze, starts)
    routes = solve_routes(g, seconds, lo)
    best = replay(maze, expand(g, routes))
    if polish > 0:
        other = replay(maze, expand(g, polish_routes(g, routes, polish)))
        if other.ticks < best.ticks:
            best = other
    return best
