"""Lower bounds on the ticks a team needs to cover 99% of the reachable cells, each proven below.

The setting is the world's (world.core): robots start in their cells at tick 0 (which count as covered), each
tick every robot stays or moves to an adjacent cell (no wall between), and the episode is complete at the
first tick t when the covered count c satisfies ``c * 100 >= 99 * reachable`` (graph.cells_needed: K cells).
Every bound below ignores collisions and refusals: relaxing a rule can only make a team faster, so a bound of
the relaxed problem bounds the real one. Write n for the robots, R for the reachable cells, K for the cells
needed and m = R - K for the cells the team may leave uncovered.

* :func:`workload_bound`, :func:`distance_bound`: the two simple bounds.
* :func:`branch_bound`: the workload bound charged for walking back out of dead-end branches (the simple
  bounds ignore that covering a dead end means walking back out of it, so they are loose on tree-like mazes).
* :func:`flow_bound`: a linear-programming relaxation of the time-expanded cell graph in which a cell is
  covered only by a move that can be its first entry (:func:`first_entry_sources`), which charges for
  distance, workload and walking back out of dead ends together.
* :func:`cut_bound`: a cut relaxation of the covering walks (every region without a start costs two crossings
  of its boundary unless a robot ends in it), solved by cutting planes: the team's total moves over M.
* :func:`lower_bound`: the largest of them.
"""

from __future__ import annotations

import heapq

import numpy as np

from experiments.optimum.graph import CellGraph


def workload_bound(g: CellGraph) -> int:
    """ceil((K - S) / M), S the distinct start cells, M the robots that can move at all.

    Proof: at tick 0 exactly S cells are covered. In one tick a robot enters at most one cell, so at most M
    new cells are covered per tick (a robot whose start has no open neighbour never moves). After t ticks at
    most S + M t cells are covered, and K are needed: t >= (K - S) / M.
    """
    starts = set(g.starts)
    movers = sum(1 for s in g.starts if g.adj[s])
    left = g.needed - len(starts)
    if left <= 0:
        return 0
    return -(-left // movers)


def distance_bound(g: CellGraph) -> int:
    """The (m + 1)-th largest distance from a cell to its nearest start.

    Proof: at most m cells may stay uncovered, so at least one of the m + 1 cells farthest from every start
    is covered, and a robot needs at least its distance from its start (one move per tick, along open cells)
    to stand there; every one of those m + 1 cells is at least the (m + 1)-th largest distance away.
    """
    d = np.sort(g.nearest_start_dist())[::-1]
    m = g.n - g.needed
    return int(d[m])


def bridges(g: CellGraph) -> list[tuple[int, int]]:
    """Every bridge (an edge on no cycle) of the cell graph, by Tarjan's low-link (iterative: 16x16 mazes
    have long corridors), as (parent, child) of the DFS tree."""
    n = g.n
    disc, low = [-1] * n, [0] * n
    bridges: list[tuple[int, int]] = []
    timer = 0
    for root in range(n):
        if disc[root] >= 0:
            continue
        disc[root] = low[root] = timer
        timer += 1
        stack = [(root, -1, iter(g.adj[root]))]
        while stack:
            u, parent, it = stack[-1]
            for v in it:
                if v == parent:
                    continue
                if disc[v] < 0:
                    disc[v] = low[v] = timer
                    timer += 1
                    stack.append((v, u, iter(g.adj[v])))
                    break
                low[u] = min(low[u], disc[v])
            else:
                stack.pop()
                if parent >= 0:
                    low[parent] = min(low[parent], low[u])
                    if low[u] > disc[parent]:
                        bridges.append((parent, u))
    return bridges


def dead_end_branches(g: CellGraph) -> list[tuple[int, list[int], int]]:
    """The maximal dead-end branches: (junction, cells, height) for each bridge (J, v) whose far side (the
    cells reachable from v without crossing the bridge) holds no start and no cycle, that side not inside a
    larger such side. ``height`` is the largest distance from J to a cell of the branch."""
    bridges_ = bridges(g)
    starts = set(g.starts)
    sides: list[tuple[int, frozenset[int]]] = []
    for a, b in bridges_:
        for j, v in ((a, b), (b, a)):
            seen, todo, edges2 = {v}, [v], 0
            while todo:
                u = todo.pop()
                for w in g.adj[u]:
                    if (u, w) in ((v, j), (j, v)) and {u, w} == {v, j}:
                        continue
                    edges2 += 1
                    if w not in seen:
                        seen.add(w)
                        todo.append(w)
            if not seen & starts and edges2 // 2 == len(seen) - 1:
                sides.append((j, frozenset(seen)))
    out = []
    for j, side in sides:
        if any(side < other for _, other in sides):
            continue
        dj = g.dist(j)
        out.append((j, sorted(side), int(max(dj[c] for c in side))))
    return out


def branch_bound(g: CellGraph) -> int:
    """ceil((K - S + B - m - E) / M), B the cells of the dead-end branches, E the most that the robots'
    final cells can save (below); S, M as in :func:`workload_bound`.

    A dead-end branch is a set of cells with no start and no cycle joined to the rest by one bridge, at its
    junction J (:func:`dead_end_branches`; the maximal ones are disjoint). Count the moves of all robots up
    to the tick the team completes, T ticks: at most M T. Each move enters a cell; at least K - S of them
    enter a cell for the first time. The others, re-entries, are counted per branch: a robot's excursion
    from J that covers the cells V of a branch (a tree, with J) and comes back to J walks every edge of the
    tree spanning V and J twice, 2 |V| moves of which at most |V| enter new cells, so at least |V| re-enter;
    if its walk ends inside the branch, at a distance d <= height from J, it saves at most d of them. So the
    re-entries in a branch are at least its covered cells minus what the robots ending in it save, and
    summed over the branches at least B - m - E: at most m cells are left uncovered anywhere, and the M
    robots end at most once each, robot by robot saving at most the height of its branch and, all together,
    at most a branch's cells in one branch. E is the largest such total, which a greedy allocation of the
    robots' ends finds (the saving of another end in a branch, min(height, cells left), only shrinks).
    Hence M T >= K - S + B - m - E. Collisions are ignored (they only slow a team).
    """
    branches = dead_end_branches(g)
    movers = sum(1 for s in g.starts if g.adj[s])
    if movers == 0:
        return 0
    m = g.n - g.needed
    b = sum(len(cells) for _, cells, _ in branches)
    # greedy ends: each end takes the largest marginal saving
    heap = [(-min(h, len(cells)), h, len(cells)) for _, cells, h in branches]
    heapq.heapify(heap)
    saved = 0
    for _ in range(movers):
        if not heap:
            break
        gain, h, left = heapq.heappop(heap)
        saved += -gain
        left += gain
        if left > 0:
            heapq.heappush(heap, (-min(h, left), h, left))
    work = g.needed - len(set(g.starts)) + max(0, b - m - saved)
    return max(0, -(-work // movers))


def start_free_bridges(g: CellGraph) -> list[tuple[int, int, frozenset[int]]]:
    """Each bridge with a side that holds no start: (near, far, side), ``side`` the cells reachable from
    ``far`` without crossing the bridge (no start among them), ``near`` the bridge's other cell."""
    starts = set(g.starts)
    out = []
    for a, b in bridges(g):
        for near, far in ((a, b), (b, a)):
            seen, todo = {far}, [far]
            while todo:
                u = todo.pop()
                for w in g.adj[u]:
                    if w not in seen and not (u == far and w == near):
                        seen.add(w)
                        todo.append(w)
            if not seen & starts:
                out.append((near, far, frozenset(seen)))
    return out


def max_chain_union(sides: list[frozenset[int]], ends: int) -> int:
    """The most bridges whose sides hold at least one of ``ends`` cells: the largest union, over ``ends``
    cells x, of the chains {e : x in side(e)}.

    The sides form a laminar family (two of them are nested or disjoint: they are the far sides of bridges,
    none holding a start), so the chains are root paths of the forest in which a side's parent is the
    smallest side strictly containing it, and a cell's chain is the root path of the smallest side holding
    it. The largest union of k root paths of a forest is taken greedily (each pick the node whose root path
    adds the most uncovered nodes: the long-path decomposition, optimal for root paths)."""
    order = sorted(range(len(sides)), key=lambda i: len(sides[i]))
    parent = [-1] * len(sides)
    for pos, i in enumerate(order):
        for j in order[pos + 1:]:
            if len(sides[j]) > len(sides[i]) and sides[i] < sides[j]:
                parent[i] = j
                break
    covered: set[int] = set()
    total = 0
    for _ in range(ends):
        best, gain = -1, 0
        for i in range(len(sides)):
            k, g_ = i, 0
            while k >= 0 and k not in covered:
                g_ += 1
                k = parent[k]
            if g_ > gain:
                best, gain = i, g_
        if best < 0:
            break
        k = best
        while k >= 0 and k not in covered:
            covered.add(k)
            k = parent[k]
        total += gain
    return total


def bridge_bound(g: CellGraph) -> int:
    """ceil((K - S + Q - m - E) / M), Q the bridges with a start-free side (:func:`start_free_bridges`), E the
    most of them whose sides the M movers' final cells can lie in (:func:`max_chain_union`); S, M, m as in
    :func:`workload_bound` and :func:`branch_bound`.

    Proof. Count the moves of all robots up to the tick T the team completes: at most M T. At least K - S of
    them enter a cell for the first time. Take a bridge e = (u, v) whose side B (the cells reachable from v
    without e) holds no start. If a cell of B is covered by T, a robot crossed e from u into B (nobody starts
    in B and e is B's only way in), so u was covered by then; if moreover no robot stands in B at T, every
    robot that entered B left it again, and its crossing from v back to u enters the covered cell u: a move
    that is not a first entry. A move crosses one edge, so these moves differ from bridge to bridge, and
    there are at least Q minus (a) the bridges with no covered cell in B, at most m of them (their near-side
    cells v lie in the at most m uncovered cells, and two start-free sides' cells v differ: if the bridges
    (u1, v) and (u2, v) both had start-free sides holding v, each side would hold the other's u and together
    all cells, starts included), and minus (b) the bridges with a robot standing in B at T, at most E: the
    bridges whose side holds a cell x form x's chain, and the robots stand at M cells at most (a robot that
    cannot move stands at its start, in no start-free side). Hence M T >= K - S + Q - m - E. It generalises
    the dead-end branches (every edge of a branch is such a bridge) to sides with cycles in them, and charges
    a robot's final cell only along its own chain. Collisions are ignored (they only slow a team).
    """
    movers = sum(1 for s in g.starts if g.adj[s])
    if movers == 0:
        return 0
    sides = [side for _, _, side in start_free_bridges(g)]
    m = g.n - g.needed
    saved = max_chain_union(sides, movers)
    work = g.needed - len(set(g.starts)) + max(0, len(sides) - m - saved)
    return max(0, -(-work // movers))


def lower_bound(g: CellGraph, lp_solves: int = 0, hi: int | None = None, seconds: float | None = None,
                method: str = "lagrangian", cut_rounds: int = 0, cut_seconds: float | None = None) -> dict[str, int]:
    """Every bound and the best (``"best"``), the largest; with ``cut_rounds`` > 0 also :func:`cut_bound`
    (at most that many separation rounds and ``cut_seconds``); with ``lp_solves`` > 0 also
    :func:`flow_bound` (by ``method``), searched from the best of the others with at most that many probes
    and ``seconds`` (below ``hi``, a horizon some team is known to complete in, when given)."""
    out = {"workload": workload_bound(g), "distance": distance_bound(g), "branch": branch_bound(g),
           "bridge": bridge_bound(g)}
    if cut_rounds > 0:
        out["cut"] = cut_bound(g, cut_rounds, cut_seconds)
    if lp_solves > 0:
        out["flow"] = flow_bound(g, max(out.values()), lp_solves, hi, seconds, method=method)
    out["best"] = max(out.values())
    return out


def first_entry_sources(g: CellGraph) -> list[list[int]]:
    """For each cell c, the neighbours u from which a robot can enter c for the first time: those reachable
    from some start without passing through c (all of c's neighbours unless c is a cut vertex between them and
    every start). A robot's walk up to its first entry into c avoids c, so the cell it comes from is one."""
    out = []
    for c in range(g.n):
        seen = {s for s in g.starts if s != c}
        todo = list(seen)
        while todo:
            u = todo.pop()
            for w in g.adj[u]:
                if w != c and w not in seen:
                    seen.add(w)
                    todo.append(w)
        out.append([u for u in g.adj[c] if u in seen])
    return out


def lp_coverage(g: CellGraph, T: int, first_entry: bool = True, time_limit: float | None = None) -> float | None:
    """The largest fractional coverage sum(y) of the time-expanded relaxation with horizon T (see
    :func:`flow_bound`; ``first_entry``: y_c charged only to moves from :func:`first_entry_sources`), solved by
    HiGHS's dual simplex (scipy.optimize.linprog); None when it did not solve to optimality within
    ``time_limit`` seconds (an unfinished solve proves nothing)."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    if T <= 0:  # nobody has moved: the starts
        return float(len(set(g.starts)))
    d0 = g.nearest_start_dist()
    n = g.n
    supply = np.zeros(n)
    for s in g.starts:
        supply[s] += 1
    sources = first_entry_sources(g) if first_entry else g.adj
    may_enter = [set(src) for src in sources]  # may_enter[j]: cells a move into j may cover it from
    node_id: dict[tuple[int, int], int] = {}  # (cell, tick) -> node, for cells some start reaches by then
    for t in range(T + 1):
        for c in range(n):
            if d0[c] <= t:
                node_id[(c, t)] = len(node_id)
    src_l, dst_l, into_l = [], [], []  # into: the cell a move arc may cover, -1 for a wait or other arc
    for t in range(T):
        for c in range(n):
            if d0[c] > t:
                continue
            u = node_id[(c, t)]
            src_l.append(u)
            dst_l.append(node_id[(c, t + 1)])
            into_l.append(-1)
            for j in g.adj[c]:
                src_l.append(u)
                dst_l.append(node_id[(j, t + 1)])
                into_l.append(j if c in may_enter[j] else -1)
    A = len(src_l)
    src, dst, into = (np.array(v, dtype=np.int64) for v in (src_l, dst_l, into_l))
    last = np.zeros(len(node_id), dtype=bool)  # the last layer: flow may end there
    for c in range(n):
        if (c, T) in node_id:
            last[node_id[(c, T)]] = True
    rows = int((~last).sum())
    row_of = -np.ones(len(node_id), dtype=np.int64)
    row_of[~last] = np.arange(rows)
    ar = np.arange(A)
    r_out, r_in = row_of[src], row_of[dst]
    has_in = r_in >= 0
    eq = coo_matrix((np.concatenate([np.ones(A), -np.ones(int(has_in.sum()))]),
                     (np.concatenate([r_out, r_in[has_in]]), np.concatenate([ar, ar[has_in]]))),
                    shape=(rows, A + n)).tocsr()
    b_eq = np.zeros(rows)
    for c in range(n):
        if supply[c]:
            b_eq[row_of[node_id[(c, 0)]]] = supply[c]
    mv = into >= 0
    ub = coo_matrix((np.concatenate([np.ones(n), -np.ones(int(mv.sum()))]),
                     (np.concatenate([np.arange(n), into[mv]]), np.concatenate([A + np.arange(n), ar[mv]]))),
                    shape=(n, A + n)).tocsr()
    cost = np.concatenate([np.zeros(A), -np.ones(n)])
    options = {} if time_limit is None else {"time_limit": max(0.1, float(time_limit))}
    res = linprog(cost, A_ub=ub, b_ub=(supply > 0).astype(float), A_eq=eq, b_eq=b_eq,
                  bounds=[(0, None)] * A + [(0, 1)] * n, method="highs-ds", options=options)
    if res.status == 1:  # the time limit
        return None
    if res.status != 0:
        raise RuntimeError(f"the flow relaxation did not solve at T={T}: {res.message}")
    return float(-res.fun)


_TOL = 1e-3  # the LP's coverage is a float: a horizon within this of K counts as feasible (the bound errs low)


def flow_bound(g: CellGraph, start: int, max_solves: int = 4, hi: int | None = None,
               seconds: float | None = None, first_entry: bool = True, method: str = "lagrangian",
               iterations: int = 150) -> int:
    """A lower bound from the time-expanded LP relaxation, found from ``start`` (a valid lower bound).

    The relaxation with horizon T: a node (c, t) per cell c and tick 0 <= t <= T; from (c, t) an arc to
    (c, t + 1) (a wait) and one to (c', t + 1) per cell c' adjacent to c (a move). A flow x >= 0 leaves each
    start's node (c, 0) with as many units as robots start there and is conserved at every node with t < T;
    per cell 0 <= y_c <= 1 with y_c <= [c is a start] + (flow on the move arcs into c from the cells of
    :func:`first_entry_sources`; with ``first_entry`` False, from every neighbour). cov(T) is the largest
    sum(y).

    Proof that cov(T) < K means no team completes within T ticks: route one unit along each robot's
    trajectory of a team that covers K cells by tick T (a wait arc when it stays; collisions ignored): the
    flow is conserved and leaves each start with its robots, and y_c = 1 for each covered cell is allowed:
    a covered cell is a start or was first entered by some robot's move from a cell u at some tick, and u is
    reachable from that robot's start without passing through c (its walk so far avoided c), so u is one of
    c's first-entry sources and that move puts a unit on an arc the constraint counts. So cov(T) >= K.

    The first-entry rule is what charges the walk back out of a dead end: a move from a cell deeper in a
    start-free branch back towards the junction never covers anything, so a unit of flow that goes in and
    comes back pays both ways, and fractions of units cannot cover the branch's cells with their moves out.

    ``method``: ``"lagrangian"`` bounds cov(T) from above by :func:`lagrangian_coverage` (``iterations`` of
    it per horizon, no LP solver: any multipliers give a valid upper bound, so the bound is proven however
    far the search got); ``"lp"`` solves the LP (:func:`lp_coverage`, HiGHS). Either gives an upper bound
    U(T) >= cov(T).

    The search: cov(T + 1) <= cov(T) + M (M the robots that can move): cut a solution at T + 1 back to
    horizon T; only the move arcs of its last step are lost, carrying at most M units, and sum(y) drops by at
    most that. So if U(T) < K, no team completes before T + ceil((K - U(T)) / M). With ``hi`` (a horizon
    known feasible: a plan's ticks, since any team's trajectories are a feasible point) and the LP it bisects:
    a probe T between the proven bound ``lo`` and ``hi`` either proves lo = T + ceil((K - cov(T)) / M) or,
    with cov(T) >= K, moves hi down to T; otherwise each probe is at ``lo`` (each one that proves raises the
    bound). It stops after ``max_solves`` probes, once ``seconds`` are spent (an LP solve cut short by the
    time limit proves nothing and is discarded), when a probe proves nothing, or when lo reaches hi.
    """
    import time

    movers = sum(1 for s in g.starts if g.adj[s])
    lo = start
    if movers == 0:
        return lo
    K = g.needed
    deadline = None if seconds is None else time.perf_counter() + seconds
    dp, lam = (_WalkDP(g), None) if method == "lagrangian" else (None, None)
    for _ in range(max_solves):
        if hi is not None and lo >= hi:
            break
        T = lo if hi is None or method == "lagrangian" else (lo + hi) // 2
        left = None if deadline is None else deadline - time.perf_counter()
        if left is not None and left <= 0.1:
            break
        if method == "lagrangian":
            cov, lam = lagrangian_coverage(g, T, iterations, lam, dp, deadline=deadline)
        elif method == "lp":
            cov = lp_coverage(g, T, first_entry, left)
        else:
            raise ValueError(f"unknown flow-bound method {method!r} (lagrangian or lp)")
        if cov is None:
            break
        if cov >= K - _TOL:
            if hi is None or method == "lagrangian":
                break
            hi = T
        else:
            lo = max(lo, T + max(1, int(np.ceil((K - cov - _TOL) / movers))))
    return lo


class _WalkDP:
    """The best walks of the Lagrangian of the flow relaxation (see :func:`lagrangian_coverage`): per robot
    the walk of T steps from its start that collects the most weight, a move into cell j from a first-entry
    source of j collecting ``lam[j]``, every other step nothing."""

    def __init__(self, g: CellGraph):
        fe = first_entry_sources(g)
        src, dst, cov = [], [], []
        for j in range(g.n):  # grouped by destination, a stay first: every group is non-empty
            src.append(j), dst.append(j), cov.append(False)
            for i in g.adj[j]:
                src.append(i), dst.append(j), cov.append(i in fe[j])
        self.src, self.dst, self.cov = np.array(src), np.array(dst), np.array(cov)
        self.group = np.flatnonzero(np.r_[True, self.dst[1:] != self.dst[:-1]])
        self.g = g

    def best(self, lam: np.ndarray, T: int) -> tuple[float, np.ndarray]:
        """(the robots' summed best weights, how often each cell is entered from a first-entry source by
        those walks)."""
        g, n = self.g, self.g.n
        w = np.where(self.cov, lam[self.dst], 0.0)
        starts = np.array(g.starts)
        f = np.full((len(starts), n), -np.inf)
        f[np.arange(len(starts)), starts] = 0.0
        back = np.empty((T, len(starts), n), dtype=np.int64)  # the arc each (step, robot, cell) came by
        for t in range(T):
            cand = f[:, self.src] + w
            best_arc = np.empty((len(starts), n), dtype=np.int64)
            for r in range(len(starts)):  # argmax per destination group
                seg = np.maximum.reduceat(cand[r], self.group)
                hit = cand[r] >= np.repeat(seg, np.diff(np.r_[self.group, len(cand[r])]))
                first = np.flatnonzero(hit)
                dst_of = self.dst[first]
                keep = np.r_[True, dst_of[1:] != dst_of[:-1]]
                best_arc[r, dst_of[keep]] = first[keep]
                f[r] = seg
            back[t] = best_arc
        counts = np.zeros(n)
        total = 0.0
        for r in range(len(starts)):
            c = int(np.argmax(f[r]))
            total += float(f[r, c])
            for t in range(T - 1, -1, -1):
                a = back[t, r, c]
                if self.cov[a]:
                    counts[c] += 1
                c = int(self.src[a])
        return total, counts


def lagrangian_coverage(g: CellGraph, T: int, iterations: int = 60, lam: np.ndarray | None = None,
                        dp: _WalkDP | None = None, step: float = 0.1,
                        deadline: float | None = None) -> tuple[float, np.ndarray]:
    """An upper bound on cov(T) of :func:`flow_bound`'s relaxation (first-entry rule), without an LP solver:
    (the least Lagrangian value found, its multipliers).

    Proof: relax each constraint y_c <= [c is a start] + (first-entry inflow of c) with a multiplier
    0 <= lam_c <= 1 (lam_c = 0 at a start, whose constraint never binds since y_c <= 1). For every feasible
    (x, y), sum(y) <= sum_c y_c (1 - lam_c) + lam_c ([start] + inflow_c(x)) <= sum_c max(0, 1 - lam_c)
    + sum_{c start} lam_c + sum_c lam_c inflow_c(x), and the last sum, over a flow that is a sum of unit
    walks from the starts with no capacities, is at most the sum over robots of the heaviest walk of T steps
    from its start, each first-entry move into c weighing lam_c (:class:`_WalkDP`, exact by dynamic
    programming over the ticks). So every lam gives L(lam) >= cov(T) (weak duality; at the best lam it is
    the LP's value, by LP duality), and the least L found is a valid bound whatever the search. The search
    is projected subgradient descent (the subgradient of L at lam is the walks' entry counts minus 1 per
    non-start cell) from ``lam`` (all 1 by default) with steps ``step / sqrt(k)``, for ``iterations`` or
    until ``deadline`` (time.perf_counter()).
    """
    import time

    dp = dp or _WalkDP(g)
    n = g.n
    is_start = np.zeros(n, dtype=bool)
    is_start[g.starts] = True
    lam = np.full(n, 1.0) if lam is None else lam.copy()
    lam[is_start] = 0.0
    best_val, best_lam = np.inf, lam.copy()
    for k in range(iterations):
        walks, counts = dp.best(lam, T)
        val = float(np.maximum(0.0, 1.0 - lam)[~is_start].sum()) + int(is_start.sum()) + walks
        if val < best_val:
            best_val, best_lam = val, lam.copy()
        grad = counts - 1.0
        grad[is_start] = 0.0
        if not grad.any() or (deadline is not None and time.perf_counter() > deadline):
            break
        lam = np.clip(lam - grad * (step / np.sqrt(k + 1)), 0.0, 1.0)
    return best_val, best_lam


def _min_cuts(nodes: int, cap: dict[tuple[int, int], int], sources: list[int],
              sink: int) -> dict[int, tuple[int, np.ndarray]]:
    """Per source v: (the minimum cut's value between v and ``sink``, its source side as a mask), by
    OR-Tools' max flow when installed (fast), else scipy's."""
    try:
        from ortools.graph.python import max_flow
    except ImportError:
        max_flow = None
    out = {}
    if max_flow is not None:
        solver = max_flow.SimpleMaxFlow()
        for (u, w), c in cap.items():
            solver.add_arc_with_capacity(u, w, c)
        for v in sources:
            if solver.solve(v, sink) != solver.OPTIMAL:
                raise RuntimeError("the cut separation's max flow failed")
            side = np.zeros(nodes, dtype=bool)
            side[solver.get_source_side_min_cut()] = True
            out[v] = (solver.optimal_flow(), side)
        return out
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_flow

    dense = np.zeros((nodes, nodes), dtype=np.int64)
    for (u, w), c in cap.items():
        dense[u, w] += c
    graph = csr_matrix(dense)
    for v in sources:
        f = maximum_flow(graph, v, sink)
        resid = dense - f.flow.toarray()
        side = np.zeros(nodes, dtype=bool)
        side[v] = True
        todo = [v]
        while todo:
            u = todo.pop()
            for w in np.flatnonzero(resid[u] > 0):
                if not side[w]:
                    side[w] = True
                    todo.append(int(w))
        out[v] = (f.flow_value, side)
    return out


def cut_bound(g: CellGraph, rounds: int = 60, seconds: float | None = None) -> int:
    """ceil(LP / M): LP a lower bound on the team's total moves from a cut relaxation of covering walks.

    Variables: x_e >= 0 per edge (how often the robots cross it, both ways together), 0 <= y_v <= 1 per cell
    (covered; 1 at a start), z_v >= 0 per cell that is no start (robots ending there), with sum(y) >= K and
    sum(z) <= M. For every set X of cells holding no start and every v in X:
    (a) x(d(X)) >= y_v and (b) x(d(X)) + z(X) >= 2 y_v, d(X) the edges with one end in X. LP = min sum(x).

    Proof: take a team that covers K cells by tick T, x_e its crossings of e, y the covered cells and z_v the
    robots that stand on v at T. If a cell v of X is covered, some robot entered X (nobody starts in it): a
    crossing of d(X), so (a); if no robot ends in X, each one that entered also left, two crossings, and if
    one does, z(X) >= 1 and one crossing is enough, so (b). The team makes sum(x) moves, at most M T (M the
    robots that can move; a robot that cannot move stands at its start, in no X). So M T >= sum(x) >= LP.
    The LP with any subset of the constraints is smaller, so the bound holds whichever cuts were added: they
    are added by separation (a minimum cut between v and the starts in the graph with capacities x, and with
    z as capacities from each cell to the starts' side, by scipy's maximum flow on capacities scaled to
    integers and rounded down: OR-Tools' max flow, or scipy's without it), for ``rounds`` rounds or
    ``seconds``. It is the walk-back charge of the
    bridge bound on every set of cells, cycles or not: a region reached through one corridor costs two
    crossings of every cut around it unless a robot ends there, and a region with two ways in costs two too.
    """
    import time

    from scipy.optimize import linprog
    from scipy.sparse import csr_matrix

    movers = sum(1 for s in g.starts if g.adj[s])
    if movers == 0 or g.needed <= len(set(g.starts)):
        return 0
    n = g.n
    edges = sorted({(min(u, w), max(u, w)) for u in range(n) for w in g.adj[u]})
    E = len(edges)
    is_start = np.zeros(n, dtype=bool)
    is_start[g.starts] = True
    # variables: x (E), y (n), z (n)
    cost = np.concatenate([np.ones(E), np.zeros(2 * n)])
    bounds_ = [(0, None)] * E + [(1, 1) if is_start[v] else (0, 1) for v in range(n)] + \
              [(0, 0) if is_start[v] else (0, None) for v in range(n)]
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    cover = np.zeros(E + 2 * n)
    cover[E:E + n] = -1.0  # -sum(y) <= -K
    ends = np.zeros(E + 2 * n)
    ends[E + n:] = 1.0  # sum(z) <= M
    rows += [cover, ends]
    rhs += [-g.needed, movers]
    seen_cuts: set[tuple] = set()
    deadline = None if seconds is None else time.perf_counter() + seconds
    SCALE = 10**6
    best = 0.0
    for _ in range(max(1, rounds)):
        res = linprog(cost, A_ub=csr_matrix(np.array(rows)), b_ub=np.array(rhs), bounds=bounds_, method="highs")
        if res.status != 0:
            raise RuntimeError(f"the cut relaxation did not solve: {res.message}")
        best = max(best, float(res.fun))
        if deadline is not None and time.perf_counter() > deadline:
            break
        x, y, z = res.x[:E], res.x[E:E + n], res.x[E + n:]
        sink = n
        added = 0
        for with_z in (False, True):
            cap: dict[tuple[int, int], int] = {}
            for (u, w), xe in zip(edges, x):
                c = int(xe * SCALE)
                cap[(u, w)] = cap.get((u, w), 0) + c
                cap[(w, u)] = cap.get((w, u), 0) + c
            for st in set(g.starts):
                cap[(st, sink)] = 4 * SCALE * (E + n)
            if with_z:
                for v in range(n):
                    if not is_start[v]:
                        cap[(v, sink)] = cap.get((v, sink), 0) + int(z[v] * SCALE)
            cuts = _min_cuts(n + 1, cap, [v for v in range(n) if not is_start[v]], sink)
            for v, (value, inX) in cuts.items():
                need = (2.0 if with_z else 1.0) * y[v]
                if need < 1e-6 or value >= (need - 1e-3) * SCALE:
                    continue
                X = np.flatnonzero(inX[:n])
                key = (with_z, v, tuple(X))
                if key in seen_cuts:
                    continue
                seen_cuts.add(key)
                row = np.zeros(E + 2 * n)
                for i, (u, w) in enumerate(edges):
                    if inX[u] != inX[w]:
                        row[i] = -1.0
                if with_z:
                    row[E + n + X] = -1.0
                row[E + v] = 2.0 if with_z else 1.0
                rows.append(row)
                rhs.append(0.0)
                added += 1
        if added == 0:
            break
    return max(0, int(np.ceil(best / movers - 1e-6)))
