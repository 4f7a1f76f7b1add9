"""Lower bounds on the best tour, for missions too large for the exact optimum.

* Symmetric costs: the Held-Karp bound, the best 1-tree under node penalties pi found by
  subgradient ascent (Held & Karp 1970, 1971; the step rule of Held, Wolfe & Crowder 1974).
  A 1-tree is a spanning tree of the points other than 0 plus the two cheapest edges at 0;
  every tour is a 1-tree in which each point has degree 2, so with costs d_ij + pi_i + pi_j
  every tour's cost exceeds the cheapest 1-tree's by 2 sum(pi): w(pi) = L(T_pi) - 2 sum(pi)
  is a lower bound for every pi, and its subgradient is (degree_i - 2).
* Asymmetric costs: the assignment bound, each point given one successor at least cost with no
  two the same (a tour is such an assignment; ``scipy.optimize.linear_sum_assignment``).

An open path from point 0 is bounded through the same extra point as the colonies use
(:func:`shoal.planning.order.open_to_closed`), less the M every tour through it pays.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from ..compiling import inner_kernel
from .order import open_path_penalty, open_to_closed

__all__ = ["assignment_bound", "held_karp_bound", "tour_lower_bound"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Subgradient iterations of the Held-Karp bound.
ASCENT_ITERATIONS = 300


@inner_kernel
def _one_tree(costs: FloatArray, degree: IntArray) -> float:  # pragma: no cover - compiled
    """The cheapest 1-tree's cost (Prim's tree on points 1..n-1, O(n^2), plus the two cheapest
    edges at 0), and each point's degree in it into ``degree``."""
    n = costs.shape[0]
    degree[:] = 0
    in_tree = np.zeros(n, dtype=np.bool_)
    best = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    total = 0.0
    best[1] = 0.0
    for _ in range(n - 1):
        u, low = -1, np.inf
        for j in range(1, n):
            if not in_tree[j] and best[j] < low:
                u, low = j, best[j]
        if u < 0:  # not connected
            return np.inf
        in_tree[u] = True
        total += low
        if parent[u] >= 0:
            degree[u] += 1
            degree[parent[u]] += 1
        for j in range(1, n):
            if not in_tree[j] and costs[u, j] < best[j]:
                best[j] = costs[u, j]
                parent[j] = u
    first, second, a, b = np.inf, np.inf, -1, -1
    for j in range(1, n):
        c = costs[0, j]
        if c < first:
            second, b = first, a
            first, a = c, j
        elif c < second:
            second, b = c, j
    if b < 0:
        return np.inf
    degree[0] = 2
    degree[a] += 1
    degree[b] += 1
    return total + first + second


@numba.njit(cache=True)
def _ascent(costs: FloatArray, upper: float, iterations: int) -> float:  # pragma: no cover
    """The best w(pi) found by subgradient ascent with Polyak's step towards ``upper``."""
    n = costs.shape[0]
    penalty = np.zeros(n)
    degree = np.zeros(n, dtype=np.int64)
    shifted = costs.copy()
    best = -np.inf
    scale = 2.0
    since = 0
    for _ in range(iterations):
        for i in range(n):
            for j in range(n):
                shifted[i, j] = costs[i, j] + penalty[i] + penalty[j]
        value = _one_tree(shifted, degree) - 2.0 * penalty.sum()
        if best == -np.inf or value > best + 1e-12 * abs(best):
            best, since = value, 0
        else:
            since += 1
            if since >= 10:  # no progress: smaller steps
                scale, since = 0.5 * scale, 0
        norm = 0.0
        for i in range(n):
            norm += (degree[i] - 2) ** 2
        if norm == 0.0:  # the 1-tree is a tour: the bound is exact
            return float(value)
        step = scale * max(upper - value, 1e-9 * abs(upper)) / norm
        for i in range(n):
            penalty[i] += step * (degree[i] - 2)
        if scale < 1e-6:
            break
    return best


def held_karp_bound(
    lengths: FloatArray, upper: float, iterations: int = ASCENT_ITERATIONS
) -> float:
    """The Held-Karp (1-tree) lower bound of the closed tour on the symmetric ``lengths``;
    ``upper``, a tour's length, sets the ascent's steps."""
    costs = np.ascontiguousarray(lengths, dtype=float)
    if len(costs) < 3:
        return float(2 * costs[0, -1]) if len(costs) == 2 else 0.0
    return float(_ascent(costs, float(upper), iterations))


def assignment_bound(costs: FloatArray) -> float:
    """The assignment lower bound of the closed tour on ``costs`` (any matrix)."""
    from scipy.optimize import linear_sum_assignment  # here: scipy.optimize is 0.5 s to import

    matrix = np.array(costs, dtype=float)
    finite = matrix[np.isfinite(matrix)]
    big = 2.0 * (np.abs(finite).sum() + 1.0)  # no point its own successor, no infinite edge
    matrix[~np.isfinite(matrix)] = big
    np.fill_diagonal(matrix, big)
    rows, cols = linear_sum_assignment(matrix)
    return float(matrix[rows, cols].sum())


def tour_lower_bound(
    lengths: FloatArray, closed: bool, upper: float, symmetric: bool
) -> tuple[float, str]:
    """A lower bound on the best tour (or open path from 0) and its name: Held-Karp's for
    symmetric costs, the assignment bound otherwise; ``upper`` is a tour's cost."""
    matrix = open_to_closed(np.asarray(lengths, dtype=float), closed, symmetric)
    extra = 0.0 if closed else open_path_penalty(lengths)
    if symmetric:
        return held_karp_bound(matrix, upper + extra) - extra, "Held-Karp 1-tree"
    return assignment_bound(matrix) - extra, "assignment"
