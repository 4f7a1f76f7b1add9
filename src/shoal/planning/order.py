"""Ordering the targets: the tour through the mission points on the matrix of leg lengths.

Three ant colonies (the paper's Ant System, Ant Colony System and MAX-MIN Ant System), each with
optional 2-opt local search, and two baselines: Held-Karp dynamic programming (exact) and nearest
neighbour. All work on a matrix ``lengths`` of leg costs, ``lengths[i, j]`` from point i to
point j; point 0 is the start. An open path (no return to the start) is solved as a closed tour
through one extra point. On an asymmetric matrix (legs priced in time through a current) the
colonies lay pheromone on directed edges and improve tours by Or-opt, which moves segments
without reversing them (2-opt reverses a stretch of the tour, which changes its cost when the
two directions differ); Held-Karp is directed as it stands.

The colonies' inner loops are compiled with numba; every random number comes from the caller's
``numpy.random.Generator``, drawn in blocks and handed to the compiled code, so a seed gives the
same tour bit for bit.

References
----------
.. [1] M. Dorigo, V. Maniezzo, A. Colorni, "Ant System: optimization by a colony of cooperating
   agents", IEEE Trans. SMC-B 26(1), 1996 (the rule of paper eq. 1-2).
.. [2] M. Dorigo, L. M. Gambardella, "Ant Colony System: a cooperative learning approach to the
   traveling salesman problem", IEEE Trans. Evol. Comput. 1(1), 1997.
.. [3] T. Stützle, H. H. Hoos, "MAX-MIN Ant System", Future Gener. Comput. Syst. 16(8), 2000.
.. [4] M. Held, R. M. Karp, "A dynamic programming approach to sequencing problems",
   J. SIAM 10(1), 1962.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
from numpy.typing import NDArray

from ..compiling import inner_kernel
from ..config import EXACT_MAX_POINTS, ColonySettings
from ..errors import ScenarioError

__all__ = [
    "ORDER_METHODS",
    "TourOrder",
    "exact_order",
    "is_symmetric",
    "nearest_order",
    "open_path_penalty",
    "open_to_closed",
    "or_opt",
    "order_tour",
    "tour_length",
    "two_and_or_opt",
    "two_opt",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The largest number of points Held-Karp is allowed (2^(n-1) * n^2 work, 2^(n-1) * n memory).


@dataclass(frozen=True)
class TourOrder:
    """An order of the mission points and how it was found.

    Attributes
    ----------
    order : ndarray of int
        Point indices starting with 0; a closed tour ends with 0 again.
    length : float
        Total length of the tour (or open path) on the leg-length matrix.
    best_history, mean_history : ndarray of float
        Per colony iteration: the best length found so far, and the mean length of that
        iteration's ants (paper Fig. 12 and 11). Empty for the non-colony methods.
    best_iteration : int
        The iteration (1-based) where the best tour was first found; 0 for the baselines.
    """

    order: IntArray
    length: float
    best_history: FloatArray
    mean_history: FloatArray
    best_iteration: int


class OrderMethod(Protocol):
    """How every order method is called."""

    def __call__(
        self, lengths: FloatArray, settings: ColonySettings, rng: np.random.Generator
    ) -> TourOrder: ...


# ---------------------------------------------------------------------------------------------
# Tours


def tour_length(tour: IntArray, lengths: FloatArray) -> float:
    """Length of the closed tour ``tour`` (a permutation; the closing edge is included)."""
    tour = np.asarray(tour)
    return float(lengths[tour, np.roll(tour, -1)].sum())


def is_symmetric(lengths: FloatArray) -> bool:
    """Whether ``lengths`` is the same both ways (to 1e-12 of its largest finite entry)."""
    finite = np.isfinite(lengths)
    if not np.array_equal(finite, finite.T):
        return False
    scale = float(np.max(np.abs(lengths[finite]), initial=0.0))
    return bool(np.all(np.abs(np.where(finite, lengths - lengths.T, 0.0)) <= 1e-12 * scale))


def open_path_penalty(lengths: FloatArray) -> float:
    """M of :func:`open_to_closed`: more than any open path's cost."""
    n = len(lengths)
    return float(n * np.max(lengths, initial=0.0, where=np.isfinite(lengths)) + 1.0)


def open_to_closed(lengths: FloatArray, closed: bool, symmetric: bool = True) -> FloatArray:
    """An open path from point 0 as a closed tour through one extra, dummy point.

    Symmetric: the dummy is at distance 0 from point 0 and at a large distance M from every
    other point: every tour pays M at least once, and exactly once only if it uses the edge
    (dummy, 0), so the best tour is the best open path from 0 plus M. Asymmetric: the same, but
    point 0 goes to the dummy for M too and only the dummy -> 0 direction is free: every tour
    enters the dummy once for M, and leaves it for 0 only towards point 0, so the best tour is
    the best open path from 0, closed by last -> dummy -> 0, plus M.
    """
    if closed:
        return lengths
    n = len(lengths)
    big = open_path_penalty(lengths)
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = lengths
    augmented[n, 1:n] = augmented[1:n, n] = big
    if not symmetric:
        augmented[0, n] = big
    return augmented


def _as_order(tour: IntArray, n_points: int, closed: bool, symmetric: bool = True) -> IntArray:
    """Rotate a closed tour to start at 0; for an open path drop the dummy point."""
    tour = np.asarray(tour, dtype=np.int64)
    start = int(np.flatnonzero(tour == 0)[0])
    tour = np.roll(tour, -start)
    if closed:
        return np.append(tour, 0).astype(np.int64)
    if symmetric and tour[1] == n_points:  # the dummy follows 0: walk the tour the other way
        tour = np.append(tour[:1], tour[1:][::-1])
    return np.asarray(tour[tour != n_points], dtype=np.int64)


def order_length(order: IntArray, lengths: FloatArray) -> float:
    """Length of ``order`` (as returned in :class:`TourOrder`) on ``lengths``."""
    order = np.asarray(order)
    return float(lengths[order[:-1], order[1:]].sum())


# ---------------------------------------------------------------------------------------------
# Baselines


def nearest_order(lengths: FloatArray, closed: bool = True) -> TourOrder:
    """Nearest neighbour from point 0: always go to the closest point not yet visited."""
    n = len(lengths)
    visited = np.zeros(n, dtype=bool)
    visited[0] = True
    order = [0]
    for _ in range(n - 1):
        row = np.where(visited, np.inf, lengths[order[-1]])
        nxt = int(np.argmin(row))
        visited[nxt] = True
        order.append(nxt)
    if closed:
        order.append(0)
    result = np.asarray(order, dtype=np.int64)
    empty = np.zeros(0)
    return TourOrder(result, order_length(result, lengths), empty, empty, 0)


@numba.njit(cache=True)
def _held_karp(lengths: FloatArray) -> tuple[float, IntArray]:  # pragma: no cover - compiled
    n = lengths.shape[0]
    m = n - 1  # points other than 0
    size = 1 << m
    cost = np.full((size, m), np.inf)
    parent = np.full((size, m), -1, dtype=np.int64)
    for j in range(m):
        cost[1 << j, j] = lengths[0, j + 1]
    for subset in range(1, size):
        for j in range(m):
            if not (subset >> j) & 1:
                continue
            here = cost[subset, j]
            if here == np.inf:
                continue
            for k in range(m):
                if (subset >> k) & 1:
                    continue
                nxt = subset | (1 << k)
                candidate = here + lengths[j + 1, k + 1]
                if candidate < cost[nxt, k]:
                    cost[nxt, k] = candidate
                    parent[nxt, k] = j
    full = size - 1
    best = np.inf
    last = -1
    for j in range(m):
        total = cost[full, j] + lengths[j + 1, 0]
        if total < best:
            best = total
            last = j
    order = np.zeros(n + 1, dtype=np.int64)
    subset = full
    for position in range(n - 1, 0, -1):
        order[position] = last + 1
        previous = parent[subset, last]
        subset ^= 1 << last
        last = previous
    return best, order


def exact_order(lengths: FloatArray, closed: bool = True) -> TourOrder:
    """The optimal order by Held-Karp dynamic programming [4]_ (at most 16 points).

    Raises
    ------
    ScenarioError
        If there are more than :data:`EXACT_MAX_POINTS` points.
    """
    n = len(lengths)
    if n > EXACT_MAX_POINTS:
        raise ScenarioError(
            f"planner.order: 'exact' handles at most {EXACT_MAX_POINTS} mission points, "
            f"got {n}; use 'mmas'"
        )
    empty = np.zeros(0)
    if n <= 2:
        order = np.array(list(range(n)) + [0] * closed, dtype=np.int64)
        return TourOrder(order, order_length(order, lengths), empty, empty, 0)
    symmetric = is_symmetric(lengths)
    matrix = open_to_closed(np.ascontiguousarray(lengths, dtype=float), closed, symmetric)
    _, tour = _held_karp(matrix)
    order = _as_order(tour[:-1], n, closed, symmetric)
    return TourOrder(order, order_length(order, lengths), empty, empty, 0)


# ---------------------------------------------------------------------------------------------
# Local search


@inner_kernel
def _reverse(tour: IntArray, position: IntArray, i: int, j: int) -> None:  # pragma: no cover
    """Reverse the circular stretch tour[i..j] (inclusive), keeping ``position`` in step."""
    n = tour.shape[0]
    length = (j - i) % n + 1
    for _ in range(length // 2):
        a, b = tour[i], tour[j]
        tour[i], tour[j] = b, a
        position[b], position[a] = i, j
        i = (i + 1) % n
        j = (j - 1) % n


@numba.njit(cache=True)
def _two_opt(tour: IntArray, lengths: FloatArray, neighbours: IntArray) -> None:  # pragma: no cover
    """First-improvement 2-opt with neighbour lists and don't-look bits, in place.

    A move removes edges (a, succ a) and (c, succ c) and adds (a, c) and (succ a, succ c);
    it is tried only for c among the nearest neighbours of a with d(a, c) < d(a, succ a)
    (and the mirror move with predecessors), the classic speed-ups of Bentley (1992).
    """
    n = tour.shape[0]
    if n < 4:
        return
    position = np.empty(n, dtype=np.int64)
    for i in range(n):
        position[tour[i]] = i
    dont_look = np.zeros(n, dtype=np.bool_)
    queue = np.empty(n, dtype=np.int64)
    for i in range(n):
        queue[i] = tour[i]
    head = 0
    count = n
    in_queue = np.ones(n, dtype=np.bool_)
    while count > 0:
        a = queue[head]
        head = (head + 1) % n
        count -= 1
        in_queue[a] = False
        if dont_look[a]:
            continue
        improved = False
        for direction in range(2):
            pa = position[a]
            if direction == 0:
                b = tour[(pa + 1) % n]
            else:
                b = tour[(pa - 1) % n]
            d_ab = lengths[a, b]
            for k in range(neighbours.shape[1]):
                c = neighbours[a, k]
                d_ac = lengths[a, c]
                if d_ac >= d_ab:
                    break
                pc = position[c]
                if direction == 0:
                    d = tour[(pc + 1) % n]
                else:
                    d = tour[(pc - 1) % n]
                if c == b or d == a:
                    continue
                delta = d_ac + lengths[b, d] - d_ab - lengths[c, d]
                if delta < -1e-10:
                    if direction == 0:
                        _reverse(tour, position, (pa + 1) % n, pc)
                    else:
                        _reverse(tour, position, pc, (pa - 1) % n)
                    for city in (a, b, c, d):
                        dont_look[city] = False
                        if not in_queue[city]:
                            queue[(head + count) % n] = city
                            count += 1
                            in_queue[city] = True
                    improved = True
                    break
            if improved:
                break
        if not improved:
            dont_look[a] = True


@inner_kernel
def _move_segment(
    tour: IntArray, start: int, size: int, after: int, buffer: IntArray
) -> None:  # pragma: no cover - compiled
    """Move the circular stretch tour[start .. start+size-1], unreversed, to just after
    position ``after`` (outside the stretch), in place."""
    n = tour.shape[0]
    k = 0
    p = (start + size) % n
    while True:  # from the stretch's successor to the insertion point
        buffer[k] = tour[p]
        k += 1
        if p == after:
            break
        p = (p + 1) % n
    for t in range(size):
        buffer[k] = tour[(start + t) % n]
        k += 1
    p = (after + 1) % n
    while k < n:  # and on round to the stretch's predecessor
        buffer[k] = tour[p]
        k += 1
        p = (p + 1) % n
    tour[:] = buffer


@numba.njit(cache=True, inline="always")
def _stretch_saving(
    tour: IntArray, lengths: FloatArray, i: int, size: int
) -> tuple[int, int, float]:  # pragma: no cover - compiled
    """The first and last point of the stretch of ``size`` from position ``i``, and what
    taking it out saves: d(p, s) + d(e, q) - d(p, q) for its neighbours p and q."""
    n = tour.shape[0]
    first, last = tour[i], tour[(i + size - 1) % n]
    before, after = tour[(i - 1) % n], tour[(i + size) % n]
    return first, last, lengths[before, first] + lengths[last, after] - lengths[before, after]


@numba.njit(cache=True)
def _or_opt(tour: IntArray, lengths: FloatArray) -> None:  # pragma: no cover - compiled
    """Or-opt on a directed matrix, in place: move a stretch of 1, 2 or 3 points, in its own
    direction, to the place elsewhere in the tour where it costs least, while that gains.

    Taking out the stretch s..e between p and q saves d(p, s) + d(e, q) - d(p, q); putting it
    between a and b costs d(a, s) + d(e, b) - d(a, b) (Or, 1976; the segment insertion of
    3-opt that needs no reversal, so it is exact for asymmetric costs).
    """
    n = tour.shape[0]
    if n < 4:
        return
    buffer = np.empty(n, dtype=np.int64)
    improved = True
    while improved:
        improved = False
        for size in range(1, 4):
            if size > n - 3:
                break
            for i in range(n):
                first, last, saving = _stretch_saving(tour, lengths, i, size)
                if not saving > 1e-10:
                    continue
                best, best_delta = -1, -1e-10
                for offset in range(n - size - 1):  # every edge not touching the stretch
                    j = (i + size + offset) % n
                    a, b = tour[j], tour[(j + 1) % n]
                    delta = lengths[a, first] + lengths[last, b] - lengths[a, b] - saving
                    if delta < best_delta:
                        best, best_delta = j, delta
                if best >= 0:
                    _move_segment(tour, i, size, best, buffer)
                    improved = True


@inner_kernel
def _or_opt_near(
    tour: IntArray, lengths: FloatArray, neighbours: IntArray
) -> None:  # pragma: no cover - compiled
    """Or-opt on a symmetric matrix with neighbour lists, in place: a stretch of 1-3 points
    s..e is tried only between a near neighbour a of s and a's successor (kept in its
    direction) or its predecessor (reversed), the first move that gains is made."""
    n = tour.shape[0]
    if n < 6:
        return
    position = np.empty(n, dtype=np.int64)
    buffer = np.empty(n, dtype=np.int64)
    improved = True
    while improved:
        improved = False
        for i in range(n):
            position[tour[i]] = i
        for size in range(1, 4):
            for i in range(n):
                first, last, saving = _stretch_saving(tour, lengths, i, size)
                if not saving > 1e-10:
                    continue
                moved = False
                for k in range(neighbours.shape[1]):
                    a = neighbours[first, k]
                    if lengths[a, first] >= saving:
                        break
                    pa = position[a]
                    if (pa - i) % n < size:  # inside the stretch
                        continue
                    b = tour[(pa + 1) % n]  # a -> s..e -> b
                    if b != first and (pa + 1) % n != i:
                        gain = lengths[a, b] - lengths[a, first] - lengths[last, b] + saving
                        if gain > 1e-10:
                            _move_segment(tour, i, size, pa, buffer)
                            moved = True
                            break
                    c = tour[(pa - 1) % n]  # c -> e..s -> a (reversed)
                    if c != last and (pa - 1) % n != (i + size - 1) % n:
                        gain = lengths[c, a] - lengths[c, last] - lengths[first, a] + saving
                        if gain > 1e-10:
                            _move_segment(tour, i, size, (pa - 1) % n, buffer)
                            _reverse_stretch(tour, first, size, buffer)
                            moved = True
                            break
                if moved:
                    improved = True
                    for j in range(n):
                        position[tour[j]] = j


@inner_kernel
def _reverse_stretch(
    tour: IntArray, first: int, size: int, buffer: IntArray
) -> None:  # pragma: no cover - compiled
    """Reverse the stretch of ``size`` points that begins with point ``first``."""
    n = tour.shape[0]
    start = 0
    for j in range(n):
        if tour[j] == first:
            start = j
            break
    for t in range(size):
        buffer[t] = tour[(start + t) % n]
    for t in range(size):
        tour[(start + t) % n] = buffer[size - 1 - t]


def two_and_or_opt(tour: IntArray, lengths: FloatArray, neighbours: int = 20) -> IntArray:
    """2-opt, then Or-opt with neighbour lists, then 2-opt again, from the closed tour
    ``tour`` on the symmetric ``lengths`` (a new array)."""
    improved = np.array(tour, dtype=np.int64)[None, :].copy()
    matrix = np.ascontiguousarray(lengths, dtype=float)
    _two_and_or_opt_all(improved, matrix, _neighbour_lists(matrix, neighbours))
    return np.asarray(improved[0], dtype=np.int64)


def or_opt(tour: IntArray, lengths: FloatArray) -> IntArray:
    """An Or-opt local optimum reached from the closed tour ``tour`` (a new array); for
    asymmetric costs."""
    improved = np.array(tour, dtype=np.int64)
    _or_opt(improved, np.ascontiguousarray(lengths, dtype=float))
    return improved


def _neighbour_lists(lengths: FloatArray, size: int) -> IntArray:
    """For each point, the other points by increasing distance (at most ``size`` of them)."""
    n = len(lengths)
    size = min(size, n - 1)
    order = np.argsort(lengths + np.diag(np.full(n, np.inf)), axis=1, kind="stable")
    return np.ascontiguousarray(order[:, :size], dtype=np.int64)


def two_opt(tour: IntArray, lengths: FloatArray, neighbours: int = 20) -> IntArray:
    """A 2-opt local optimum reached from the closed tour ``tour`` (a new array)."""
    improved = np.array(tour, dtype=np.int64)
    matrix = np.ascontiguousarray(lengths, dtype=float)
    _two_opt(improved, matrix, _neighbour_lists(matrix, neighbours))
    return improved


# ---------------------------------------------------------------------------------------------
# Ant colonies


@numba.njit(cache=True)
def _construct(
    choice: FloatArray,
    starts: IntArray,
    uniforms: FloatArray,
    exploit: FloatArray,
    q0: float,
    tours: IntArray,
) -> None:  # pragma: no cover - compiled
    """Every ant builds a tour with the random proportional rule (paper eq. 1).

    ``choice[i, j]`` = tau_ij^alpha * eta_ij^beta. With probability ``q0`` an ant takes the best
    next point outright (ACS's pseudo-random proportional rule; q0 = 0 is plain Ant System).
    """
    n_ants, n = tours.shape
    visited = np.zeros(n, dtype=np.bool_)
    weights = np.empty(n)
    for k in range(n_ants):
        visited[:] = False
        current = starts[k]
        tours[k, 0] = current
        visited[current] = True
        for step in range(1, n):
            if exploit[k, step] < q0:
                best = -1.0
                nxt = -1
                for j in range(n):
                    if not visited[j] and choice[current, j] > best:
                        best = choice[current, j]
                        nxt = j
            else:
                total = 0.0
                for j in range(n):
                    w = 0.0 if visited[j] else choice[current, j]
                    weights[j] = w
                    total += w
                nxt = -1
                if total > 0.0:
                    threshold = uniforms[k, step] * total
                    running = 0.0
                    for j in range(n):
                        running += weights[j]
                        if weights[j] > 0.0 and running >= threshold:
                            nxt = j
                            break
                if nxt < 0:  # all weights vanished (underflow): take the first unvisited point
                    for j in range(n):
                        if not visited[j]:
                            nxt = j
                            break
            tours[k, step] = nxt
            visited[nxt] = True
            current = nxt


@numba.njit(cache=True)
def _tour_lengths(tours: IntArray, lengths: FloatArray) -> FloatArray:  # pragma: no cover
    n_ants, n = tours.shape
    out = np.zeros(n_ants)
    for k in range(n_ants):
        total = 0.0
        for i in range(n):
            total += lengths[tours[k, i], tours[k, (i + 1) % n]]
        out[k] = total
    return out


@numba.njit(cache=True)
def _deposit(pheromone: FloatArray, tour: IntArray, amount: float) -> None:  # pragma: no cover
    n = tour.shape[0]
    for i in range(n):
        a, b = tour[i], tour[(i + 1) % n]
        pheromone[a, b] += amount
        pheromone[b, a] += amount


@numba.njit(cache=True)
def _deposit_directed(
    pheromone: FloatArray, tour: IntArray, amount: float
) -> None:  # pragma: no cover - compiled
    n = tour.shape[0]
    for i in range(n):
        pheromone[tour[i], tour[(i + 1) % n]] += amount


@numba.njit(cache=True)
def _local_search_all(tours: IntArray, lengths: FloatArray, neighbours: IntArray) -> None:
    for k in range(tours.shape[0]):  # pragma: no cover - compiled
        _two_opt(tours[k], lengths, neighbours)


@numba.njit(cache=True)
def _two_and_or_opt_all(tours: IntArray, lengths: FloatArray, neighbours: IntArray) -> None:
    for k in range(tours.shape[0]):  # pragma: no cover - compiled
        _two_opt(tours[k], lengths, neighbours)
        _or_opt_near(tours[k], lengths, neighbours)
        _two_opt(tours[k], lengths, neighbours)


@numba.njit(cache=True)
def _or_opt_all(tours: IntArray, lengths: FloatArray) -> None:
    for k in range(tours.shape[0]):  # pragma: no cover - compiled
        _or_opt(tours[k], lengths)


#: Up to this many mission points a colony has three ants per point (the paper's rule) and
#: 2-opt; beyond, 2-opt and Or-opt, and then an ant per four points, at least
#: :data:`LARGE_TOUR_ANTS`: on TSPLIB's eil51, berlin52 and kroA100 they find the optimum in
#: 5 of 5 seeds several times sooner (docs/benchmarks.md, "The colony at scale").
SMALL_TOUR = 12
LARGE_TOUR_ANTS = 12


def local_search(name: str, symmetric: bool, large: bool) -> str:
    """The local search a colony runs for ``ColonySettings.local_search`` = ``name``: "auto"
    is 2-opt, with Or-opt after it beyond :data:`SMALL_TOUR` points; on asymmetric costs
    every choice but "none" is Or-opt, which keeps each stretch's direction (2-opt reverses
    stretches)."""
    if name == "none":
        return "none"
    if not symmetric:
        return "or-opt"
    if name == "auto":
        return "2-opt+or-opt" if large else "2-opt"
    return name


@dataclass
class _Colony:
    """What the three colonies share: the matrix, the heuristic, and the bookkeeping.
    ``points`` is the mission's size (the matrix may have one more, an open path's dummy)."""

    lengths: FloatArray
    settings: ColonySettings
    rng: np.random.Generator
    points: int

    def __post_init__(self) -> None:
        n = len(self.lengths)
        self.n = n
        self.symmetric = is_symmetric(self.lengths)
        self.local_search = local_search(
            self.settings.local_search, self.symmetric, self.points > SMALL_TOUR
        )
        strong = self.local_search == "2-opt+or-opt"
        self.n_ants = self.settings.ants or (max(LARGE_TOUR_ANTS, n // 4) if strong else 3 * n)
        with np.errstate(divide="ignore"):
            visibility = np.where(self.lengths > 0, 1.0 / self.lengths, 0.0)
        # Two distinct points at distance 0 (the open path's dummy) must still attract.
        positive = visibility[np.isfinite(visibility) & (visibility > 0)]
        visibility[(self.lengths <= 0)] = 10.0 * positive.max() if positive.size else 1.0
        np.fill_diagonal(visibility, 0.0)
        self.heuristic = visibility**self.settings.heuristic_weight
        self.neighbours = _neighbour_lists(self.lengths, 20)
        self.tours = np.empty((self.n_ants, n), dtype=np.int64)
        self.best_tour = np.arange(n, dtype=np.int64)
        self.best_length = np.inf
        self.best_iteration = 0
        self.best_history: list[float] = []
        self.mean_history: list[float] = []

    def choice(self, pheromone: FloatArray) -> FloatArray:
        return np.ascontiguousarray(pheromone**self.settings.pheromone_weight * self.heuristic)

    def walk(self, pheromone: FloatArray, q0: float = 0.0) -> FloatArray:
        """Let every ant build (and improve) a tour; record the iteration; return the lengths."""
        starts = self.rng.integers(0, self.n, size=self.n_ants)
        uniforms = self.rng.random((self.n_ants, self.n))
        exploit = self.rng.random((self.n_ants, self.n)) if q0 > 0 else np.ones((1, 1))
        if q0 <= 0:
            exploit = np.ones((self.n_ants, self.n))
        _construct(self.choice(pheromone), starts, uniforms, exploit, q0, self.tours)
        if self.local_search == "2-opt+or-opt":
            _two_and_or_opt_all(self.tours, self.lengths, self.neighbours)
        elif self.local_search == "2-opt":
            _local_search_all(self.tours, self.lengths, self.neighbours)
        elif self.local_search == "or-opt":
            _or_opt_all(self.tours, self.lengths)
        lengths = _tour_lengths(self.tours, self.lengths)
        best = int(np.argmin(lengths))
        if lengths[best] < self.best_length - 1e-12:
            self.best_length = float(lengths[best])
            self.best_tour = self.tours[best].copy()
            self.best_iteration = len(self.best_history) + 1
        self.best_history.append(self.best_length)
        self.mean_history.append(float(lengths.mean()))
        return lengths

    def deposit(self, pheromone: FloatArray, tour: IntArray, amount: float) -> None:
        """Lay ``amount`` on the tour's edges: both ways on a symmetric matrix."""
        if self.symmetric:
            _deposit(pheromone, tour, amount)
        else:
            _deposit_directed(pheromone, tour, amount)

    def result(self, n_points: int, closed: bool, original: FloatArray) -> TourOrder:
        order = _as_order(self.best_tour, n_points, closed, self.symmetric)
        return TourOrder(
            order,
            order_length(order, original),
            np.asarray(self.best_history),
            np.asarray(self.mean_history),
            self.best_iteration,
        )


def _nearest_length(lengths: FloatArray) -> float:
    return nearest_order(lengths).length


def _ant_system(colony: _Colony) -> None:
    """Ant System, the paper's rule: every ant deposits Q / L_k (eq. 2)."""
    s = colony.settings
    pheromone = np.ones((colony.n, colony.n))  # tau_ij(0) = c
    for _ in range(s.iterations):
        lengths = colony.walk(pheromone)
        pheromone *= 1.0 - s.evaporation_rate
        for k in range(colony.n_ants):
            colony.deposit(pheromone, colony.tours[k], s.deposit / lengths[k])


def _acs(colony: _Colony) -> None:
    """Ant Colony System [2]: greedy choice with probability q0 = 0.9, best-so-far update.

    The local pheromone update of [2] is applied after each iteration's construction (on the
    edges every ant used) rather than step by step; with the pheromone read once per
    iteration this keeps the ants independent, which lets them be built in one compiled call.
    """
    s = colony.settings
    tau0 = 1.0 / (colony.n * _nearest_length(colony.lengths))
    pheromone = np.full((colony.n, colony.n), tau0)
    local = 0.1
    for _ in range(s.iterations):
        colony.walk(pheromone, q0=0.9)
        used = np.zeros((colony.n, colony.n), dtype=bool)
        tours = colony.tours
        used[tours, np.roll(tours, -1, axis=1)] = True
        if colony.symmetric:
            used |= used.T
        pheromone[used] = (1 - local) * pheromone[used] + local * tau0
        best = colony.best_tour
        a, b = best, np.roll(best, -1)
        rho = s.evaporation_rate
        pheromone[a, b] = (1 - rho) * pheromone[a, b] + rho * s.deposit / colony.best_length
        if colony.symmetric:
            pheromone[b, a] = pheromone[a, b]


def _mmas(colony: _Colony) -> None:
    """MAX-MIN Ant System [3]: only the best ant deposits; pheromone kept in [tau_min, tau_max].

    The iteration-best ant deposits, the best-so-far every fifth iteration; trails start at
    tau_max, and are reset to it when the colony has not improved for a fifth of the run.
    """
    s = colony.settings
    rho = s.evaporation_rate
    n = colony.n
    p_best = 0.05
    root = p_best ** (1.0 / n)
    shrink = (1.0 - root) / ((n / 2.0 - 1.0) * root) if n > 2 else 0.0

    def bounds(best: float) -> tuple[float, float]:
        tau_max = s.deposit / (rho * best)
        return tau_max, min(tau_max * shrink, tau_max)

    tau_max, tau_min = bounds(_nearest_length(colony.lengths))
    pheromone = np.full((n, n), tau_max)
    since_improvement = 0
    patience = max(5, s.iterations // 5)
    for iteration in range(1, s.iterations + 1):
        previous_best = colony.best_length
        lengths = colony.walk(pheromone)
        since_improvement = 0 if colony.best_length < previous_best else since_improvement + 1
        tau_max, tau_min = bounds(colony.best_length)
        pheromone *= 1.0 - rho
        if iteration % 5 == 0:
            colony.deposit(pheromone, colony.best_tour, s.deposit / colony.best_length)
        else:
            k = int(np.argmin(lengths))
            colony.deposit(pheromone, colony.tours[k], s.deposit / lengths[k])
        np.clip(pheromone, tau_min, tau_max, out=pheromone)
        if since_improvement >= patience:
            pheromone.fill(tau_max)
            since_improvement = 0


_COLONIES: dict[str, Callable[[_Colony], None]] = {
    "ant-system": _ant_system,
    "acs": _acs,
    "mmas": _mmas,
}


def _colony_method(name: str) -> OrderMethod:
    run = _COLONIES[name]

    def method(
        lengths: FloatArray, settings: ColonySettings, rng: np.random.Generator, closed: bool = True
    ) -> TourOrder:
        n_points = len(lengths)
        if n_points <= 3:  # every order is optimal (up to direction); no colony needed
            return exact_order(lengths, closed)
        matrix = open_to_closed(lengths, closed, is_symmetric(lengths))
        colony = _Colony(np.ascontiguousarray(matrix, dtype=float), settings, rng, n_points)
        run(colony)
        return colony.result(n_points, closed, lengths)

    method.__name__ = name
    return method


def _baseline(solve: Callable[[FloatArray, bool], TourOrder]) -> OrderMethod:
    def method(
        lengths: FloatArray, settings: ColonySettings, rng: np.random.Generator, closed: bool = True
    ) -> TourOrder:
        return solve(lengths, closed)

    return method


#: The order methods by name, all with one signature ``(lengths, settings, rng, closed)``.
ORDER_METHODS: dict[str, Callable[..., TourOrder]] = {
    "mmas": _colony_method("mmas"),
    "acs": _colony_method("acs"),
    "ant-system": _colony_method("ant-system"),
    "exact": _baseline(exact_order),
    "nearest": _baseline(nearest_order),
}


def order_tour(
    lengths: FloatArray,
    method: str = "mmas",
    settings: ColonySettings | None = None,
    rng: np.random.Generator | int | None = None,
    closed: bool = True,
) -> TourOrder:
    """Order the mission points on the matrix of leg costs ``lengths`` (from row to column;
    symmetric or not).

    Parameters
    ----------
    lengths : (n, n) array
        Shortest leg lengths between mission points; point 0 is the start.
    method : str
        A key of :data:`ORDER_METHODS`.
    settings : ColonySettings, optional
        The colony's parameters (alpha, beta, rho, Q, m, NC_max, local search).
    rng : Generator, int or None
        Source of randomness, normalised with ``numpy.random.default_rng``.
    closed : bool
        True for a tour back to the start, False for an open path from it.
    """
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim != 2 or lengths.shape[0] != lengths.shape[1]:
        raise ScenarioError(f"lengths must be a square matrix, got shape {lengths.shape}")
    if method not in ORDER_METHODS:
        raise ScenarioError(f"planner.order: unknown method {method!r}")
    if not np.any(lengths):  # every point on the start: no order is shorter, and the
        return nearest_order(lengths, closed)  # colonies' 1 / L would divide by zero
    return ORDER_METHODS[method](
        lengths, settings or ColonySettings(), np.random.default_rng(rng), closed
    )
