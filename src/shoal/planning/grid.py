"""Legs on a grid: the paper's ant colony with pheromone on nodes, and its exact oracle.

The map is discretised into an 8-connected grid of nodes over the free water (paper 3.1); each
mission point is joined to the grid nodes around it. ``grid-aco`` lets a colony of ants with a
taboo list walk from one mission point to the other, choosing the next node j with probability
proportional to tau_j^alpha * eta_j^beta (paper eq. 1 with the pheromone on nodes), and updates
tau <- (1 - rho) tau + sum_k dtau_k with dtau_k = Q / L_k on the nodes ant k crossed (eq. 2).
``grid-astar`` gives the exact shortest path on the same grid (Dijkstra from every mission point,
which settles each node exactly as A* with a consistent heuristic would). Both walks are then
smoothed by line of sight, which only shortens them and keeps them in the free water.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from ..compiling import inner_kernel
from ..config import GridSettings
from ..geometry import FreeSpace
from .legs import JOINED, Legs, graph_legs

__all__ = [
    "EIGHT_NEIGHBOURS",
    "SIXTEEN_NEIGHBOURS",
    "Grid",
    "GridWalk",
    "build_grid",
    "grid_aco_legs",
    "grid_astar_legs",
    "smooth_path",
]

FloatArray = NDArray[np.float64]

# The heuristic of the bounded rule is 1 / (detour + floor): the floor keeps the straight step
# towards the goal from being infinitely attractive.
_DETOUR_FLOOR = 0.03
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Grid:
    """An undirected graph of free grid nodes; nodes ``0..n_points-1`` are the mission points.

    ``indptr``, ``indices``, ``weights`` are the adjacency in CSR form (each edge both ways).
    """

    nodes: FloatArray
    indptr: IntArray
    indices: IntArray
    weights: FloatArray
    n_points: int
    spacing: float

    @property
    def edges(self) -> tuple[IntArray, IntArray, FloatArray]:
        """Each edge once, as (rows, cols, weights) with rows < cols."""
        rows = np.repeat(np.arange(len(self.nodes)), np.diff(self.indptr))
        keep = rows < self.indices
        return rows[keep], self.indices[keep], self.weights[keep]


#: Lattice steps (di, dj) of an 8-connected grid, each edge once; a 16-connected grid adds the
#: knight's moves, whose headings fill the gaps between the 45-degree ones.
EIGHT_NEIGHBOURS = ((1, 0), (0, 1), (1, 1), (1, -1))
SIXTEEN_NEIGHBOURS = (*EIGHT_NEIGHBOURS, (2, 1), (1, 2), (2, -1), (1, -2))


def build_grid(
    free: FreeSpace,
    points: FloatArray,
    spacing: float,
    steps: tuple[tuple[int, int], ...] = EIGHT_NEIGHBOURS,
) -> Grid:
    """Discretise the free water into a grid with node spacing ``spacing``.

    A node exists where the free water is; an edge joins two nodes one lattice step of
    ``steps`` apart (by default the 8 neighbours, diagonals included) when the segment between
    them lies in the free water. Each mission point is joined to the grid nodes within 1.5
    spacings that it sees.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    x0, y0, x1, y1 = free.box
    nx = int(np.floor((x1 - x0) / spacing + 1e-9)) + 1
    ny = int(np.floor((y1 - y0) / spacing + 1e-9)) + 1
    # Centre the lattice in the box so the margins on both sides are equal.
    ox = x0 + 0.5 * ((x1 - x0) - (nx - 1) * spacing)
    oy = y0 + 0.5 * ((y1 - y0) - (ny - 1) * spacing)
    gx, gy = np.meshgrid(ox + spacing * np.arange(nx), oy + spacing * np.arange(ny), indexing="ij")
    lattice = np.stack([gx.ravel(), gy.ravel()], axis=1)
    free_mask = free.contains_points(lattice)
    index = np.full(nx * ny, -1, dtype=np.int64)
    index[free_mask] = len(points) + np.arange(int(free_mask.sum()))
    nodes = np.concatenate([points, lattice[free_mask]])
    cell = np.arange(nx * ny).reshape(nx, ny)

    rows, cols = [], []
    for di, dj in steps:
        # (ends clamped at 0: a lattice one or two nodes across has no such step, where an
        # end of 0 read as "to the end" paired every node with none)
        a = cell[max(0, -di) : max(0, nx - max(0, di)), max(0, -dj) : max(0, ny - max(0, dj))]
        b = cell[max(0, di) : max(0, nx + min(0, di)), max(0, dj) : max(0, ny + min(0, dj))]
        a, b = a.ravel(), b.ravel()
        both = free_mask[a] & free_mask[b]
        rows.append(index[a[both]])
        cols.append(index[b[both]])
    # Mission points: joined to the nearby nodes they see.
    reach = 1.5 * spacing
    for p, point in enumerate(points):
        near = np.flatnonzero(np.hypot(*(nodes[len(points) :] - point).T) <= reach) + len(points)
        rows.append(np.full(len(near), p, dtype=np.int64))
        cols.append(near)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    visible = free.segments_free(nodes[r], nodes[c])
    r, c = r[visible], c[visible]
    w = np.maximum(np.hypot(*(nodes[r] - nodes[c]).T), JOINED)
    # CSR, both directions
    both_r = np.concatenate([r, c])
    both_c = np.concatenate([c, r])
    both_w = np.concatenate([w, w])
    order = np.lexsort((both_c, both_r))
    both_r, both_c, both_w = both_r[order], both_c[order], both_w[order]
    indptr = np.zeros(len(nodes) + 1, dtype=np.int64)
    np.add.at(indptr, both_r + 1, 1)
    return Grid(
        nodes=nodes,
        indptr=np.cumsum(indptr),
        indices=both_c.astype(np.int64),
        weights=both_w,
        n_points=len(points),
        spacing=float(spacing),
    )


def smooth_path(path: FloatArray, free: FreeSpace) -> FloatArray:
    """Line-of-sight smoothing: from each kept point, jump to the farthest point it sees.

    The result keeps the end points, lies in the free water, and is never longer than ``path``
    (each jump replaces a stretch of the path by a straight segment).
    """
    path = np.asarray(path, dtype=float)
    if len(path) <= 2:
        return path.copy()
    kept = [0]
    i = 0
    while i < len(path) - 1:
        later = np.arange(i + 1, len(path))
        seen = free.segments_free(np.repeat(path[i : i + 1], len(later), axis=0), path[later])
        i = int(later[np.flatnonzero(seen)[-1]]) if seen.any() else i + 1
        kept.append(i)
    return path[kept].copy()


def _path_length(path: FloatArray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


@dataclass(frozen=True)
class GridWalk:
    """The result of one leg's colony: the best walk and the colony's history."""

    nodes: IntArray
    length: float
    best_history: FloatArray
    mean_history: FloatArray


def grid_astar_legs(grid: Grid, free: FreeSpace) -> tuple[Legs, FloatArray]:
    """Exact grid-shortest legs, smoothed by line of sight.

    Returns the smoothed legs and the matrix of exact grid lengths (before smoothing).
    """
    rows, cols, weights = grid.edges
    exact = graph_legs(grid.nodes, rows, cols, weights, grid.n_points)
    return _smoothed(exact, free, grid.n_points), exact.lengths


def _smoothed(raw: Legs, free: FreeSpace, n: int) -> Legs:
    paths: dict[tuple[int, int], FloatArray] = {}
    lengths = np.full((n, n), np.inf)
    np.fill_diagonal(lengths, 0.0)
    for i in range(n):
        for j in range(i + 1, n):
            if np.isfinite(raw.lengths[i, j]):
                paths[i, j] = smooth_path(raw.path(i, j), free)
                lengths[i, j] = lengths[j, i] = _path_length(paths[i, j])
    return _legs_from_paths(lengths, paths)


def _legs_from_paths(lengths: FloatArray, paths: dict[tuple[int, int], FloatArray]) -> Legs:
    def path(i: int, j: int) -> FloatArray:
        if i == j:
            raise ValueError("a leg joins two different points")
        if (i, j) in paths:
            return paths[i, j].copy()
        if (j, i) in paths:
            return paths[j, i][::-1].copy()
        raise ValueError(f"no path from point {i} to point {j}")

    return Legs(lengths=lengths, path=path)


# ---------------------------------------------------------------------------------------------
# The colony on the grid (compiled)


class Adjacency(NamedTuple):
    """A grid's edges in CSR form, as the walks' kernel takes them: node i's edges are
    ``indptr[i]..indptr[i + 1]`` of ``indices`` (the node each reaches) and ``weights`` (its
    length)."""

    indptr: IntArray
    indices: IntArray
    weights: FloatArray


class AntRule(NamedTuple):
    """How an ant picks its next node j from i: with weight tau_j^alpha (``attraction``, per
    node) times eta^beta, where eta is the inverse of ``heuristic_excess`` (per edge); and
    whether each walk is shortcut on the grid once it arrives."""

    attraction: FloatArray
    heuristic_excess: FloatArray
    beta: float
    shortcut: bool


class AntWalks(NamedTuple):
    """The ants' walks, a row each (n_ants, max_steps + 1): the nodes, how many of them, and
    the walk's length (inf: the ant never arrived)."""

    nodes: IntArray
    sizes: IntArray
    lengths: FloatArray


class Taboo(NamedTuple):
    """The walks' work space, a value per node: the last ant that visited it (``stamp``, an
    ant's mark being the iteration's base plus its index, so it is never cleared) and its
    place in the walk being shortcut (``position``, -1 between walks)."""

    stamp: IntArray
    position: IntArray


@numba.njit(cache=True)
def _walk_all(
    adjacency: Adjacency,
    source: int,
    goal: int,
    uniforms: FloatArray,
    rule: AntRule,
    taboo: Taboo,
    stamp_base: int,
    out: AntWalks,
) -> None:  # pragma: no cover - compiled
    """Every ant walks from ``source`` to ``goal`` with a taboo list (the ``taboo.stamp``
    array; ant k's mark ``stamp_base + k``), drawing its steps from its row of ``uniforms``
    (n_ants, max_steps), into ``out``.

    The weight of the step i -> j is ``rule.attraction[j] * excess(i, j)^-beta`` (paper eq. 1
    with the pheromone on nodes). Dead end: the ant steps back along its own walk (the dead
    end stays taboo); an ant back at the source with nowhere to go, or out of steps, fails
    (length inf). An ant that arrives has its walk shortcut (:func:`_shortcut`) where the rule
    says so, then measured along the grid's edges.
    """
    indptr, indices, weights = adjacency
    attraction, excess, beta = rule.attraction, rule.heuristic_excess, rule.beta
    stamp = taboo.stamp
    walks = out.nodes
    n_ants, max_steps = uniforms.shape
    for k in range(n_ants):
        mark = stamp_base + k
        size = 1
        walks[k, 0] = source
        stamp[source] = mark
        step = 0
        while walks[k, size - 1] != goal and step < max_steps and size > 0:
            current = walks[k, size - 1]
            total = 0.0
            for e in range(indptr[current], indptr[current + 1]):
                j = indices[e]
                if stamp[j] != mark:
                    total += attraction[j] * excess[e] ** -beta
            if total <= 0.0:
                size -= 1  # dead end: back one node; it stays in the taboo list
                step += 1
                continue
            threshold = uniforms[k, step] * total
            running = 0.0
            chosen = -1
            for e in range(indptr[current], indptr[current + 1]):
                j = indices[e]
                if stamp[j] != mark:
                    running += attraction[j] * excess[e] ** -beta
                    chosen = j
                    if running >= threshold:
                        break
            walks[k, size] = chosen
            size += 1
            stamp[chosen] = mark
            step += 1
        if size == 0 or walks[k, size - 1] != goal:
            out.sizes[k] = 0
            out.lengths[k] = np.inf
            continue
        if rule.shortcut:
            size = _shortcut(walks[k], size, indptr, indices, taboo.position)
        total_length = 0.0
        for p in range(size - 1):
            a, b = walks[k, p], walks[k, p + 1]
            for e in range(indptr[a], indptr[a + 1]):
                if indices[e] == b:
                    total_length += weights[e]
                    break
        out.sizes[k] = size
        out.lengths[k] = total_length


@inner_kernel
def _shortcut(
    walk: IntArray, size: int, indptr: IntArray, indices: IntArray, position: IntArray
) -> int:  # pragma: no cover - compiled
    """The first ``size`` nodes of ``walk`` shortcut in place: from each node, a jump to the
    latest node of the walk that neighbours it. Returns the new size; ``position`` (each
    node's place in the walk, -1 elsewhere) is left all -1 again."""
    for p in range(size):
        position[walk[p]] = p
    out = 1
    p = 0
    while p < size - 1:
        here = walk[p]
        best = p + 1
        for e in range(indptr[here], indptr[here + 1]):
            q = position[indices[e]]
            if q > best:
                best = q
        # positions of the skipped nodes are cleared as they are passed over
        for skipped in range(p + 1, best):
            position[walk[skipped]] = -1
        position[here] = -1
        walk[out] = walk[best]
        out += 1
        p = best
    position[walk[size - 1]] = -1
    return out


def grid_colony(
    grid: Grid, source: int, goal: int, settings: GridSettings, rng: np.random.Generator
) -> GridWalk:
    """Run one leg's colony from mission point ``source`` to mission point ``goal``.

    ``settings.rule == "paper"``: eta_j = 1 / (distance from j to the goal), every ant that
    arrives deposits Q / L_k on its nodes, tau(0) = 1 everywhere.
    ``"bounded"``: eta is the inverse of the detour a step makes (its length plus the drop of the
    straight-line distance to the goal, plus 0.03 grid step), walks are shortcut on the
    grid, only the iteration's best walk deposits (the best so far every fifth iteration), and
    tau stays in MAX-MIN bounds [tau_max / (2 n_walk), tau_max], tau_max = Q / (rho L_best).
    """
    n_nodes = len(grid.nodes)
    goal_xy = grid.nodes[goal]
    to_goal = np.hypot(*(grid.nodes - goal_xy).T)
    rows = np.repeat(np.arange(n_nodes), np.diff(grid.indptr))
    if settings.rule == "paper":
        excess = to_goal[grid.indices] + 0.01 * grid.spacing
    else:
        detour = grid.weights + to_goal[grid.indices] - to_goal[rows]
        excess = np.maximum(detour, 0.0) / grid.spacing + _DETOUR_FLOOR
    excess = np.ascontiguousarray(excess)
    bounded = settings.rule == "bounded"
    pheromone = np.ones(n_nodes)
    max_steps = 2 * n_nodes
    n_ants = settings.ants
    stamp = np.full(n_nodes, -1, dtype=np.int64)
    position = np.full(n_nodes, -1, dtype=np.int64)
    walks = np.empty((n_ants, max_steps + 1), dtype=np.int64)
    sizes = np.zeros(n_ants, dtype=np.int64)
    lengths = np.zeros(n_ants)
    adjacency = Adjacency(grid.indptr, grid.indices, grid.weights)
    taboo, ants = Taboo(stamp, position), AntWalks(walks, sizes, lengths)
    best_nodes = np.zeros(0, dtype=np.int64)
    best_length = np.inf
    best_history, mean_history = [], []
    rho, q = settings.evaporation_rate, settings.deposit
    for iteration in range(settings.iterations):
        uniforms = rng.random((n_ants, max_steps))
        attraction = pheromone**settings.pheromone_weight
        rule = AntRule(attraction, excess, settings.heuristic_weight, bounded)
        _walk_all(adjacency, source, goal, uniforms, rule, taboo, iteration * n_ants, ants)
        arrived = np.isfinite(lengths)
        k_best = int(np.argmin(lengths))
        if lengths[k_best] < best_length:
            best_length = float(lengths[k_best])
            best_nodes = walks[k_best, : sizes[k_best]].copy()
        best_history.append(best_length)
        mean_history.append(float(lengths[arrived].mean()) if arrived.any() else np.inf)
        pheromone *= 1.0 - rho
        if not arrived.any():
            continue
        if bounded:
            if (iteration + 1) % 5 == 0:
                pheromone[best_nodes] += q / best_length
            else:
                pheromone[walks[k_best, : sizes[k_best]]] += q / lengths[k_best]
            tau_max = q / (rho * best_length)
            np.clip(pheromone, tau_max / (2.0 * len(best_nodes)), tau_max, out=pheromone)
        else:
            for k in np.flatnonzero(arrived):
                pheromone[walks[k, : sizes[k]]] += q / lengths[k]
    return GridWalk(best_nodes, best_length, np.asarray(best_history), np.asarray(mean_history))


def grid_aco_legs(
    grid: Grid, free: FreeSpace, settings: GridSettings, rng: np.random.Generator
) -> tuple[Legs, FloatArray, dict[tuple[int, int], GridWalk]]:
    """Legs found by one colony per pair of mission points, smoothed by line of sight.

    Returns the smoothed legs, the matrix of grid walk lengths (before smoothing) and each
    leg's colony result.
    """
    n = grid.n_points
    raw = np.full((n, n), np.inf)
    np.fill_diagonal(raw, 0.0)
    lengths = raw.copy()
    paths: dict[tuple[int, int], FloatArray] = {}
    colonies: dict[tuple[int, int], GridWalk] = {}
    for i in range(n):
        for j in range(i + 1, n):
            walk = grid_colony(grid, i, j, settings, rng)
            colonies[i, j] = walk
            if not np.isfinite(walk.length):
                continue
            raw[i, j] = raw[j, i] = walk.length
            paths[i, j] = smooth_path(grid.nodes[walk.nodes], free)
            lengths[i, j] = lengths[j, i] = _path_length(paths[i, j])
    return _legs_from_paths(lengths, paths), raw, colonies
