"""Legs priced in time: the fastest path between mission points through a current.

The free water is a 16-connected grid (:data:`~shoal.planning.grid.SIXTEEN_NEIGHBOURS`: with the
knight's moves a grid path's heading is never more than 13.3 degrees off a straight line's).
Each edge a -> b costs the time to swim it at the leader's cruise speed V through the water,
the integral of ds / g along it with g = c . d + sqrt(V^2 - |c x d|^2) the ground speed
(:mod:`shoal.currents.travel`; no edge where g <= 0), so a -> b and b -> a differ. Dijkstra
from every mission point on the directed graph gives the fastest grid paths; each is then
smoothed by line of sight under the same cost: a stretch is replaced by a straight segment
only if the segment is in the free water and no slower (so smoothing never makes a leg slower,
and in a uniform current, where the straight line is fastest, it gives the straight line).

Plans are made on the field at t = 0 (a tide's factor is 1 there: its mean).

References
----------
.. [1] B. Garau, A. Alvarez, G. Oliver, "Path planning of autonomous underwater vehicles in
   current fields with complex spatial variability: an A* approach", IEEE ICRA 2005.
.. [2] M. Soulignac, "Feasible and optimal path planning in strong current fields", IEEE
   Trans. Robotics 27(1), 2011.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..currents import CurrentField, UniformCurrent, segment_times
from ..geometry import FreeSpace
from .grid import SIXTEEN_NEIGHBOURS, build_grid
from .legs import Legs

__all__ = ["TimeLegs", "smooth_in_time", "time_legs"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

STILL_WATER = UniformCurrent((0.0, 0.0))


@dataclass(frozen=True)
class TimeLegs:
    """The fastest legs: ``legs.lengths[i, j]`` is the time (s) from point i to point j, and
    ``legs.path(i, j)`` its polyline; ``lengths`` the polylines' lengths; ``grid_times`` the
    grid paths' times before smoothing."""

    legs: Legs
    lengths: FloatArray
    grid_times: FloatArray


def _edge_times(
    nodes: FloatArray,
    rows: IntArray,
    cols: IntArray,
    field: CurrentField,
    speed: float,
    step: float,
) -> scipy.sparse.csr_matrix:
    """The directed graph of edge times, both ways of every undirected edge (inf dropped)."""
    a = np.concatenate([rows, cols])
    b = np.concatenate([cols, rows])
    times = segment_times(field, nodes[a], nodes[b], speed, step)
    # coincident nodes: a zero weight would read as no edge
    times = np.maximum(times, 1e-300)
    keep = np.isfinite(times)
    n = len(nodes)
    return scipy.sparse.coo_matrix((times[keep], (a[keep], b[keep])), shape=(n, n)).tocsr()


def smooth_in_time(
    path: FloatArray, free: FreeSpace, field: CurrentField, speed: float, step: float
) -> FloatArray:
    """Line-of-sight smoothing under the time cost: from each kept point, jump to the farthest
    later point that it sees and that a straight segment reaches no later than the path does.

    The result keeps the end points, lies in the free water, and is never slower than ``path``.
    """
    path = np.asarray(path, dtype=float)
    if len(path) <= 2:
        return path.copy()
    along = np.concatenate(
        [[0.0], np.cumsum(segment_times(field, path[:-1], path[1:], speed, step))]
    )
    kept = [0]
    i = 0
    while i < len(path) - 1:
        later = np.arange(i + 1, len(path))
        origin = np.repeat(path[i : i + 1], len(later), axis=0)
        direct = segment_times(field, origin, path[later], speed, step)
        faster = direct <= (along[later] - along[i]) * (1.0 + 1e-12)
        good = faster & free.segments_free(origin, path[later])
        good[0] = True  # the path's own next segment
        i = int(later[np.flatnonzero(good)[-1]])
        kept.append(i)
    return path[kept].copy()


def time_legs(
    free: FreeSpace,
    points: FloatArray,
    spacing: float,
    field: CurrentField | None,
    speed: float,
) -> TimeLegs:
    """The fastest legs between every ordered pair of ``points`` (see the module).

    Parameters
    ----------
    free : FreeSpace
    points : (n, 2)
        The mission points.
    spacing : float
        The grid's node spacing; segment times are integrated on pieces of half of it.
    field : CurrentField or None
        The current (None: still water).
    speed : float
        V, the leader's cruise speed through the water.
    """
    field = field if field is not None else STILL_WATER
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(points)
    step = 0.5 * spacing
    grid = build_grid(free, points, spacing, SIXTEEN_NEIGHBOURS)
    rows, cols, _ = grid.edges
    graph = _edge_times(grid.nodes, rows, cols, field, speed, step)
    grid_times, predecessors = dijkstra(
        graph, directed=True, indices=np.arange(n), return_predecessors=True
    )
    grid_times = np.ascontiguousarray(grid_times[:, :n])
    times = np.full((n, n), np.inf)
    lengths = np.full((n, n), np.inf)
    np.fill_diagonal(times, 0.0)
    np.fill_diagonal(lengths, 0.0)
    paths: dict[tuple[int, int], FloatArray] = {}
    for i in range(n):
        for j in range(n):
            if i == j or not np.isfinite(grid_times[i, j]):
                continue
            chain = [j]
            while chain[-1] != i:
                chain.append(int(predecessors[i, chain[-1]]))
            smooth = smooth_in_time(grid.nodes[chain[::-1]], free, field, speed, step)
            paths[i, j] = smooth
            times[i, j] = float(segment_times(field, smooth[:-1], smooth[1:], speed, step).sum())
            lengths[i, j] = float(np.hypot(*np.diff(smooth, axis=0).T).sum())

    def path(i: int, j: int) -> FloatArray:
        if (i, j) not in paths:
            raise ValueError(f"no path from point {i} to point {j}")
        return paths[i, j].copy()

    return TimeLegs(Legs(lengths=times, path=path), lengths, grid_times)
