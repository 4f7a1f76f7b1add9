"""The reactive safety layer: fish about to swim into an obstacle, a wall or each other are
slowed and turned away (:func:`avoid`); between fish, the fish of lower priority gives way
(:func:`give_way`). The guard (:mod:`shoal.sim.guard`) then checks what is left.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np

from ..compiling import BoundKernel, inner_kernel
from ..fish import wrap
from .arrays import copy_into
from .bundles import FishModel, FloatArray, IntArray, School, SweepIndex
from .state import Setup, Step
from .world import ObstacleArrays, gap_gradient, point_gap

__all__ = ["AvoidRules", "GiveWayRules", "ReactiveStage", "avoid", "give_way"]


class AvoidRules(NamedTuple):
    """The reactive layer's constants: ``keep`` (the least distance from obstacles and walls:
    fish radius + safety margin), the ``horizon`` it looks ahead (tau_v + tau_w), the
    ``brake_time`` a fish behind another keeps as its time gap (tau_v, at least dt), and each
    fish's ``rank`` (0 the leader; followers by their place in single file)."""

    keep: float
    horizon: float
    brake_time: float
    rank: IntArray


class GiveWayRules(NamedTuple):
    """:func:`give_way`'s constants: each fish's ``rank``, the ``horizon``, the ``brake_time``,
    the ``separation`` two fish keep, the fish's ``max_turn`` and the ``creep`` speed below
    which a fish giving way never drops."""

    rank: IntArray
    horizon: float
    brake_time: float
    separation: float
    max_turn: float
    creep: float


@inner_kernel
def _probe_ahead(
    x: float,
    y: float,
    heading: float,
    turn_rate: float,
    reach: float,
    horizon: float,
    keep: float,
    world: ObstacleArrays,
) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """The worst of three probes along the arc a fish is on (at a quarter, half and all of the
    ``horizon``, at speed ``reach``): its gap, where it is, and how far ahead the water is
    safe."""
    gap_ahead = np.inf
    ahead_x, ahead_y = x, y
    free = reach * horizon  # how far ahead the water is safe
    for fraction in (0.25, 0.5, 1.0):
        t = fraction * horizon
        mid = heading + 0.5 * turn_rate * t
        px, py = x + reach * t * math.cos(mid), y + reach * t * math.sin(mid)
        gap = point_gap(px, py, world)[0]
        if gap < keep and free == reach * horizon:
            free = reach * t - reach * 0.25 * horizon
        if gap < gap_ahead:
            gap_ahead, ahead_x, ahead_y = gap, px, py
    return gap_ahead, ahead_x, ahead_y, free


@inner_kernel
def _steer_clear(
    heading: float,
    w: float,
    away: float,
    gap_here: float,
    radius: float,
    keep: float,
    max_turn: float,
) -> float:  # pragma: no cover - compiled
    """The yaw rate that turns a fish heading ``heading`` (commanded ``w``) away from an
    obstacle whose distance grows in the direction ``away``: unchanged if it already means to
    go away; else towards the tangent nearer to where it means to go (straight away once
    closer than halfway between its ``radius`` and ``keep``), turning the way that does not
    sweep its bow across the obstacle."""
    # where the fish means to go: its heading turned by a second of its commanded rate
    intended = heading + min(max(w, -0.5 * math.pi), 0.5 * math.pi)
    if math.cos(intended - away) >= 0.0:
        return w
    left, right = away + 0.5 * math.pi, away - 0.5 * math.pi
    wanted = left if abs(wrap(left - intended)) < abs(wrap(right - intended)) else right
    if gap_here < radius + 0.5 * (keep - radius):
        wanted = away
    turn = wrap(wanted - heading)
    into = wrap(away + math.pi - heading)
    if turn * into > 0 and abs(into) < abs(turn):
        turn -= math.copysign(2.0 * math.pi, turn)
    return min(max(2.0 * turn, -max_turn), max_turn)


@inner_kernel
def _avoid_obstacles(
    school: School,
    v: FloatArray,
    w: FloatArray,
    world: ObstacleArrays,
    fish: FishModel,
    rules: AvoidRules,
) -> None:  # pragma: no cover - compiled
    """The obstacle and wall part of :func:`avoid`, for every fish, in place."""
    pose, speed = school.pose, school.speed
    keep, horizon, max_speed = rules.keep, rules.horizon, fish.max_speed
    step = 0.5 * fish.radius
    for i in range(pose.shape[0]):
        x, y, heading = pose[i, 0], pose[i, 1], pose[i, 2]
        reach = min(max(speed[i], v[i], 1e-9), max_speed)
        gap_here = point_gap(x, y, world)[0]
        if gap_here - reach * horizon >= keep:  # no point within the horizon can be unsafe
            continue
        gap_ahead, ahead_x, ahead_y, free = _probe_ahead(
            x, y, heading, school.turn_rate[i], reach, horizon, keep, world
        )
        if gap_ahead >= keep and gap_here >= keep:
            continue
        # the way out of the obstacle's reach: the gradient of its distance where it is nearest
        # (here if the fish is already too close, else at the worst probe ahead)
        near_x, near_y, near_gap = (
            (x, y, gap_here) if gap_here < keep else (ahead_x, ahead_y, gap_ahead)
        )
        away_x, away_y = gap_gradient(near_x, near_y, near_gap, step, world)
        away = math.atan2(away_y, away_x)
        w[i] = _steer_clear(heading, w[i], away, gap_here, fish.radius, keep, fish.max_turn)
        if gap_here < keep and math.cos(heading - away) < 0.0:  # too close, heading in: stop
            v[i] = 0.0
        elif gap_ahead <= gap_here:  # not already swimming away: slow down
            slowed = v[i] * min(max(gap_ahead / keep, 0.0), 1.0)
            crawl = free / horizon if speed[i] < 0.25 * max_speed else 0.0
            v[i] = min(v[i], max(slowed, crawl))


@numba.njit(cache=True)
def avoid(
    school: School,
    v: FloatArray,
    w: FloatArray,
    world: ObstacleArrays,
    fish: FishModel,
    rules: AvoidRules,
    sweep: SweepIndex,
) -> None:  # pragma: no cover - compiled
    """The reactive safety layer: commands ``v``, ``w`` of a fish about to swim into an
    obstacle, a wall or another fish are slowed and turned away, in place.

    Each fish looks ``horizon`` ahead (its speed plus turn time constants: what it cannot avoid
    by then it will hit) along the arc it is on, at a quarter, half and all of the horizon, at
    the larger of its speed and its command. If the worst of those points comes closer than
    ``keep`` to an obstacle or wall (or the fish itself is), the fish turns towards the tangent
    of the obstacle's distance field nearer to where it means to go (:func:`_steer_clear`);
    its speed is cut in proportion to the gap ahead, and to nothing if it is itself closer
    than ``keep`` and heading in (the way out is then measured where it is). A fish nearly
    stopped (under a quarter of ``max_speed``) may still crawl into the water its probes found
    safe, no faster than it would cross it in the horizon: it turns and gets going instead of
    waiting in front of the obstacle for ever. Between fish, see :func:`give_way`, applied
    twice, so that a fish slowed by the first pass (behind another, say) is seen at its new
    speed by the fish behind it in the second. ``sweep``: see
    :func:`~shoal.sim.contacts.sweep_order`.
    """
    pose, speed = school.pose, school.speed
    cos, sin = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    _avoid_obstacles(school, v, w, world, fish, rules)
    if pose.shape[0] < 2:
        return
    separation = 2 * fish.radius + (rules.keep - fish.radius)
    lanes = GiveWayRules(
        rules.rank,
        rules.horizon,
        rules.brake_time,
        separation,
        fish.max_turn,
        0.1 * fish.max_speed,
    )
    # each fish at the larger of its speed and its command, no faster than it can swim
    first_v, first_w = v.copy(), w.copy()
    planned = np.minimum(np.maximum(speed, v), fish.max_speed)
    give_way(pose, cos, sin, speed, planned, lanes, sweep, first_v, first_w)
    if np.array_equal(first_v, v):  # nobody slowed: the second pass would do the same
        copy_into(w, first_w)
        return
    planned = np.minimum(np.maximum(speed, first_v), fish.max_speed)
    give_way(pose, cos, sin, speed, planned, lanes, sweep, v, w)


@numba.njit(cache=True, inline="always")
def _turn_apart(
    i: int,
    j: int,
    pose: FloatArray,
    cos: FloatArray,
    sin: FloatArray,
    speed: FloatArray,
    rules: GiveWayRules,
    v: FloatArray,
    w: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Fish ``i`` and ``j`` meeting or crossing (see :func:`give_way`): the lesser crawls and
    turns hard away from the other, which bears away and eases its speed."""
    rank, max_turn = rules.rank, rules.max_turn
    low, high = (i, j) if rank[i] > rank[j] else (j, i)
    dx, dy = pose[high, 0] - pose[low, 0], pose[high, 1] - pose[low, 1]
    v[low] = min(v[low], max(0.25 * speed[high] + 0.25 * speed[low], rules.creep))
    high_on_left = cos[low] * dy - sin[low] * dx > 0  # of the lesser fish
    low_on_left = cos[high] * dy - sin[high] * dx < 0  # of the other
    w[low] = -max_turn if high_on_left else max_turn
    w[high] = -0.5 * max_turn if low_on_left else 0.5 * max_turn
    v[high] = min(v[high], 0.5 * speed[high] + 0.5 * v[high])


@inner_kernel
def give_way(
    pose: FloatArray,
    cos: FloatArray,
    sin: FloatArray,
    speed: FloatArray,
    planned: FloatArray,
    rules: GiveWayRules,
    sweep: SweepIndex,
    v: FloatArray,
    w: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Fish that would come closer than ``separation`` within ``horizon`` give way, in place.

    Going the same way in the same lane (within ``separation`` sideways), the fish behind (the
    one that sees the other ahead and is not itself ahead of it) keeps a time gap if the one
    ahead has the higher priority (lower ``rank``): no faster than the one ahead plus its gap
    beyond ``separation`` over ``brake_time`` (its speed lag: what it covers while slowing
    down). For each pair, the closest approach over the horizon is found at constant velocities
    (each fish at its ``planned`` speed); if it is too close: following as above, the fish
    behind slows to half the speed of the one ahead; otherwise (meeting head on, crossing, or in
    the way of a fish of higher priority), the fish of lower priority (higher ``rank``: the
    leader has rank 0, followers rank by their place in single file) crawls (at a quarter of the
    two speeds, but no slower than ``creep``, so that two stopped fish do not wait for each
    other for ever) and turns hard away from the other, which bears away and eases its speed.
    ``cos``, ``sin``: of the headings; ``sweep``: see :func:`~shoal.sim.contacts.sweep_order`
    (pairs are taken in that order, and no further once too far apart along the axis to meet).
    """
    n = pose.shape[0]
    order, horizon, rank, separation = sweep.order, rules.horizon, rules.rank, rules.separation
    brake_time = rules.brake_time
    fastest = planned.max()
    key = pose[order, sweep.axis[0]]  # contiguous, in sweep order
    window = separation + fastest * horizon + planned[order] * horizon
    for a in range(n):
        for b in range(a + 1, n):
            if key[b] - key[a] >= window[a]:
                break
            p, r = order[a], order[b]
            i, j = min(p, r), max(p, r)
            rx, ry = pose[j, 0] - pose[i, 0], pose[j, 1] - pose[i, 1]
            # too far apart to meet within the horizon: nothing to do
            reach = separation + (planned[i] + planned[j]) * horizon
            if rx * rx + ry * ry >= reach * reach:
                continue
            ci, si, cj, sj = cos[i], sin[i], cos[j], sin[j]
            same_way = ci * cj + si * sj > 0.5
            ahead = rx * ci + ry * si  # j ahead of i, along i's heading
            behind = -(rx * cj + ry * sj)  # i ahead of j, along j's heading
            # one follows the other only if each sees it on its own side (two fish converging
            # side by side each see the other ahead: they cross) and the one ahead has the
            # higher priority (no fish waits behind one that may be waiting for it: a follower
            # in the leader's way gets out of it by the priority rule below)
            i_follows = same_way and ahead > 0 and behind <= 0 and rank[j] < rank[i]
            j_follows = same_way and behind > 0 and ahead <= 0 and rank[i] < rank[j]
            # in the same lane, the one behind keeps a time gap, no faster than the one ahead
            # plus what it can still close in a lag
            if i_follows and abs(ry * ci - rx * si) < separation:
                limit = speed[j] * (ci * cj + si * sj) + (ahead - separation) / brake_time
                v[i] = min(v[i], max(limit, 0.0))
            if j_follows and abs(ry * cj - rx * sj) < separation:
                limit = speed[i] * (ci * cj + si * sj) + (behind - separation) / brake_time
                v[j] = min(v[j], max(limit, 0.0))
            ux, uy = planned[j] * cj - planned[i] * ci, planned[j] * sj - planned[i] * si
            u2 = ux * ux + uy * uy
            t = 0.0 if u2 < 1e-18 else min(max(-(rx * ux + ry * uy) / u2, 0.0), horizon)
            cx, cy = rx + ux * t, ry + uy * t
            if cx * cx + cy * cy >= separation * separation:
                continue
            if i_follows or j_follows:
                # going the same way: the one behind slows to half the speed of the one ahead
                if i_follows:
                    v[i] = min(v[i], 0.5 * speed[j])
                else:
                    v[j] = min(v[j], 0.5 * speed[i])
                continue
            _turn_apart(i, j, pose, cos, sin, speed, rules, v, w)  # meeting or crossing


class ReactiveStage:
    """Stage: the reactive safety layer (:func:`avoid`) on every fish's command."""

    name = "reactive"

    def __init__(self, setup: Setup) -> None:
        fish = setup.fish
        self.setup = setup
        self._avoid = BoundKernel(avoid, self.kernel_arguments)
        self.rules = AvoidRules(
            keep=setup.keep,
            horizon=fish.speed_time_constant + fish.turn_time_constant,
            brake_time=max(fish.speed_time_constant, setup.dt),
            rank=setup.rank,
        )

    def kernel_arguments(self, step: Step) -> tuple[Any, ...]:
        """What :func:`avoid` takes from ``step`` and this stage (the numbers that
        change from step to step are given at each call)."""
        return (
            step.now,
            step.commands.v,
            step.commands.w,
            self.setup.world,
            self.setup.model,
            self.rules,
            step.sweep,
        )

    def __call__(self, step: Step) -> None:
        self._avoid(step)
