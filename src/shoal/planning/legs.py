"""Legs: the shortest collision-free path between every pair of mission points.

``visibility`` is exact for a point in the plane with polygonal obstacles: a shortest path bends
only at convex corners of the (inflated) obstacles, so it lies on the visibility graph of those
corners and the mission points (Lozano-Pérez & Wesley, 1979). Only edges that are tangent to the
obstacles at both ends can be on a shortest path, which prunes most candidate edges before
shapely's vectorised ``covers`` checks the rest.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse
import shapely
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra
from shapely.geometry.polygon import orient

from ..geometry import FreeSpace

__all__ = ["Legs", "graph_legs", "visibility_legs"]

#: The weight of an edge between coincident nodes (sparse graphs drop zero weights).
JOINED = 1e-300

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Legs:
    """Shortest legs between mission points.

    Attributes
    ----------
    lengths : (n, n) array
        Length of the leg from point i to point j; ``inf`` where no path exists.
    path : callable
        ``path(i, j)`` gives the leg from point i to point j as a ``(k, 2)`` polyline whose first
        row is point i and last row point j.
    """

    lengths: FloatArray
    path: Callable[[int, int], FloatArray]


def _reflex_corners(region: object) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Corners of the free region where it bends away from the free water (angle > 180°).

    Returns the corners and, for each, its previous and next vertex along its ring.
    """
    corners, before, after = [], [], []
    for part in shapely.get_parts(region):
        part = orient(part, sign=1.0)  # exterior counter-clockwise, holes clockwise
        for ring in [part.exterior, *part.interiors]:
            xy = np.asarray(ring.coords)[:-1]
            if len(xy) < 3:
                continue
            prev, nxt = np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0)
            u, v = xy - prev, nxt - xy
            turn = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
            # The free water is on the left of every ring: a right turn is a reflex corner.
            keep = turn < 0
            corners.append(xy[keep])
            before.append(prev[keep])
            after.append(nxt[keep])
    if not corners:
        empty = np.zeros((0, 2))
        return empty, empty, empty
    return np.concatenate(corners), np.concatenate(before), np.concatenate(after)


def _cross(origin: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """z of (a - origin) x (b - origin), broadcast."""
    return (a[..., 0] - origin[..., 0]) * (b[..., 1] - origin[..., 1]) - (
        a[..., 1] - origin[..., 1]
    ) * (b[..., 0] - origin[..., 0])


def _tangent_candidates(
    nodes: FloatArray, n_free: int, before: FloatArray, after: FloatArray
) -> tuple[IntArray, IntArray]:
    """Pairs (i < j) whose segment is tangent to the obstacles at every corner end.

    Nodes ``0..n_free-1`` are mission points (no tangency needed); the rest are corners with
    ring neighbours ``before`` and ``after``. A segment a-b that enters the obstacle at corner a,
    i.e. has the two ring neighbours of a on opposite sides, cannot be on a shortest path.
    """
    n = len(nodes)
    corner_before = np.concatenate([np.zeros((n_free, 2)), before])
    corner_after = np.concatenate([np.zeros((n_free, 2)), after])
    is_corner = np.arange(n) >= n_free
    rows, cols = [], []
    chunk = max(1, 2_000_000 // max(n, 1))
    for start in range(0, n, chunk):
        i = np.arange(start, min(n, start + chunk))
        a = nodes[i][:, None, :]
        b = nodes[None, :, :]
        # tangent at a: both ring neighbours of a on one side of the line a-b
        at_a = (
            _cross(a, b, corner_before[i][:, None, :]) * _cross(a, b, corner_after[i][:, None, :])
            >= 0
        )
        at_a |= ~is_corner[i][:, None]
        at_b = _cross(b, a, corner_before[None, :, :]) * _cross(b, a, corner_after[None, :, :]) >= 0
        at_b |= ~is_corner[None, :]
        keep = at_a & at_b & (np.arange(n)[None, :] > i[:, None])
        r, c = np.nonzero(keep)
        rows.append(i[r])
        cols.append(c)
    return np.concatenate(rows), np.concatenate(cols)


def graph_legs(
    nodes: FloatArray, rows: IntArray, cols: IntArray, weights: FloatArray, n_points: int
) -> Legs:
    """Shortest legs between the first ``n_points`` nodes of an undirected weighted graph."""
    n = len(nodes)
    graph = scipy.sparse.coo_matrix((weights, (rows, cols)), shape=(n, n)).tocsr()
    distances, predecessors = dijkstra(
        graph, directed=False, indices=np.arange(n_points), return_predecessors=True
    )
    lengths = np.ascontiguousarray(distances[:, :n_points])
    lengths = np.minimum(lengths, lengths.T)  # symmetric up to rounding
    # coincident nodes are joined by edges of weight JOINED (a zero would read as no edge):
    # a path of them, n at most, is no length at all
    lengths[lengths <= n * JOINED] = 0.0

    def path(i: int, j: int) -> FloatArray:
        if not np.isfinite(lengths[i, j]):
            raise ValueError(f"no path from point {i} to point {j}")
        chain = [j]
        while chain[-1] != i:
            chain.append(int(predecessors[i, chain[-1]]))
        return nodes[chain[::-1]].copy()

    return Legs(lengths=lengths, path=path)


def visibility_legs(free: FreeSpace, points: FloatArray) -> Legs:
    """Exact Euclidean shortest legs between ``points`` around the inflated obstacles.

    Parameters
    ----------
    free : FreeSpace
        The free water (walls and obstacles already inflated by the clearance).
    points : (n, 2) array
        The mission points, all inside the free water.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    corners, before, after = _reflex_corners(free.region)
    nodes = np.concatenate([points, corners])
    rows, cols = _tangent_candidates(nodes, len(points), before, after)
    visible = free.segments_free(nodes[rows], nodes[cols])
    rows, cols = rows[visible], cols[visible]
    weights = np.hypot(*(nodes[rows] - nodes[cols]).T)
    # A zero weight would read as "no edge" in a sparse matrix: keep coincident nodes joined.
    weights = np.maximum(weights, JOINED)
    return graph_legs(nodes, rows, cols, weights, len(points))
