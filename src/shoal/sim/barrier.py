"""A safety layer that steers: control barrier functions on each fish's controlled point.

Each fish is a unicycle; the point ``q = p + l (cos theta, sin theta)`` a distance ``l`` (the
fish's ``control_offset``) ahead of its centre moves with any velocity ``u`` it chooses,

    v = (cos theta, sin theta) . u,    w = (-sin theta, cos theta) . u / l,

so the layer works on ``u`` (after Wilson et al.'s barrier certificates for unicycles, the
Robotarium's approach). For every obstacle, wall and neighbour within reach, a barrier
``h >= 0`` must not fall faster than ``dh/dt >= -gain h`` (Ames et al., eq. 11): one
half-plane ``a . u >= b`` each. ``h`` is the distance of ``q`` beyond what it must keep (the
guard's own distances, plus ``ROOM`` radii), less what it would still close while braking
(``lag`` times its present speed of approach, or the pair's: a fish's speed follows its command
only with the lag tau_v). Both are 0 by default: measured, counting 1-1.5 tau_v of braking and
keeping 0.25-0.5 radius more halved the guard's interventions but let fish touch in currents
(``docs/benchmarks.md``). With the fish's
limits (0 <= v <= v_max, |w| <= w_max, also half-planes in ``u``) the layer finds the ``u``
nearest the command that meets them all, a quadratic programme in two unknowns solved exactly
(:func:`nearest_feasible`). A command that already meets every barrier is not touched. Between
two fish the constraint is shared (each moves its half, as in reciprocal collision avoidance),
except that the leader has right of way: a follower takes its whole share. Where no command
within the fish's limits meets every barrier (a fish already too close and facing in cannot
back away), the one that falls short of them by the least is taken, and the braking guard
(:mod:`shoal.sim.guard`), still the last line of defence, decides.

References
----------
A. D. Ames, X. Xu, J. W. Grizzle, P. Tabuada, "Control barrier function based quadratic
programs for safety critical systems", IEEE TAC 62(8), 2017.
L. Wang, A. D. Ames, M. Egerstedt, "Safety barrier certificates for collisions-free multirobot
systems", IEEE T-RO 33(3), 2017.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np

from ..compiling import BoundKernel, hypot, inner_kernel
from .bundles import FishModel, FloatArray, IntArray, School, SweepIndex
from .state import Setup, Step
from .world import ObstacleArrays, nearest_on_edge

__all__ = ["BarrierRules", "BarrierStage", "barrier", "nearest_feasible"]

_PAIRS_KEPT = 8  # the neighbours of one fish whose barriers bind first
_FEASIBLE = 1e-9  # slack allowed when checking a half-plane, relative to its size
GAIN_TIMES_LAG = 1.0  # the barrier's gain times the fish's speed lag tau_v
ROOM = 0.0  # radii kept beyond the guard's own distances (measured at 0.25 and 0.5: not taken)
LAG_TIMES = 0.0  # tau_v of approach counted off each barrier (measured at 1 and 1.5: not taken)


class BarrierRules(NamedTuple):
    """The barrier layer's constants.

    Attributes
    ----------
    offset :
        ``l``, how far ahead of its centre each fish's controlled point is.
    obstacle_distance :
        What a controlled point keeps from obstacles and walls.
    pair_distance :
        What two controlled points keep from each other.
    lag :
        The time over which a fish's present speed of approach counts as distance already
        closed (``LAG_TIMES`` tau_v).
    gain :
        ``gain`` of ``dh/dt >= -gain h``, 1/s: how fast a fish may close on what it keeps.
    reach :
        Barriers whose ``h`` is larger than this cannot bind (the fish is too slow to lose
        that much in one e-folding) and are skipped.
    rank :
        Each fish's priority (0 the leader).
    """

    offset: float
    obstacle_distance: float
    pair_distance: float
    gain: float
    reach: float
    lag: float
    rank: IntArray


@numba.njit(cache=True, inline="always")
def _meets_all(a: FloatArray, b: FloatArray, k: int, ux: float, uy: float) -> bool:
    """Whether ``u`` meets the first ``k`` half-planes ``a . u >= b`` (to a small slack)."""
    for c in range(k):
        if a[c, 0] * ux + a[c, 1] * uy < b[c] - _FEASIBLE * (1.0 + abs(b[c])):
            return False
    return True


@inner_kernel
def nearest_feasible(
    a: FloatArray, b: FloatArray, k: int, tx: float, ty: float
) -> tuple[float, float, bool]:  # pragma: no cover - compiled
    """The point nearest ``(tx, ty)`` that meets the half-planes ``a[c] . u >= b[c]``, c < k
    (rows of ``a`` unit vectors), and whether there is one.

    A strictly convex quadratic programme in two unknowns: at its optimum at most two
    constraints are active, so it is the target itself, the target's projection onto one
    constraint's line (only those it violates: the multiplier is then the violation, >= 0), or
    the corner of two lines; the nearest of those candidates that meets every constraint is
    the exact optimum.
    """
    if _meets_all(a, b, k, tx, ty):
        return tx, ty, True
    best, bx, by = np.inf, tx, ty
    for c in range(k):
        short = b[c] - (a[c, 0] * tx + a[c, 1] * ty)
        if short <= 0.0 or short * short >= best:
            continue
        px, py = tx + short * a[c, 0], ty + short * a[c, 1]
        if _meets_all(a, b, k, px, py):
            best, bx, by = short * short, px, py
    for c in range(k):
        for e in range(c + 1, k):
            det = a[c, 0] * a[e, 1] - a[c, 1] * a[e, 0]
            if abs(det) < 1e-12:
                continue
            px = (b[c] * a[e, 1] - a[c, 1] * b[e]) / det
            py = (a[c, 0] * b[e] - b[c] * a[e, 0]) / det
            distance = (px - tx) ** 2 + (py - ty) ** 2
            if distance < best and _meets_all(a, b, k, px, py):
                best, bx, by = distance, px, py
    return bx, by, best < np.inf


@inner_kernel
def _least_violation(
    a: FloatArray, b: FloatArray, barriers: int, k: int, tx: float, ty: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Where no ``u`` meets every half-plane: the nearest ``u`` to ``(tx, ty)`` that meets the
    fish's limits (rows ``barriers`` to ``k``) and every barrier (the first ``barriers`` rows)
    relaxed by the least common amount ``delta`` (bisection to 1e-6 of its range; ``u = 0``,
    a stop, meets the limits and every barrier relaxed by ``max b``)."""
    # loops rather than numpy's slices and reductions: the same numbers, far less to compile
    relaxed = np.empty(k)
    low, high = 0.0, 0.0
    for c in range(k):
        relaxed[c] = b[c]
        if c < barriers and b[c] > high:
            high = b[c]
    ux, uy = 0.0, 0.0
    for _ in range(20):
        delta = 0.5 * (low + high)
        for c in range(barriers):
            relaxed[c] = b[c] - delta
        px, py, found = nearest_feasible(a, relaxed, k, tx, ty)
        if found:
            high, ux, uy = delta, px, py
        else:
            low = delta
    if high > 0.0 and ux == 0.0 and uy == 0.0:
        for c in range(barriers):
            relaxed[c] = b[c] - high
        ux, uy, _ = nearest_feasible(a, relaxed, k, tx, ty)
    return ux, uy


@numba.njit(cache=True, inline="always")
def _add(a: FloatArray, b: FloatArray, k: int, ax: float, ay: float, rhs: float) -> int:
    """Append the half-plane ``(ax, ay) . u >= rhs``; the new count."""
    a[k, 0], a[k, 1], b[k] = ax, ay, rhs
    return k + 1


@inner_kernel
def _obstacle_barriers(
    qx: float,
    qy: float,
    drift_x: float,
    drift_y: float,
    moving_x: float,
    moving_y: float,
    world: ObstacleArrays,
    rules: BarrierRules,
    a: FloatArray,
    b: FloatArray,
    k: int,
) -> int:  # pragma: no cover - compiled
    """The half-planes of every wall, circle and polygon within reach of the point ``q``
    (carried by the water at ``drift``): ``n . (u + drift) >= -gain h``, ``n`` the way out of
    it at its nearest point, ``h`` the distance beyond ``obstacle_distance``; the new count."""
    keep, gain, reach, lag = rules.obstacle_distance, rules.gain, rules.reach, rules.lag
    bounds = world.bounds
    walls = (
        (1.0, 0.0, qx - bounds[0]),
        (-1.0, 0.0, bounds[2] - qx),
        (0.0, 1.0, qy - bounds[1]),
        (0.0, -1.0, bounds[3] - qy),
    )
    for nx, ny, gap in walls:
        if gap - keep < reach:
            h = gap - keep - lag * max(-(nx * moving_x + ny * moving_y), 0.0)
            k = _add(a, b, k, nx, ny, -gain * h - nx * drift_x - ny * drift_y)
    circles = world.circles
    for c in range(circles.shape[0]):
        dx, dy = qx - circles[c, 0], qy - circles[c, 1]
        centre = hypot(dx, dy)
        gap = centre - circles[c, 2]
        if gap - keep < reach and centre > 0.0:
            nx, ny = dx / centre, dy / centre
            h = gap - keep - lag * max(-(nx * moving_x + ny * moving_y), 0.0)
            k = _add(a, b, k, nx, ny, -gain * h - nx * drift_x - ny * drift_y)
    edges, owner = world.edges, world.edge_owner
    e = 0
    while e < edges.shape[0]:  # one polygon at a time: its nearest point
        polygon, gap, near_x, near_y = owner[e], np.inf, qx, qy
        while e < edges.shape[0] and owner[e] == polygon:
            px, py, d = nearest_on_edge(qx, qy, edges, e)
            if d < gap:
                gap, near_x, near_y = d, px, py
            e += 1
        if gap - keep < reach and gap > 0.0:
            nx, ny = (qx - near_x) / gap, (qy - near_y) / gap
            h = gap - keep - lag * max(-(nx * moving_x + ny * moving_y), 0.0)
            k = _add(a, b, k, nx, ny, -gain * h - nx * drift_x - ny * drift_y)
    return k


@inner_kernel
def _pair_barriers(
    centres: FloatArray,
    q: FloatArray,
    nominal: FloatArray,
    moving: FloatArray,
    drift: FloatArray,
    rules: BarrierRules,
    sweep: SweepIndex,
    pairs: FloatArray,
    counts: IntArray,
) -> None:  # pragma: no cover - compiled
    """Each fish's share of the barrier with each neighbour within reach (``q`` the controlled
    points, ``centres`` the poses the sweep is sorted by), into ``pairs``
    (n, _PAIRS_KEPT, 4: a_x, a_y, b and the slack of the command), keeping those with least
    slack; ``counts`` how many each fish has.

    For fish i and j, ``n`` from j to i and ``h`` the distance beyond ``pair_distance``, the
    pair needs ``n . (u_i - u_j) >= -gain h - n . (c_i - c_j)``; the nominal velocities fall
    short of it by ``shortfall``, of which fish i takes its share: ``n . u_i >= n . u0_i +
    share shortfall`` (the leader none, a follower facing the leader all, else half).
    """
    n = q.shape[0]
    order, rank, axis = sweep.order, rules.rank, sweep.axis[0]
    gain, keep, reach = rules.gain, rules.pair_distance, rules.reach
    # the sweep is sorted by the fish's centres, each within offset of its point; the points
    # and keys gathered in the sweep's order, read in turn
    key, points = np.empty(n), np.empty((n, 2))
    for s in range(n):
        key[s] = centres[order[s], axis]
        points[s, 0], points[s, 1] = q[order[s], 0], q[order[s], 1]
    window = keep + reach + 2.0 * rules.offset
    beyond = (keep + reach) ** 2 * (1.0 + 1e-9)  # squared distance surely out of reach
    counts[:] = 0
    for s in range(n):
        for t in range(s + 1, n):
            if key[t] - key[s] >= window:
                break
            dx, dy = points[s, 0] - points[t, 0], points[s, 1] - points[t, 1]
            if dx * dx + dy * dy > beyond:
                continue
            i, j = order[s], order[t]
            d = hypot(dx, dy)
            if d - keep >= reach or d == 0.0:
                continue
            nx, ny = dx / d, dy / d
            closing = nx * (nominal[i, 0] + drift[i, 0] - nominal[j, 0] - drift[j, 0]) + ny * (
                nominal[i, 1] + drift[i, 1] - nominal[j, 1] - drift[j, 1]
            )
            moving_apart = nx * (moving[i, 0] + drift[i, 0] - moving[j, 0] - drift[j, 0]) + ny * (
                moving[i, 1] + drift[i, 1] - moving[j, 1] - drift[j, 1]
            )
            h = d - keep - rules.lag * max(-moving_apart, 0.0)
            shortfall = -gain * h - closing
            for me, sign in ((i, 1.0), (j, -1.0)):
                other = j if me == i else i
                if rank[me] == 0:
                    continue
                share = 1.0 if rank[other] == 0 else 0.5
                ax, ay = sign * nx, sign * ny
                rhs = ax * nominal[me, 0] + ay * nominal[me, 1] + share * shortfall
                slack = -share * shortfall
                # kept if among the fish's _PAIRS_KEPT of least slack (written here, not in a
                # helper: a helper taking the arrays, even inlined, costs numba two reference
                # counts a call, half the layer's time with 100 fish)
                if counts[me] < _PAIRS_KEPT:
                    slot = counts[me]
                    counts[me] += 1
                else:
                    slot = 0
                    for c in range(1, _PAIRS_KEPT):
                        if pairs[me, c, 3] > pairs[me, slot, 3]:
                            slot = c
                    if pairs[me, slot, 3] <= slack:
                        continue
                pairs[me, slot, 0], pairs[me, slot, 1] = ax, ay
                pairs[me, slot, 2], pairs[me, slot, 3] = rhs, slack


@numba.njit(cache=True, inline="always")
def _limits(
    a: FloatArray, b: FloatArray, k: int, cos: float, sin: float, fish: FishModel, offset: float
) -> int:  # pragma: no cover - compiled
    """The fish's own limits as half-planes in ``u``: 0 <= v <= v_max, |w| <= w_max."""
    k = _add(a, b, k, cos, sin, 0.0)
    k = _add(a, b, k, -cos, -sin, -fish.max_speed)
    k = _add(a, b, k, -sin, cos, -offset * fish.max_turn)
    return _add(a, b, k, sin, -cos, -offset * fish.max_turn)


@numba.njit(cache=True)
def barrier(
    school: School,
    v: FloatArray,
    w: FloatArray,
    drift: FloatArray,
    world: ObstacleArrays,
    fish: FishModel,
    rules: BarrierRules,
    sweep: SweepIndex,
    changed: IntArray,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The barrier layer on the commands ``v``, ``w`` of every fish, in place (see the module).

    ``drift`` (n, 2): the water's velocity at each fish (zeros in still water); ``changed``
    (n,): 0 where the command met every barrier, 1 where it was moved to the nearest one that
    does, 2 where none does (within the fish's limits) and it was moved to the nearest that
    falls short of every barrier by the least common amount (:func:`_least_violation`).
    Returns how many commands it moved (1) and how many it moved short (2).
    """
    pose, n, offset = school.pose, school.pose.shape[0], rules.offset
    q, nominal, moving = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    speed, turn_rate = school.speed, school.turn_rate
    for i in range(n):
        c, s = math.cos(pose[i, 2]), math.sin(pose[i, 2])
        q[i, 0], q[i, 1] = pose[i, 0] + offset * c, pose[i, 1] + offset * s
        nominal[i, 0] = v[i] * c - offset * w[i] * s
        nominal[i, 1] = v[i] * s + offset * w[i] * c
        moving[i, 0] = speed[i] * c - offset * turn_rate[i] * s
        moving[i, 1] = speed[i] * s + offset * turn_rate[i] * c
    pairs, counts = np.empty((n, _PAIRS_KEPT, 4)), np.empty(n, dtype=np.int64)
    _pair_barriers(pose, q, nominal, moving, drift, rules, sweep, pairs, counts)
    size = 8 + world.circles.shape[0] + world.polygon_index.shape[0] + _PAIRS_KEPT
    a, b = np.empty((size, 2)), np.empty(size)
    moved = short = 0
    for i in range(n):
        k = _obstacle_barriers(
            q[i, 0],
            q[i, 1],
            drift[i, 0],
            drift[i, 1],
            moving[i, 0],
            moving[i, 1],
            world,
            rules,
            a,
            b,
            0,
        )
        for c in range(counts[i]):
            k = _add(a, b, k, pairs[i, c, 0], pairs[i, c, 1], pairs[i, c, 2])
        changed[i] = 0
        if _meets_all(a, b, k, nominal[i, 0], nominal[i, 1]):
            continue
        barriers = k
        cos, sin = math.cos(pose[i, 2]), math.sin(pose[i, 2])
        k = _limits(a, b, k, cos, sin, fish, offset)
        # the target: the command within the fish's limits
        target_v = min(max(v[i], 0.0), fish.max_speed)
        target_w = min(max(w[i], -fish.max_turn), fish.max_turn)
        tx = target_v * cos - offset * target_w * sin
        ty = target_v * sin + offset * target_w * cos
        ux, uy, found = nearest_feasible(a, b, k, tx, ty)
        changed[i] = 1
        if not found:
            ux, uy = _least_violation(a, b, barriers, k, tx, ty)
            changed[i] = 2
        moved += found
        short += not found
        v[i] = cos * ux + sin * uy
        w[i] = (-sin * ux + cos * uy) / offset
    return moved, short


class BarrierStage:
    """Stage ``barrier``: the barrier layer (:func:`barrier`) on every fish's command.

    Attributes
    ----------
    rules : BarrierRules
    changed : (n,) int
        This step's outcome per fish (see :func:`barrier`).
    moved, stopped : int
        Over the run, how many commands the layer moved and how many it stopped.
    """

    name = "barrier"

    def __init__(self, setup: Setup) -> None:
        fish = setup.fish
        buffer = max(0.5 * (setup.keep - fish.radius), 0.0)
        gain = GAIN_TIMES_LAG / max(fish.speed_time_constant, setup.dt)
        self.setup = setup
        self.rules = BarrierRules(
            offset=fish.control_offset if fish.control_offset > 0 else fish.radius,
            obstacle_distance=fish.radius + buffer + ROOM * fish.radius,
            pair_distance=2.0 * (fish.radius + buffer) + ROOM * fish.radius,
            gain=gain,
            reach=(2.0 / gain + LAG_TIMES * fish.speed_time_constant) * fish.max_speed,
            lag=LAG_TIMES * fish.speed_time_constant,
            rank=setup.rank,
        )
        self._barrier = BoundKernel(barrier, self.kernel_arguments)
        self._still = np.zeros((setup.n_fish, 2))
        self.changed = np.zeros(setup.n_fish, dtype=np.int64)
        self.moved = self.stopped = 0

    def reset(self, setup: Setup) -> None:
        self.moved = self.stopped = 0

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`barrier` takes from ``step`` and this stage (the numbers that
        change from step to step are given at each call)."""
        return (
            step.now,
            step.commands.v,
            step.commands.w,
            self._still if step.water is None else step.water,
            self.setup.world,
            self.setup.model,
            self.rules,
            step.sweep,
            self.changed,
        )

    def __call__(self, step: Step) -> None:
        moved, short = self._barrier(step)
        self.moved += moved
        self.stopped += short
